//! Is the pinion's x response at the mesh frequency set by the direction of the
//! mesh force? Runs the paper's simulation 1 with racks of 20, 22.5, 25 and 30 deg
//! pressure angle and prints the x/y ratio of the pinion's amplitudes in the
//! mesh-frequency bin beside tan(alpha).
//! `cargo run --release -p geardyn --example force_direction_experiment -- [dt_s]`
use geardyn::analysis::spectrum::{amplitude_spectrum, Window};
use geardyn::geometry::GearPair;
use geardyn::integrate::*;
use geardyn::model::*;
use geardyn::presets::{paper_pair, paper_stiffness, paper_system};
fn main() {
    let dt: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1e-7);
    println!("| pressure angle (deg) | y_p in the mesh bin (um) | x_p in the mesh bin (um) | x/y | tan(alpha) at the static state |");
    println!("|---|---|---|---|---|");
    for deg in [20.0f64, 22.5, 25.0, 30.0] {
        let mut spec = paper_pair();
        spec.rack.pressure_angle = deg.to_radians();
        let pair = GearPair::new(&spec).expect("valid pair");
        let mut p = paper_system(1, MeshLaw::Paper);
        p.stiffness = paper_stiffness(&pair);
        let ratio = pair.gear.base_radius / pair.pinion.base_radius;
        p.load_torque = p.drive_torque * ratio;
        p.pair = pair;
        let m = GearPairModel::new(p).unwrap();
        let u0 = static_equilibrium(&m).unwrap();
        let psi = m.mesh_state(0.0, &u0, &[0.0; 6], None).psi;
        let s = Settings {
            dt,
            duration: 0.125 - 1e-5,
            record_every: (1e-5 / dt).round() as u64,
            ..Default::default()
        };
        let (rec, _) = simulate_collect(&m, &s, &InitialCondition::StaticEquilibrium).unwrap();
        let amp = |i: usize| {
            let x: Vec<f64> = rec.iter().map(|r| r.u[i]).collect();
            amplitude_spectrum(&x, 1e-5, Window::Rectangular, true)
                .unwrap()
                .amplitude_at(m.mesh_frequency())
                .1
        };
        let (y, x) = (amp(1), amp(0));
        println!(
            "| {deg} | {:.4} | {:.4} | {:.4} | {:.4} |",
            y * 1e6,
            x * 1e6,
            x / y,
            psi.tan()
        );
    }
}
