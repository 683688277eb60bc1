//! Compares the paper and exact mesh-law forms on the paper's simulation 1:
//! highest DFT peak (rectangular window, mean removed, 0.125 s) of each
//! translation, and the static state.
//!
//! `cargo run --release -p geardyn --example mesh_law_forms -- [dt_s] [sim]`

use geardyn::analysis::spectrum::{amplitude_spectrum, Window};
use geardyn::integrate::*;
use geardyn::model::*;
use geardyn::presets::paper_system;

fn main() {
    let mut args = std::env::args().skip(1);
    let dt: f64 = args
        .next()
        .map(|s| s.parse().expect("dt_s"))
        .unwrap_or(1e-8);
    let sim: usize = args.next().map(|s| s.parse().expect("sim")).unwrap_or(1);
    let out_dt = 1e-5;
    println!("simulation {sim}, dt = {dt:e} s, 0.125 s, rectangular window, mean removed");
    println!("| form | DOF | mean (um) | peak amplitude (um) | peak frequency (rad/s) | amplitude at the mesh-frequency bin (um) |");
    println!("|---|---|---|---|---|---|");
    for law in [MeshLaw::Paper, MeshLaw::Exact] {
        let m = GearPairModel::new(paper_system(sim, law)).expect("valid model");
        let s = Settings {
            dt,
            duration: 0.125,
            record_every: (out_dt / dt).round() as u64,
            ..Default::default()
        };
        let (rec, st) =
            simulate_collect(&m, &s, &InitialCondition::StaticEquilibrium).expect("run");
        // 12500 samples: drop the initial one so that the window is exactly 0.125 s.
        let rec = &rec[1..];
        for (i, name) in [(1usize, "y_p"), (0, "x_p"), (4, "y_g"), (3, "x_g")] {
            let x: Vec<f64> = rec.iter().map(|r| r.u[i]).collect();
            let spec = amplitude_spectrum(&x, out_dt, Window::Rectangular, true).expect("spectrum");
            let p = spec.highest_peak(None).expect("peak");
            let mean = x.iter().sum::<f64>() / x.len() as f64;
            let (_, at_mesh) = spec.amplitude_at(m.mesh_frequency());
            println!(
                "| {law:?} | {name} | {:.4} | {:.4} | {:.1} | {:.4} |",
                mean * 1e6,
                p.amplitude * 1e6,
                p.frequency,
                at_mesh * 1e6
            );
        }
        eprintln!(
            "{law:?}: {} steps, {:.1} s, {} contact losses",
            st.steps, st.wall_time_s, st.contact_losses
        );
    }
}
