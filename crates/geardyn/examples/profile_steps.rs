//! Runs 20,000 Newmark steps of the paper's simulation 1 (dt = 1e-9, exact form)
//! for a profiler: `valgrind --tool=callgrind target/release/examples/profile_steps [paper|exact] [SIM]`
//! (simulation 1 unless SIM is given).
use geardyn::integrate::*;
use geardyn::model::*;
use geardyn::presets::paper_system;
fn main() {
    let law = if std::env::args().nth(1).as_deref() == Some("paper") {
        MeshLaw::Paper
    } else {
        MeshLaw::Exact
    };
    let sim = std::env::args()
        .nth(2)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1);
    let m = GearPairModel::new(paper_system(sim, law)).unwrap();
    let u = static_equilibrium(&m).unwrap();
    let s = Settings {
        dt: 1e-9,
        duration: 20_000e-9,
        record_every: 0,
        ..Default::default()
    };
    let mut sink: Vec<Record> = Vec::new();
    let st = simulate(
        &m,
        &s,
        &InitialCondition::Given { u, v: [0.0; 6] },
        &mut sink,
    )
    .unwrap();
    println!(
        "{} steps, {} Newton iterations",
        st.steps, st.newton_iterations
    );
}
