//! ns per step of four of the paper's simulations (1 to 4 unless given; dt =
//! 1e-9, 200,000 steps each), one by one and as one batch of four:
//! `cargo run --release -p geardyn --example batch_speed -- [paper|exact] [1,2,3,4]`.
use geardyn::integrate::*;
use geardyn::model::*;
use geardyn::presets::paper_system;

struct Null;
impl RecordSink for Null {
    fn record(&mut self, r: &Record) -> Result<(), String> {
        std::hint::black_box(r);
        Ok(())
    }
}

fn main() {
    let law = if std::env::args().nth(1).as_deref() == Some("exact") {
        MeshLaw::Exact
    } else {
        MeshLaw::Paper
    };
    let sims: Vec<usize> = std::env::args()
        .nth(2)
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or(vec![1, 2, 3, 4]);
    let models: Vec<GearPairModel> = sims
        .iter()
        .map(|&s| GearPairModel::new(paper_system(s, law)).unwrap())
        .collect();
    let steps = 200_000u64;
    let s = Settings {
        dt: 1e-9,
        duration: steps as f64 * 1e-9,
        record_every: 0,
        ..Default::default()
    };
    let ic = InitialCondition::StaticEquilibrium;
    for _ in 0..3 {
        let t = std::time::Instant::now();
        for m in &models {
            simulate(m, &s, &ic, &mut Null).unwrap();
        }
        let single = t.elapsed().as_secs_f64() / (4 * steps) as f64 * 1e9;
        let refs: Vec<&GearPairModel> = models.iter().collect();
        let mut sinks = [Null, Null, Null, Null];
        let mut dyn_sinks: Vec<&mut dyn RecordSink> =
            sinks.iter_mut().map(|x| x as &mut dyn RecordSink).collect();
        let t = std::time::Instant::now();
        let r = simulate_batch(&refs, &s, &[ic; 4], &mut dyn_sinks);
        let batch = t.elapsed().as_secs_f64() / (4 * steps) as f64 * 1e9;
        let ks: u64 = r.iter().map(|x| x.as_ref().unwrap().kernel_steps).sum();
        println!("{law:?}: one by one {single:.1} ns per step, batch of 4 {batch:.1} ns per step ({ks} kernel steps)");
    }
}
