//! Long fixed-step runs that must not fail: Newton's iteration near a jump of
//! the mesh stiffness must not end a valid run (issue: simulation 1 at
//! dt = 1e-7 s stopped at t = 4.2157 s in the paper form and 2.7114 s in the
//! exact form with "Newton did not converge").
//!
//! Ignored by default (about 10 s each in release);
//! `cargo test --release -p geardyn --test long_runs -- --ignored` runs them.

use geardyn::integrate::{simulate, InitialCondition, Record, RecordSink, Settings};
use geardyn::model::{GearPairModel, MeshLaw};

/// Keeps the last record and counts them.
#[derive(Default)]
struct Last {
    count: u64,
    last: Option<Record>,
}

impl RecordSink for Last {
    fn record(&mut self, r: &Record) -> geardyn::Result<()> {
        self.count += 1;
        self.last = Some(*r);
        Ok(())
    }
}

fn ten_seconds(law: MeshLaw) {
    let model = GearPairModel::new(geardyn::presets::paper_system(1, law)).unwrap();
    let settings = Settings {
        dt: 1e-7,
        duration: 10.0,
        record_every: 100_000,
        ..Default::default()
    };
    let mut sink = Last::default();
    let stats = simulate(
        &model,
        &settings,
        &InitialCondition::StaticEquilibrium,
        &mut sink,
    )
    .unwrap_or_else(|e| panic!("{law:?} form: {e}"));
    assert_eq!(stats.steps, 100_000_000);
    assert_eq!(sink.count, 1001);
    let last = sink.last.unwrap();
    assert!((last.t - 10.0).abs() < 1e-9);
    // Still meshing under load: a deflection of micrometres.
    assert!(
        last.mesh.h > 0.0 && last.mesh.h < 1e-4,
        "h = {}",
        last.mesh.h
    );
}

#[test]
#[ignore = "slow: 1e8 steps; run with --ignored"]
fn simulation_1_runs_ten_seconds_at_dt_1e_7_in_the_paper_form() {
    ten_seconds(MeshLaw::Paper);
}

#[test]
#[ignore = "slow: 1e8 steps; run with --ignored"]
fn simulation_1_runs_ten_seconds_at_dt_1e_7_in_the_exact_form() {
    ten_seconds(MeshLaw::Exact);
}
