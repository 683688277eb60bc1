//! Run-ups on a speed profile (kinematic drive): the constant-speed path
//! unchanged, the pair's mean rotation following the profile, and the mesh
//! carrying the load plus the torque that accelerates the gear.

use geardyn::integrate::*;
use geardyn::model::*;
use geardyn::presets::paper_system;

mod common;
use common::{dte_order_cut, mesh_order_cut, on_profile, ramp, record_differences};

#[test]
fn a_flat_ramp_is_the_constant_speed_run() {
    // A "ramp" from 628.32 to 628.32 rad/s runs on the reference stepper with a
    // zero acceleration: the records equal the constant-speed run's on the same
    // stepper, with and without unbalance.
    for sim in [1, 4] {
        let m0 = GearPairModel::new(paper_system(sim, MeshLaw::Exact)).unwrap();
        let w = m0.params.speeds[0];
        let m1 = on_profile(sim, MeshLaw::Exact, ramp(w, w, 0.01));
        let s = Settings {
            dt: 1e-7,
            duration: 2e-3,
            record_every: 100,
            kernel: Kernel::Reference,
            ..Default::default()
        };
        let ic = InitialCondition::StaticEquilibrium;
        let (a, _) = simulate_collect(&m0, &s, &ic).unwrap();
        let (b, _) = simulate_collect(&m1, &s, &ic).unwrap();
        assert_eq!(a.len(), b.len());
        for (ra, rb) in a.iter().zip(&b) {
            for i in 0..NDOF {
                let scale = if i % 3 == 2 { 1e-6 } else { 1e-7 };
                assert!(
                    (ra.u[i] - rb.u[i]).abs() <= 1e-9 * scale,
                    "sim {sim} t {} dof {i}: {} vs {}",
                    ra.t,
                    ra.u[i],
                    rb.u[i]
                );
            }
        }
    }
}

/// The mean of `f` over the records with t0 <= t < t1.
fn mean_over(rec: &[Record], (t0, t1): (f64, f64), f: impl Fn(&Record) -> f64) -> f64 {
    let sel: Vec<f64> = rec
        .iter()
        .filter(|r| r.t >= t0 && r.t < t1)
        .map(f)
        .collect();
    sel.iter().sum::<f64>() / sel.len() as f64
}

#[test]
fn along_a_ramp_the_mesh_carries_the_gears_inertia_torque() {
    // The drive accelerates both gears along the ramp (kinematic drive), so the
    // pair's rigid rotation does not drift from the nominal one, and the mesh
    // force's mean is the load's T_p / r_bp plus what accelerates the gear:
    // J_g alpha r_bp / r_bg^2 (quasi-static, docs/theory/runup.md). Without
    // the drive's inertia torque the deviation would grow as alpha t^2 / 2
    // (about 25 rad here).
    for law in [MeshLaw::Paper, MeshLaw::Exact] {
        let (w0, w1, dur) = (400.0, 600.0, 0.1);
        let m = on_profile(1, law, ramp(w0, w1, dur));
        let s = Settings {
            dt: 1e-7,
            duration: 0.15,
            record_every: 10,
            ..Default::default()
        };
        let (rec, _) = simulate_collect(&m, &s, &InitialCondition::StaticEquilibrium).unwrap();
        let rb = m.base_radii();
        let jg = m.inertias()[1];
        let alpha = (w1 - w0) / dur;
        let mean_force = |t0: f64, t1: f64| mean_over(&rec, (t0, t1), |r| r.mesh.force);
        let load = m.params.drive_torque / rb[0];
        let inertia = jg * alpha * rb[0] / (rb[1] * rb[1]);
        let during = mean_force(0.03, 0.09);
        let after = mean_force(0.12, 0.15);
        assert!(
            (during - load - inertia).abs() < 0.03 * inertia,
            "{law:?}: mean mesh force {during:.1} N during the ramp, want {load:.1} + {inertia:.1} N"
        );
        assert!(
            (after - load).abs() < 0.03 * inertia,
            "{law:?}: mean mesh force {after:.1} N after the ramp, want {load:.1} N"
        );
        let drift = rec.iter().map(|r| r.u[2].abs()).fold(0.0, f64::max);
        assert!(drift < 1e-3, "{law:?}: pinion deviation up to {drift} rad");
    }
}

#[test]
fn bad_profiles_are_refused_by_the_model() {
    let mut p = paper_system(1, MeshLaw::Exact);
    p.speed_profile = Some(ramp(628.32, 0.0, 1.0));
    p.speeds = [628.32, -239.9];
    let e = GearPairModel::new(p.clone()).unwrap_err();
    assert_eq!(e.field(), Some("operating.speed_profile.to_rad_s"), "{e}");
    p.speed_profile = Some(ramp(300.0, 600.0, 1.0));
    let e = GearPairModel::new(p).unwrap_err();
    assert_eq!(e.field(), Some("speeds.pinion"), "{e}");
}

/// Fixed steps, and the adaptive steps' largest, must resolve the mesh period
/// 2 pi / (z_p Omega_p) at the highest speed of the profile 8 times over:
/// a step just inside passes, one just outside is refused naming
/// integrator.dt_s, by the settings' check, by `simulate` (which runs the
/// check itself, for models built in code) and by `simulate_batch` for that
/// model alone; a model without a mesh has no mesh period to resolve.
#[test]
fn steps_too_long_for_the_mesh_period_are_refused() {
    let m = on_profile(1, MeshLaw::Exact, ramp(300.0, 1300.0, 0.01));
    let z = m.params.pair.pinion.teeth as f64;
    let period = 2.0 * std::f64::consts::PI / (z * 1300.0);
    let inside = period / MIN_STEPS_PER_MESH_PERIOD * (1.0 - 1e-9);
    let outside = period / MIN_STEPS_PER_MESH_PERIOD * (1.0 + 1e-9);
    let s = |dt: f64| Settings {
        dt,
        duration: 20.0 * dt,
        record_every: 0,
        ..Default::default()
    };
    assert!(s(inside).check_mesh_steps(&m).is_ok());
    let e = s(outside).check_mesh_steps(&m).unwrap_err();
    assert_eq!(e.field(), Some("integrator.dt_s"), "{e}");
    assert!(e.to_string().contains("1300 rad/s"), "{e}");
    let ic = InitialCondition::StaticEquilibrium;
    assert!(simulate(&m, &s(inside), &ic, &mut Vec::new()).is_ok());
    let e = simulate(&m, &s(outside), &ic, &mut Vec::new()).unwrap_err();
    assert_eq!(e.field(), Some("integrator.dt_s"), "{e}");
    // At constant speed the pinion's speed sets the period.
    let c = GearPairModel::new(paper_system(1, MeshLaw::Exact)).unwrap();
    let w = c.params.speeds[0];
    let long = 2.0 * std::f64::consts::PI / (z * w) / MIN_STEPS_PER_MESH_PERIOD * 1.01;
    assert_eq!(
        s(long).check_mesh_steps(&c).unwrap_err().field(),
        Some("integrator.dt_s")
    );
    // The adaptive steps' largest step counts, not the output interval.
    let adaptive = |dt_max: f64| Settings {
        adaptive: Some(Adaptive {
            dt_max,
            ..Default::default()
        }),
        ..s(inside)
    };
    assert!(adaptive(inside).check_mesh_steps(&m).is_ok());
    assert!(adaptive(outside).check_mesh_steps(&m).is_err());
    // In a batch only the model whose mesh the steps miss is refused.
    let slow = on_profile(1, MeshLaw::Exact, ramp(300.0, 600.0, 0.01));
    let mut sinks: Vec<Vec<Record>> = vec![Vec::new(), Vec::new()];
    let mut refs: Vec<&mut dyn RecordSink> =
        sinks.iter_mut().map(|x| x as &mut dyn RecordSink).collect();
    let out = simulate_batch(&[&slow, &m], &s(outside), &[ic, ic], &mut refs);
    assert!(out[0].is_ok());
    assert_eq!(
        out[1].as_ref().unwrap_err().field(),
        Some("integrator.dt_s")
    );
    let mut free = paper_system(1, MeshLaw::Exact);
    free.mesh_enabled = false;
    let free = GearPairModel::new(free).unwrap();
    assert!(s(1.0).check_mesh_steps(&free).is_ok());
}

/// examples/paper/runup.toml with its ramp replaced by `profile` (the
/// `[operating.speed_profile]` table's lines), as a model.
fn runup_config_with(profile: &str) -> geardyn::error::Result<GearPairModel> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/paper/runup.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let ramp = "kind = \"ramp\"";
    let start = text.find(ramp).unwrap();
    let end = text[start..].find("\n\n").unwrap() + start;
    let text = format!("{}{}{}", &text[..start], profile, &text[end..]);
    geardyn::config::Config::from_toml_str_at(&text, path)?.model()
}

#[test]
fn a_torque_driven_runup_follows_its_rigid_body_rotation() {
    // 300 N m at constant speed; 400 N m for 50 ms, then 250 N m for 30 ms:
    // J_eq Omega' = T - T_p with J_eq = J_p + rho^2 J_g (no unbalance), the
    // speed linear over each interval and constant after, the drive's torque
    // T_p + J_eq Omega' the table's.
    let m = runup_config_with(
        "kind = \"torque\"\ntime_s = [0.0, 0.05, 0.08]\ndrive_torque_n_m = [400.0, 250.0]",
    )
    .unwrap();
    let j = m.inertias();
    let rho = m.speed_ratio();
    let jeq = j[0] + rho * rho * j[1];
    let tp = m.params.drive_torque;
    assert_eq!(tp, 300.0);
    let w1 = 60.0 + 100.0 / jeq * 0.05;
    let w2 = w1 - 50.0 / jeq * 0.03;
    match m.params.speed_profile.as_ref().unwrap() {
        SpeedProfile::Table { times, speeds } => {
            assert_eq!(times, &[0.0, 0.05, 0.08]);
            for (got, want) in speeds.iter().zip([60.0, w1, w2]) {
                assert!((got - want).abs() < 1e-12 * want, "{got} vs {want}");
            }
        }
        other => panic!("a torque profile becomes a speed table, not {other:?}"),
    }
    for (t, torque) in [(0.02, 400.0), (0.07, 250.0), (0.1, 300.0)] {
        let (_, _, accel) = m.nominal(0, t);
        let drive = tp + m.drive_inertia() * accel;
        assert!((drive - torque).abs() < 1e-9 * torque, "t {t}: {drive} N m");
    }
    // Integrated: the pinion's speed (nominal plus the deviation's rate)
    // follows the rigid-body rotation.
    let s = Settings {
        dt: 1e-7,
        duration: 0.1,
        record_every: 100,
        ..Default::default()
    };
    let (rec, _) = simulate_collect(&m, &s, &InitialCondition::StaticEquilibrium).unwrap();
    let speed_at = |t0: f64, t1: f64| mean_over(&rec, (t0, t1), |r| m.nominal(0, r.t).1 + r.v[2]);
    let mid = |t: f64| {
        if t < 0.05 {
            60.0 + 100.0 / jeq * t
        } else {
            w1 - 50.0 / jeq * (t - 0.05)
        }
    };
    for (t0, t1) in [(0.02, 0.03), (0.06, 0.07), (0.09, 0.1)] {
        let want = mid(f64::min(0.5 * (t0 + t1), 0.08));
        let got = speed_at(t0, t1);
        assert!(
            (got - want).abs() < 1e-3 * want,
            "{t0}..{t1} s: {got} rad/s, want {want}"
        );
    }
    // And the mesh carries the load plus the torque that accelerates the
    // gear, J_g alpha r_bp / r_bg^2 (quasi-static), in each interval.
    let rb = m.base_radii();
    let load = tp / rb[0];
    for (t0, t1, alpha) in [
        (0.02, 0.045, 100.0 / jeq),
        (0.06, 0.075, -50.0 / jeq),
        (0.09, 0.1, 0.0),
    ] {
        let mean = mean_over(&rec, (t0, t1), |r| r.mesh.force);
        let inertia = j[1] * alpha * rb[0] / (rb[1] * rb[1]);
        assert!(
            (mean - load - inertia).abs() < 0.03 * (100.0 / jeq) * j[1] * rb[0] / (rb[1] * rb[1]),
            "{t0}..{t1} s: mean mesh force {mean:.1} N, want {load:.1} + {inertia:.1} N"
        );
    }
}

#[test]
fn bad_torque_profiles_are_refused_naming_the_key() {
    let cases = [
        // One torque per interval: as many torques as times is one too many.
        (
            "kind = \"torque\"\ntime_s = [0.0, 0.1]\ndrive_torque_n_m = [400.0, 300.0]",
            "operating.speed_profile.drive_torque_n_m",
        ),
        // A braking torque that stops the pinion within its interval.
        (
            "kind = \"torque\"\ntime_s = [0.0, 0.1, 1.0]\ndrive_torque_n_m = [300.0, -1.0e4]",
            "operating.speed_profile.drive_torque_n_m[1]",
        ),
        (
            "kind = \"torque\"\ntime_s = [0.0, 0.1]\ndrive_torque_n_m = [nan]",
            "operating.speed_profile.drive_torque_n_m[0]",
        ),
        (
            "kind = \"torque\"\ntime_s = [0.0, 0.2, 0.1]\ndrive_torque_n_m = [400.0, 300.0]",
            "operating.speed_profile.time_s[2]",
        ),
        (
            "kind = \"torque\"\ntime_s = [0.0, 0.1]\nspeed_rad_s = [60.0, 70.0]",
            "operating.speed_profile.speed_rad_s",
        ),
        (
            "kind = \"table\"\ntime_s = [0.0, 0.1]\nspeed_rad_s = [60.0, 70.0]\ndrive_torque_n_m = [1.0]",
            "operating.speed_profile.drive_torque_n_m",
        ),
    ];
    for (profile, key) in cases {
        let e = runup_config_with(profile).unwrap_err();
        assert_eq!(e.field(), Some(key), "{profile}: {e}");
    }
}

#[test]
fn a_deceleration_the_load_cannot_carry_has_no_static_state() {
    // The paper's pair carries a pinion deceleration of up to
    // T_p r_bg^2 / (J_g r_bp^2) (about 1.2e4 rad/s^2) on the drive flanks; a
    // harder one at t = 0 is refused, naming the profile, and a gentler one starts.
    let m = on_profile(1, MeshLaw::Paper, ramp(900.0, 300.0, 0.02));
    let e = static_equilibrium(&m).unwrap_err();
    assert_eq!(e.field(), Some("operating.speed_profile"), "{e}");
    assert!(e.to_string().contains("decelerates"), "{e}");
    let gentle = on_profile(1, MeshLaw::Paper, ramp(900.0, 860.0, 0.02));
    static_equilibrium(&gentle).unwrap();
}

/// The DTE's mesh order 1 of the paper's simulation 1 at the constant pinion
/// speed `w` (rad/s): from its static state at dt = 1e-7, 0.03 s to settle,
/// then 8 revolutions.
fn constant_speed_mesh_order(w: f64, law: MeshLaw) -> f64 {
    let mut p = paper_system(1, law);
    let ratio = p.speeds[1] / p.speeds[0];
    p.speeds = [w, w * ratio];
    let m = GearPairModel::new(p).unwrap();
    let skip = 0.03;
    let s = Settings {
        dt: 1e-7,
        duration: skip + 8.0 * 2.0 * std::f64::consts::PI / w + 2e-3,
        record_every: 100,
        ..Default::default()
    };
    let (rec, _) = simulate_collect(&m, &s, &InitialCondition::StaticEquilibrium).unwrap();
    let settled: Vec<Record> = rec.into_iter().filter(|r| r.t >= skip).collect();
    dte_order_cut(&m, &settled, 8, 0.0).amplitudes[0][0]
}

#[test]
fn a_slow_ramps_order_cut_is_the_constant_speed_sweep() {
    // The paper's simulation 1 (paper form) ramped from 850 to 1300 rad/s in
    // 0.9 s, against constant-speed runs every 20 rad/s (the speed sweep's
    // step, examples/paper/speed_sweep.toml), each from its static state with
    // 0.03 s to settle and 8 revolutions analysed. The DTE's mesh order 1:
    // away from the resonance peak the ramp's cut (interpolated to the
    // sweep's speeds) is within 5 % of the sweep's; it is larger by the load
    // that accelerates the gear, J_g alpha r_bp / r_bg^2 over T_p / r_bp
    // (4.3 % here; the fluctuation of the DTE grows with the load), and with
    // that factor within 1.5 %. The peaks are within one speed step.
    let law = MeshLaw::Paper;
    let (w0, w1, dur, step) = (850.0, 1300.0, 0.9, 20.0);
    let m = on_profile(1, law, ramp(w0, w1, dur));
    let s = Settings {
        dt: 1e-7,
        duration: dur,
        record_every: 100,
        ..Default::default()
    };
    let (rec, _) = simulate_collect(&m, &s, &InitialCondition::StaticEquilibrium).unwrap();
    let cut = dte_order_cut(&m, &rec, 4, 0.5);
    let rb = m.base_radii();
    let alpha = (w1 - w0) / dur;
    let load_factor =
        1.0 + m.inertias()[1] * alpha * rb[0] / (rb[1] * rb[1]) / (m.params.drive_torque / rb[0]);
    let mut sweep = Vec::new();
    let mut w = 870.0;
    while w <= 1280.0 {
        sweep.push((w, constant_speed_mesh_order(w, law)));
        w += step;
    }
    let at = |w: f64| {
        let i = cut.speeds.partition_point(|&v| v < w);
        let f = (w - cut.speeds[i - 1]) / (cut.speeds[i] - cut.speeds[i - 1]);
        cut.amplitudes[0][i - 1] + f * (cut.amplitudes[0][i] - cut.amplitudes[0][i - 1])
    };
    let (w_peak, _) = sweep
        .iter()
        .copied()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let ramp_peak = (0..cut.speeds.len())
        .max_by(|&a, &b| cut.amplitudes[0][a].total_cmp(&cut.amplitudes[0][b]))
        .map(|b| cut.speeds[b])
        .unwrap();
    assert!(
        (ramp_peak - w_peak).abs() <= step,
        "peak: ramp {ramp_peak:.1} rad/s, sweep {w_peak:.1} rad/s"
    );
    let mut compared = 0;
    for &(w, a) in &sweep {
        if (w - w_peak).abs() <= 2.0 * step {
            continue;
        }
        let r = at(w) / a;
        assert!((r - 1.0).abs() < 0.05, "{w} rad/s: ramp / sweep = {r:.4}");
        assert!(
            (r / load_factor - 1.0).abs() < 0.015,
            "{w} rad/s: ramp / sweep = {r:.4}, load factor {load_factor:.4}"
        );
        compared += 1;
    }
    assert!(compared >= 15, "{compared}");
}

/// The records of `m` from its static state on the specialised kernel and on
/// the reference stepper, with the kernel's statistics.
fn on_both_steppers(
    m: &GearPairModel,
    dt: f64,
    duration: f64,
) -> (Vec<Record>, Stats, Vec<Record>) {
    let s = Settings {
        dt,
        duration,
        record_every: (duration / dt / 300.0).round().max(1.0) as u64,
        ..Default::default()
    };
    let reference = Settings {
        kernel: Kernel::Reference,
        ..s
    };
    let ic = InitialCondition::StaticEquilibrium;
    let (fast, stats) = simulate_collect(m, &s, &ic).unwrap();
    let (slow, _) = simulate_collect(m, &reference, &ic).unwrap();
    (fast, stats, slow)
}

#[test]
fn the_kernel_follows_the_reference_stepper_along_a_profile() {
    // Ramps and tables, accelerating and decelerating (within what the load
    // carries: a deceleration beyond about 1.2e4 rad/s^2 would turn the mesh
    // force of the paper's pair onto the coast flanks), with and without
    // unbalance, in both forms, across the profiles' knots: the specialised kernel takes the steps and its records
    // are the reference stepper's to rounding (the tolerances of
    // the_specialised_kernel_follows_the_reference_stepper, tests/dynamics.rs).
    let table = || SpeedProfile::Table {
        times: vec![0.0, 4e-3, 6e-3, 9e-3],
        speeds: vec![500.0, 530.0, 530.0, 521.0],
    };
    let cases = [
        (
            "sim 1 paper ramp",
            on_profile(1, MeshLaw::Paper, ramp(500.0, 560.0, 0.012)),
            1e-7,
            0.012,
        ),
        (
            "sim 1 exact ramp",
            on_profile(1, MeshLaw::Exact, ramp(900.0, 880.0, 0.01)),
            1e-7,
            0.012,
        ),
        (
            "sim 4 paper table",
            on_profile(4, MeshLaw::Paper, table()),
            1e-7,
            0.01,
        ),
        (
            "sim 4 exact table",
            on_profile(4, MeshLaw::Exact, table()),
            1e-7,
            0.01,
        ),
        (
            "sim 6 exact ramp dt 1e-9",
            on_profile(6, MeshLaw::Exact, ramp(600.0, 603.0, 6e-4)),
            1e-9,
            8e-4,
        ),
    ];
    for (name, m, dt, duration) in &cases {
        let (fast, sf, slow) = on_both_steppers(m, *dt, *duration);
        assert!(
            sf.kernel_steps as f64 >= 0.9 * sf.steps as f64,
            "{name}: the kernel took {} of {} steps",
            sf.kernel_steps,
            sf.steps
        );
        let [worst, scale, worst_force, force_scale] = record_differences(m, &fast, &slow);
        assert!(
            worst <= 1e-10 * scale,
            "{name}: displacements differ by {worst:e} m of {scale:e} m"
        );
        assert!(
            worst_force <= 1e-7 * force_scale,
            "{name}: mesh force differs by {worst_force:e} N of {force_scale:e} N"
        );
        eprintln!(
            "{name}: {} of {} steps in the kernel, largest difference {worst:.2e} of {scale:.2e} m, force {worst_force:.2e} of {force_scale:.2e} N",
            sf.kernel_steps, sf.steps
        );
    }
}

#[test]
fn a_batch_of_run_ups_is_its_single_runs_bit_for_bit() {
    // Run-ups share a batch (a constant-speed model goes alone): each
    // simulation's records are its single run's to the last bit.
    let models = [
        on_profile(1, MeshLaw::Paper, ramp(400.0, 900.0, 0.02)),
        on_profile(2, MeshLaw::Paper, ramp(900.0, 860.0, 0.02)),
        on_profile(4, MeshLaw::Paper, ramp(600.0, 650.0, 2e-3)),
        GearPairModel::new(paper_system(3, MeshLaw::Paper)).unwrap(),
    ];
    let s = Settings {
        dt: 1e-7,
        duration: 5e-3,
        record_every: 7,
        ..Default::default()
    };
    let ic = InitialCondition::StaticEquilibrium;
    let refs: Vec<&GearPairModel> = models.iter().collect();
    let mut outs: Vec<Vec<Record>> = vec![Vec::new(); models.len()];
    {
        let mut sinks: Vec<&mut dyn RecordSink> =
            outs.iter_mut().map(|o| o as &mut dyn RecordSink).collect();
        let ics = vec![ic; models.len()];
        for r in simulate_batch(&refs, &s, &ics, &mut sinks) {
            r.unwrap();
        }
    }
    for (i, m) in models.iter().enumerate() {
        let (single, _) = simulate_collect(m, &s, &ic).unwrap();
        assert_eq!(single.len(), outs[i].len(), "model {i}");
        for (a, b) in single.iter().zip(&outs[i]) {
            for k in 0..NDOF {
                assert_eq!(
                    a.u[k].to_bits(),
                    b.u[k].to_bits(),
                    "model {i} t {} dof {k}",
                    a.t
                );
            }
            assert_eq!(
                a.mesh.force.to_bits(),
                b.mesh.force.to_bits(),
                "model {i} t {}",
                a.t
            );
        }
    }
}

/// What a long run keeps of each record: the DTE and the pinion angle.
struct DteAndAngle<'m> {
    model: &'m GearPairModel,
    dte: Vec<f64>,
    angle: Vec<f64>,
}

impl RecordSink for DteAndAngle<'_> {
    fn record(&mut self, r: &Record) -> geardyn::Result<()> {
        self.dte.push(r.mesh.dte);
        self.angle.push(self.model.nominal(0, r.t).0 + r.u[2]);
        Ok(())
    }
}

/// A run-up from `from` to `to` (rad/s) as a speed table with knots every
/// 10 rad/s: the speed rises by `per_rev` rad/s per revolution of the pinion
/// (an exponential in time), at most at `max_accel` rad/s^2.
fn slow_runup(from: f64, to: f64, per_rev: f64, max_accel: f64) -> SpeedProfile {
    let (mut times, mut speeds) = (vec![0.0], vec![from]);
    let mut w = from;
    while w < to {
        let next = (w + 10.0).min(to);
        let mid = 0.5 * (w + next);
        let accel = (per_rev / (2.0 * std::f64::consts::PI) * mid).min(max_accel);
        times.push(times.last().unwrap() + (next - w) / accel);
        speeds.push(next);
        w = next;
    }
    SpeedProfile::Table { times, speeds }
}

#[test]
#[ignore = "slow: an 11 s run-up and the 63-speed sweep (about 2e8 steps); run with --ignored"]
fn a_slow_runup_over_the_whole_sweep_range_is_the_constant_speed_sweep() {
    // The paper's simulation 1 (paper form) run up over the speed sweep's
    // whole range (examples/paper/speed_sweep.toml: 60 to 1300 rad/s, 63
    // speeds 20 rad/s apart), slowly: 20 rad/s every 8 revolutions, at most
    // 150 rad/s^2 (the gear's inertia load then adds at most 1.3 % to the
    // mesh load). Against constant-speed runs at the sweep's speeds, each from
    // its static state, 0.03 s to settle and 8 revolutions analysed: the DTE's
    // mesh order 1 within 5 % more than two speed steps from every peak of
    // the sweep, and each peak of the sweep matched by one of the ramp within
    // one speed step.
    let law = MeshLaw::Paper;
    let (w0, w1, step) = (60.0, 1300.0, 20.0);
    let profile = slow_runup(w0, w1, step / 8.0, 150.0);
    let SpeedProfile::Table { times, .. } = &profile else {
        unreachable!()
    };
    let duration = *times.last().unwrap();
    let m = on_profile(1, law, profile.clone());
    let dt = 1e-7;
    let s = Settings {
        dt,
        duration,
        record_every: 100,
        ..Default::default()
    };
    let mut sink = DteAndAngle {
        model: &m,
        dte: Vec::new(),
        angle: Vec::new(),
    };
    let stats = simulate(&m, &s, &InitialCondition::StaticEquilibrium, &mut sink).unwrap();
    let cut = mesh_order_cut(&m, &sink.dte, 100.0 * dt, &sink.angle, 4, 0.5);
    // The sweep, on the cores there are.
    let speeds: Vec<f64> = (0..63).map(|i| w0 + step * i as f64).collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut sweep = vec![0.0; speeds.len()];
    std::thread::scope(|sc| {
        for (chunk, out) in speeds
            .chunks(speeds.len().div_ceil(threads))
            .zip(sweep.chunks_mut(speeds.len().div_ceil(threads)))
        {
            sc.spawn(move || {
                for (&w, o) in chunk.iter().zip(out.iter_mut()) {
                    *o = constant_speed_mesh_order(w, law);
                }
            });
        }
    });
    let at = |w: f64| {
        let i = cut
            .speeds
            .partition_point(|&v| v < w)
            .clamp(1, cut.speeds.len() - 1);
        let f = (w - cut.speeds[i - 1]) / (cut.speeds[i] - cut.speeds[i - 1]);
        cut.amplitudes[0][i - 1] + f * (cut.amplitudes[0][i] - cut.amplitudes[0][i - 1])
    };
    // The sweep's peaks: its local maxima.
    let peaks: Vec<usize> = (1..speeds.len() - 1)
        .filter(|&i| sweep[i] > sweep[i - 1] && sweep[i] >= sweep[i + 1])
        .collect();
    let mut report = String::new();
    for &i in &peaks {
        let w = speeds[i];
        // The ramp's highest point within two steps of the sweep's peak.
        let best = (0..cut.speeds.len())
            .filter(|&b| (cut.speeds[b] - w).abs() <= 2.0 * step)
            .max_by(|&a, &b| cut.amplitudes[0][a].total_cmp(&cut.amplitudes[0][b]))
            .map(|b| cut.speeds[b])
            .unwrap();
        report += &format!("peak {w:.0} rad/s: ramp's at {best:.1}\n");
        assert!(
            (best - w).abs() <= step,
            "the sweep's peak at {w:.0} rad/s, the ramp's at {best:.1} rad/s"
        );
    }
    // The ramp's acceleration where it passes the speed w.
    let SpeedProfile::Table { speeds: knots, .. } = &profile else {
        unreachable!()
    };
    let accel_at = |w: f64| {
        let i = knots.partition_point(|&v| v <= w).clamp(1, knots.len() - 1) - 1;
        (knots[i + 1] - knots[i]) / (times[i + 1] - times[i])
    };
    let rb = m.base_radii();
    let inertia_load = m.inertias()[1] * rb[0] / (rb[1] * rb[1]) / (m.params.drive_torque / rb[0]);
    let mut compared = 0;
    let (mut worst, mut worst_loaded) = (0.0f64, 0.0f64);
    for (i, (&w, &a)) in speeds.iter().zip(&sweep).enumerate() {
        if peaks.iter().any(|&p| (speeds[p] - w).abs() <= 2.0 * step) || w < cut.speeds[0] {
            continue;
        }
        let r = at(w) / a;
        // The load factor 1 + J_g alpha r_bp / r_bg^2 / (T_p / r_bp) at the
        // ramp's acceleration there (docs/theory/runup.md).
        let load_factor = 1.0 + inertia_load * accel_at(w);
        report +=
            &format!("{i} {w:.0} rad/s: ramp / sweep = {r:.4}, load factor {load_factor:.4}\n");
        worst = worst.max((r - 1.0).abs());
        worst_loaded = worst_loaded.max((r / load_factor - 1.0).abs());
        compared += 1;
    }
    eprintln!(
        "{report}{compared} speeds compared, worst {worst:.4}; {} steps, {} in the kernel",
        stats.steps, stats.kernel_steps
    );
    assert!(worst < 0.05, "{report}");
    // With the inertia load accounted for, within 0.5 %.
    assert!(worst_loaded < 0.005, "{report}");
    assert!(compared >= 20, "{compared} speeds compared");
}
