//! Runs 20,000 Newmark steps (unless told otherwise) of the paper's simulation 1 (dt = 1e-9, exact form)
//! for a profiler: `valgrind --tool=callgrind target/release/examples/profile_steps [paper|exact] [SIM]`
//! (simulation 1 unless SIM is given); with a third argument `batch`, four copies
//! of it as one batch, or the four simulations of a SIM such as `1,2,3,4`.
//! The environment variable GEARDYN_PROFILE_DT sets the step (s) instead of
//! 1e-9, GEARDYN_PROFILE_STEPS the number of steps.
use geardyn::integrate::*;
use geardyn::model::*;
use geardyn::presets::paper_system;
fn main() {
    let law = if std::env::args().nth(1).as_deref() == Some("paper") {
        MeshLaw::Paper
    } else {
        MeshLaw::Exact
    };
    let sims: Vec<usize> = std::env::args()
        .nth(2)
        .map(|a| a.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_default();
    let sims = if sims.is_empty() { vec![1] } else { sims };
    let models: Vec<GearPairModel> = sims
        .iter()
        .map(|&s| GearPairModel::new(paper_system(s, law)).unwrap())
        .collect();
    let m = &models[0];
    // GEARDYN_PROFILE_DT: the step (s), 1e-9 unless given.
    let dt = std::env::var("GEARDYN_PROFILE_DT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1e-9);
    let steps: f64 = std::env::var("GEARDYN_PROFILE_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000.0);
    let u = static_equilibrium(m).unwrap();
    let s = Settings {
        dt,
        duration: steps * dt,
        record_every: 0,
        ..Default::default()
    };
    let ic = InitialCondition::Given { u, v: [0.0; 6] };
    if std::env::args().nth(3).as_deref() == Some("batch") {
        let batch: Vec<&GearPairModel> = (0..4).map(|i| &models[i % models.len()]).collect();
        let ics: Vec<InitialCondition> = batch
            .iter()
            .map(|m| InitialCondition::Given {
                u: static_equilibrium(m).unwrap(),
                v: [0.0; 6],
            })
            .collect();
        let mut sinks: Vec<Vec<Record>> = vec![Vec::new(); 4];
        let mut dyn_sinks: Vec<&mut dyn RecordSink> =
            sinks.iter_mut().map(|x| x as &mut dyn RecordSink).collect();
        let r = simulate_batch(&batch, &s, &ics, &mut dyn_sinks);
        let st = r[0].as_ref().unwrap();
        println!(
            "batch: {} steps, {} kernel steps",
            st.steps, st.kernel_steps
        );
        return;
    }
    let mut sink: Vec<Record> = Vec::new();
    let st = simulate(m, &s, &ic, &mut sink).unwrap();
    println!(
        "{} steps, {} Newton iterations",
        st.steps, st.newton_iterations
    );
}
