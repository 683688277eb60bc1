//! Which start reproduces the paper's gear peak at its natural frequency? Runs
//! simulations 1 and 5 from the static equilibrium computed without gravity, and
//! prints the gear's y amplitude in the paper's bin.
//! `cargo run --release -p geardyn --example ic_experiment -- [dt_s]`
use geardyn::analysis::paper::*;
use geardyn::integrate::*;
use geardyn::model::*;
use geardyn::presets::paper_system;
fn main() {
    let dt: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1e-7);
    for sim in [1usize, 5] {
        let mut p = paper_system(sim, MeshLaw::Paper);
        p.gravity = [0.0, 0.0];
        let u = static_equilibrium(&GearPairModel::new(p).unwrap()).unwrap();
        let opts = PaperOptions {
            run: SpectralRun {
                dt,
                initial: InitialCondition::Given { u, v: [0.0; 6] },
                ..Default::default()
            },
            ..Default::default()
        };
        let r = run_case(sim, &opts, false).unwrap();
        let t = PAPER_TABLE_3[sim - 1];
        for (c, (name, _)) in CHANNELS.iter().enumerate() {
            println!(
                "sim {sim} {name}: peak {:.3} um at {:.1}; paper bin {:.1}: {:.3} um (paper {:.3} um)",
                r.peaks[c].amplitude * 1e6, r.peaks[c].frequency, r.peaks[c].paper_bin_frequency, r.peaks[c].paper_bin_amplitude * 1e6, t[c]
            );
        }
    }
}
