//! Linear modes of the gear pair against free vibration of the model itself,
//! in both forms of the mesh law (the paper form's stiffness matrix is not
//! symmetric), and the eigensolver on systems with known answers.

mod common;
use common::crossings;
use geardyn::analysis::paper::{natural_frequencies, natural_modes};
use geardyn::analysis::spectrum::{amplitude_spectrum, Window};
use geardyn::integrate::*;
use geardyn::model::linear::LinearSystem;
use geardyn::model::*;
use geardyn::presets::paper_system;
use geardyn::stiffness::{MeshStiffness, StiffnessShape};

/// Simulation `sim` of the paper with the mesh stiffness held at `k`, no damping.
fn constant_undamped(sim: usize, law: MeshLaw, k: f64) -> GearPairModel {
    let mut p = paper_system(sim, law);
    let mesh = p.stiffness.mesh;
    p.stiffness = MeshStiffness::new(
        mesh,
        StiffnessShape::Rectangular {
            high: k,
            low: k,
            contact_ratio: p.pair.contact_ratio(),
        },
    );
    for s in &mut p.supports {
        s.cx = 0.0;
        s.cy = 0.0;
    }
    p.mesh_damping_ratio = 0.0;
    GearPairModel::new(p).unwrap()
}

/// The mean of the potential-energy stiffness over a mesh period at the
/// centre distance of the static state of simulation `sim`.
fn loaded_mean_stiffness(sim: usize, law: MeshLaw) -> f64 {
    let m = GearPairModel::new(paper_system(sim, law)).unwrap();
    let u0 = static_equilibrium(&m).unwrap();
    let d = m.mesh_state(0.0, &u0, &[0.0; 6], None).centre_distance;
    m.params.stiffness.extremes(d, 4096).2
}

#[test]
fn natural_frequencies_match_the_free_vibration_spectrum() {
    // The paper's simulations 1 (supports 1e8 N/m) and 5 (5e7 N/m): the
    // frequencies `natural_frequencies` gives for the potential-energy model
    // against the spectrum of a free vibration of the same system with the mesh
    // stiffness held at the mean the linearisation uses, undamped, from a
    // small displacement off the static state that excites every mode.
    let dt = 1e-6;
    let duration = 0.25;
    for law in [MeshLaw::Paper, MeshLaw::Exact] {
        for sim in [1, 5] {
            let pem = GearPairModel::new(paper_system(sim, law)).unwrap();
            let w = natural_frequencies(&pem).unwrap();
            assert!(
                w[0] < 1e-3 * w[1],
                "{law:?} sim {sim}: rigid-body mode first"
            );
            let m = constant_undamped(sim, law, loaded_mean_stiffness(sim, law));
            let u0 = static_equilibrium(&m).unwrap();
            let rb = m.base_radii();
            let a = 1e-8;
            let du = [
                a,
                -0.6 * a,
                0.8 * a / rb[0],
                -0.5 * a,
                0.9 * a,
                -0.7 * a / rb[1],
            ];
            let u: Vec6 = std::array::from_fn(|i| u0[i] + du[i]);
            let s = Settings {
                dt,
                duration,
                record_every: 1,
                ..Default::default()
            };
            let (rec, _) =
                simulate_collect(&m, &s, &InitialCondition::Given { u, v: [0.0; 6] }).unwrap();
            // Rotations as arc lengths on the base circles (m).
            let scale = [1.0, 1.0, rb[0], 1.0, 1.0, rb[1]];
            let spectra: Vec<_> = (0..NDOF)
                .map(|i| {
                    let x: Vec<f64> = rec.iter().map(|r| r.u[i] * scale[i]).collect();
                    amplitude_spectrum(&x, dt, Window::Hann, true).unwrap()
                })
                .collect();
            for (k, &wk) in w.iter().enumerate().skip(1) {
                // The strongest peak within 2 % of the prediction, over the DOFs;
                // it must be a true local maximum, not the flank of a neighbour.
                let band = (0.98 * wk, 1.02 * wk);
                let (i, peak) = spectra
                    .iter()
                    .enumerate()
                    .filter_map(|(i, sp)| sp.highest_peak(Some(band)).map(|p| (i, p)))
                    .max_by(|a, b| a.1.amplitude.total_cmp(&b.1.amplitude))
                    .unwrap();
                let amps = &spectra[i].amplitudes;
                assert!(
                    amps[peak.bin] > amps[peak.bin - 1] && amps[peak.bin] > amps[peak.bin + 1],
                    "{law:?} sim {sim} mode {k}: no spectral peak within 2 % of {wk:.1} rad/s \
                     (highest {:.1} rad/s in {})",
                    peak.frequency,
                    DOF_NAMES[i]
                );
                let rel = (peak.interpolated_frequency - wk).abs() / wk;
                assert!(
                    rel < 1e-3,
                    "{law:?} sim {sim} mode {k}: free vibration at {:.1} rad/s ({}), \
                     linear {wk:.1} rad/s ({rel:.2e})",
                    peak.interpolated_frequency,
                    DOF_NAMES[i]
                );
            }
        }
    }
}

#[test]
fn each_mode_vibrates_alone_at_its_frequency() {
    // Started along one mode shape, the system stays in that mode: its modal
    // coordinate (left eigenvector) oscillates at the eigenfrequency and the
    // others stay at zero. Simulation 1, mesh stiffness held constant, undamped.
    let dt = 1e-7;
    for law in [MeshLaw::Paper, MeshLaw::Exact] {
        let k = loaded_mean_stiffness(1, law);
        let m = constant_undamped(1, law, k);
        let u0 = static_equilibrium(&m).unwrap();
        let modes = m.linearise_numeric(0.0, &u0, k).modes();
        let pem = GearPairModel::new(paper_system(1, law)).unwrap();
        let modes_pem = natural_modes(&pem).unwrap();
        for j in 0..NDOF {
            assert_eq!(modes.growth_rates[j], 0.0, "{law:?} mode {j}");
            assert_eq!(modes_pem.growth_rates[j], 0.0, "{law:?} mode {j}");
            // The potential-energy model about its own static state (solved with
            // the mean stiffness at its loaded centre distance), with the same k:
            // the same modes, to the rounding of the equilibrium's iteration.
            let d = (modes_pem.frequencies[j] - modes.frequencies[j]).abs();
            assert!(
                d <= 1e-9 * modes.frequencies[j],
                "{law:?} mode {j}: {d} rad/s"
            );
        }
        for (kk, &w) in modes.frequencies.iter().enumerate().skip(1) {
            let shape = modes.shapes[kk];
            let a = 1e-9 / shape.iter().map(|x| x.abs()).fold(0.0, f64::max);
            let u: Vec6 = std::array::from_fn(|i| u0[i] + a * shape[i]);
            let s = Settings {
                dt,
                duration: 12.0 * 2.0 * std::f64::consts::PI / w,
                record_every: 1,
                ..Default::default()
            };
            let (rec, _) =
                simulate_collect(&m, &s, &InitialCondition::Given { u, v: [0.0; 6] }).unwrap();
            let t: Vec<f64> = rec.iter().map(|r| r.t).collect();
            let q: Vec<Vec<f64>> = (0..NDOF)
                .map(|j| {
                    rec.iter()
                        .map(|r| {
                            (0..NDOF)
                                .map(|i| modes.projections[j][i] * (r.u[i] - u0[i]))
                                .sum()
                        })
                        .collect()
                })
                .collect();
            let peak = |x: &[f64]| x.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let own = peak(&q[kk]);
            assert!(
                (own - a).abs() < 1e-3 * a,
                "{law:?} mode {kk}: amplitude {own} vs {a}"
            );
            for (j, qj) in q.iter().enumerate() {
                if j != kk {
                    let r = peak(qj) / own;
                    assert!(r < 1e-3, "{law:?} mode {kk} excites mode {j} ({r:.2e})");
                }
            }
            let z = crossings(&t, &q[kk]);
            assert!(z.len() >= 10, "{law:?} mode {kk}: {} crossings", z.len());
            let period = (z[z.len() - 1] - z[0]) / (z.len() - 1) as f64;
            let w_sim = 2.0 * std::f64::consts::PI / period;
            let rel = (w_sim - w).abs() / w;
            assert!(
                rel < 1e-4,
                "{law:?} mode {kk}: {w_sim} vs {w} rad/s ({rel:.2e})"
            );
        }
    }
}

#[test]
fn the_analytic_linearisation_holds_the_backlash_gradient() {
    // K = K_s + k g g_h^T agrees with the numerical linearisation to the
    // geometric stiffness it leaves out, F_0 dg/du with |dg/du| about
    // 1 / (d tan alpha) (the line of action turns with the centre distance);
    // in the paper form g_h != g and K is not symmetric.
    for law in [MeshLaw::Paper, MeshLaw::Exact] {
        let m = GearPairModel::new(paper_system(1, law)).unwrap();
        let u0 = static_equilibrium(&m).unwrap();
        let k = m.mean_mesh_stiffness(&u0);
        let a = m.linearise(&u0, k);
        let n = m.linearise_numeric(0.0, &u0, k);
        let rb = m.base_radii();
        // Entries in N/m: rotations as arc lengths on the base circles.
        let s = [1.0, 1.0, 1.0 / rb[0], 1.0, 1.0, 1.0 / rb[1]];
        let ms = m.mesh_state(0.0, &u0, &[0.0; 6], Some(k));
        let f0 = m.params.drive_torque / rb[0];
        let geometric = f0 / (ms.centre_distance * ms.pressure_angle.tan());
        let big = (0..NDOF)
            .flat_map(|i| (0..NDOF).map(move |j| (i, j)))
            .map(|(i, j)| (n.stiffness[i][j] * s[i] * s[j]).abs())
            .fold(0.0, f64::max);
        let mut asym: f64 = 0.0;
        for i in 0..NDOF {
            for j in 0..NDOF {
                let e = (a.stiffness[i][j] - n.stiffness[i][j]).abs() * s[i] * s[j];
                assert!(
                    e < 2.0 * geometric,
                    "{law:?} K[{i}][{j}]: {e:e} N/m, geometric stiffness {geometric:e} N/m"
                );
                asym = asym.max((n.stiffness[i][j] - n.stiffness[j][i]).abs() * s[i] * s[j]);
            }
        }
        match law {
            MeshLaw::Paper => assert!(asym > 0.1 * big, "paper form: asymmetry {asym:e}"),
            MeshLaw::Exact => assert!(asym < 1e-6 * big, "exact form: asymmetry {asym:e}"),
        }
        let (wa, wn) = (a.modes().frequencies, n.modes().frequencies);
        for j in 1..NDOF {
            assert!((wa[j] - wn[j]).abs() < 1e-3 * wn[j], "{law:?} mode {j}");
        }
    }
}

/// A diagonal system with the given masses and stiffnesses.
fn diagonal(mass: Vec6, stiffness: Vec6) -> LinearSystem {
    let diag = |d: Vec6| -> Mat6 {
        std::array::from_fn(|i| std::array::from_fn(|j| if i == j { d[i] } else { 0.0 }))
    };
    LinearSystem {
        mass: diag(mass),
        damping: diag([0.0; NDOF]),
        stiffness: diag(stiffness),
    }
}

#[test]
fn repeated_eigenvalues_get_independent_modes() {
    // Two free rotors without mesh: x and y of each gear on equal supports share
    // a frequency, and both rotations are rigid.
    let mut p = paper_system(1, MeshLaw::Exact);
    p.mesh_enabled = false;
    p.drive_torque = 0.0;
    p.load_torque = 0.0;
    let m = GearPairModel::new(p).unwrap();
    let u0 = static_equilibrium(&m).unwrap();
    let modes = m.linearise_numeric(0.0, &u0, 4e8).modes();
    let [mp, mg] = m.masses();
    let ks = m.params.supports[0].kx;
    let mut want = [
        0.0,
        0.0,
        (ks / mp).sqrt(),
        (ks / mp).sqrt(),
        (ks / mg).sqrt(),
        (ks / mg).sqrt(),
    ];
    want.sort_by(f64::total_cmp);
    for j in 0..NDOF {
        assert!(
            (modes.frequencies[j] - want[j]).abs() < 1e-6 * want[5],
            "{j}: {:?}",
            modes.frequencies
        );
        assert_eq!(modes.growth_rates[j], 0.0);
    }
    // The projections pick out each mode: W^T Phi = I.
    for j in 0..NDOF {
        for k in 0..NDOF {
            let dot: f64 = (0..NDOF)
                .map(|i| modes.projections[j][i] * modes.shapes[k][i])
                .sum();
            let want = if j == k { 1.0 } else { 0.0 };
            assert!((dot - want).abs() < 1e-9, "w_{j} . phi_{k} = {dot}");
        }
    }
}

#[test]
fn a_circulatory_stiffness_gives_a_flutter_pair() {
    // K = [[k, b], [-b, k]] on two unit masses: lambda = k +/- i b, so
    // s^2 = -lambda has frequency Re sqrt(lambda) and growth |Im sqrt(lambda)|.
    let (k, b) = (4.0e6, 1.0e6);
    let mut sys = diagonal([1.0; NDOF], [k, k, 1e8, 2e8, 3e8, 5e8]);
    sys.stiffness[0][1] = b;
    sys.stiffness[1][0] = -b;
    let modes = sys.modes();
    let r = (k * k + b * b).sqrt();
    let (w, g) = ((0.5 * (r + k)).sqrt(), (0.5 * (r - k)).sqrt());
    for j in 0..2 {
        assert!(
            (modes.frequencies[j] - w).abs() < 1e-9 * w,
            "{:?}",
            modes.frequencies
        );
        assert!(
            (modes.growth_rates[j] - g).abs() < 1e-9 * w,
            "{:?}",
            modes.growth_rates
        );
    }
    for (j, kj) in [1e8f64, 2e8, 3e8, 5e8].iter().enumerate() {
        assert!((modes.frequencies[j + 2] - kj.sqrt()).abs() < 1e-9 * kj.sqrt());
        assert_eq!(modes.growth_rates[j + 2], 0.0);
    }
    // A negative stiffness diverges: frequency 0, growth sqrt(-k).
    let modes = diagonal([1.0; NDOF], [-1e6, 1e8, 2e8, 3e8, 5e8, 7e8]).modes();
    assert_eq!(modes.frequencies[0], 0.0);
    assert!((modes.growth_rates[0] - 1e3).abs() < 1e-9 * 1e3);
}

#[test]
fn damped_modes_of_single_oscillators() {
    // Uncoupled oscillators m q'' + c q' + k q = 0: s = -zeta w +/- i w sqrt(1 - zeta^2).
    let mass = [1.0, 2.0, 0.5, 3.0, 1.5, 0.7];
    let stiff = [1e6, 4e6, 9e6, 2e7, 5e7, 1e8];
    let zeta = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3];
    let mut sys = diagonal(mass, stiff);
    for i in 0..NDOF {
        sys.damping[i][i] = 2.0 * zeta[i] * (stiff[i] * mass[i]).sqrt();
    }
    let dm = sys.damped_modes().unwrap();
    for i in 0..NDOF {
        let w = (stiff[i] / mass[i]).sqrt();
        let wd = w * (1.0 - zeta[i] * zeta[i]).sqrt();
        let hits = (0..2 * NDOF)
            .filter(|&j| {
                (dm.damped_frequency(j) - wd).abs() < 1e-9 * wd
                    && (dm.natural_frequency(j) - w).abs() < 1e-9 * w
                    && (dm.damping_ratio(j) - zeta[i]).abs() < 1e-9
            })
            .count();
        assert_eq!(hits, 2, "oscillator {i}: {:?}", dm.eigenvalues);
    }
    // Without damping the pairs are +/- i w of the undamped modes.
    let pem = GearPairModel::new(paper_system(1, MeshLaw::Paper)).unwrap();
    let u0 = static_equilibrium(&pem).unwrap();
    let mut lin = pem.linearise_numeric(0.0, &u0, pem.mean_mesh_stiffness(&u0));
    lin.damping = [[0.0; NDOF]; NDOF];
    let w = lin.modes().frequencies;
    let dm = lin.damped_modes().unwrap();
    for j in 1..NDOF {
        for sign in [0, 1] {
            let s = dm.eigenvalues[2 * j + sign];
            assert!(
                (s.im.abs() - w[j]).abs() < 1e-6 * w[j],
                "{j}: {s} vs {}",
                w[j]
            );
            assert!(s.re.abs() < 1e-6 * w[j], "{j}: {s}");
        }
    }
}

/// Campbell speeds: fewer than two, not ascending, not finite or not > 0 are
/// refused naming `campbell.speeds`; so is a speed so high that the
/// linearisation's terms in Omega^2 overflow (1e200 rad/s), with that speed,
/// where 1e6 rad/s still gives modes.
#[test]
fn bad_campbell_speeds_are_refused_naming_the_speeds() {
    use geardyn::analysis::campbell::campbell;
    let m = GearPairModel::new(paper_system(4, MeshLaw::Exact)).unwrap();
    for speeds in [
        vec![100.0],
        vec![200.0, 100.0],
        vec![0.0, 100.0],
        vec![f64::NAN, 100.0],
        vec![100.0, 1e200],
    ] {
        let e = campbell(&m, &speeds, &[1]).unwrap_err();
        assert_eq!(e.field(), Some("campbell.speeds"), "{speeds:?}: {e}");
    }
    let e = campbell(&m, &[100.0, 1e200], &[1]).unwrap_err();
    assert!(e.to_string().contains("= 1e200:"), "{e}");
    assert!(campbell(&m, &[100.0, 1e6], &[1]).is_ok());
}
