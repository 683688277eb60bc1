//! What moves the pinion's highest peak from the second mesh harmonic to the
//! first? Runs the paper's simulation 1 with the scaled potential-energy shape
//! (the default), with a rectangular wave of the same extremes, and with the
//! default shape but polar inertias m r^2 instead of m r^2 / 2, and prints the
//! amplitudes at the mesh frequency and its second harmonic.
//! `cargo run --release -p geardyn --example stiffness_experiment -- [dt_s]`
use geardyn::analysis::spectrum::{amplitude_spectrum, Window};
use geardyn::integrate::*;
use geardyn::model::*;
use geardyn::presets::paper_system;
use geardyn::stiffness::{MeshStiffness, StiffnessShape};
fn main() {
    let dt: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1e-7);
    for shape in ["potential energy (scaled)", "rectangular", "inertia m r^2"] {
        let mut p = paper_system(1, MeshLaw::Paper);
        if shape == "inertia m r^2" {
            p.pair.pinion.inertia *= 2.0;
            p.pair.gear.inertia *= 2.0;
        }
        if shape == "rectangular" {
            let eps = p.pair.contact_ratio();
            p.stiffness = MeshStiffness::new(
                p.stiffness.mesh,
                StiffnessShape::Rectangular {
                    high: 5.093e8,
                    low: 3.024e8,
                    contact_ratio: eps,
                },
            );
        }
        let m = GearPairModel::new(p).unwrap();
        let every = (1e-5 / dt).round() as u64;
        let s = Settings {
            dt,
            duration: 0.125 - 1e-5,
            record_every: every,
            ..Default::default()
        };
        let (rec, _) = simulate_collect(&m, &s, &InitialCondition::StaticEquilibrium).unwrap();
        for (i, name) in [(1usize, "y_p"), (0, "x_p")] {
            let x: Vec<f64> = rec.iter().map(|r| r.u[i]).collect();
            let sp = amplitude_spectrum(&x, 1e-5, Window::Rectangular, true).unwrap();
            let pk = sp.highest_peak(None).unwrap();
            let wm = m.mesh_frequency();
            println!(
                "{shape}: {name} highest {:.3} um at {:.1} rad/s; bin 263 (13219.8): {:.3} um; 2nd harmonic bin: {:.3} um",
                pk.amplitude * 1e6, pk.frequency, sp.amplitude_at(13219.8).1 * 1e6, sp.amplitude_at(2.0 * wm).1 * 1e6
            );
        }
    }
}
