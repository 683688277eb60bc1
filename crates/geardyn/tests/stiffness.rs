//! Geometry and potential-energy stiffness: exact answers, published numbers, invariants.

use geardyn::geometry::{GearPair, PairSpec};
use geardyn::presets::{paper_pair, ross_pair};
use geardyn::stiffness::pem::{ProfileSegment, ToothBeam};
use geardyn::stiffness::*;

fn paper() -> GearPair {
    GearPair::new(&paper_pair()).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn paper_pair_geometry_matches_table_1_and_notes() {
    let p = paper();
    // Table 1: contact ratio 1.67; physics notes section 2: s_start, s_end, p_b.
    assert!(
        (p.contact_ratio() - 1.670).abs() < 1e-3,
        "{}",
        p.contact_ratio()
    );
    let w = p.window(p.centre_distance);
    assert!((w.start - 4.887e-3).abs() < 1e-6, "{}", w.start);
    assert!((w.end - 29.537e-3).abs() < 1e-6, "{}", w.end);
    assert!((p.base_pitch - 14.761e-3).abs() < 1e-6);
    assert!((w.pressure_angle.to_degrees() - 20.0).abs() < 1e-9);
    // Masses from the geometry (Table 1: 2.720 and 18.650 kg).
    assert!((p.pinion.mass - 2.72).abs() < 0.005, "{}", p.pinion.mass);
    assert!((p.gear.mass - 18.65).abs() < 0.005, "{}", p.gear.mass);
    // Solid discs: J = m r^2 / 2.
    assert!(rel(p.pinion.inertia, 0.5 * p.pinion.mass * 0.0525f64.powi(2)) < 1e-12);
    // The two cases of the notes: base circle above the root circle (z = 21), below (z = 55).
    assert!(p.pinion.base_radius > p.pinion.root_radius);
    assert!(p.gear.base_radius < p.gear.root_radius);
}

#[test]
fn ross_cross_check() {
    // ROSS gear-element test data: r_b = 58.2609 mm, eps = 1.78978, k_h = 3.55587e9 N/m.
    let p = GearPair::new(&ross_pair()).unwrap();
    assert!((p.pinion.base_radius * 1e3 - 58.2609).abs() < 1e-4);
    assert!(
        (p.contact_ratio() - 1.78978).abs() < 1e-5,
        "{}",
        p.contact_ratio()
    );
    let k = PairStiffness::new(&p, StiffnessTerms::ALL);
    assert!(rel(k.hertz, 3.55587e9) < 2e-6, "{}", k.hertz);
}

#[test]
fn hertz_of_the_paper_pair() {
    let k = PairStiffness::new(&paper(), StiffnessTerms::ALL);
    // Physics notes section 6: 7.112e9 N/m.
    assert!(rel(k.hertz, 7.112e9) < 1e-4);
}

#[test]
fn profile_is_continuous_at_the_fillet_involute_junction() {
    let p = paper();
    for g in [&p.pinion, &p.gear] {
        let t = g.trochoid;
        let (x, y, _) = t.point(t.phi_form);
        let tau = g.load_angle(g.form_roll);
        let (xi, yi, _) = g.involute_point(tau);
        assert!((x - xi).abs() < 1e-12 && (y - yi).abs() < 1e-12);
        // Tangents agree too (the rack flank is tangent to its tip circle).
        let h = 1e-7;
        let (x1, y1, _) = t.point(t.phi_form + h);
        let (x2, y2, _) = g.involute_point(tau + h);
        let a1 = (y - y1).atan2(x - x1);
        let a2 = (y2 - yi).atan2(x2 - xi);
        assert!((a1 - a2).abs() < 1e-5, "{a1} {a2}");
        // The fillet starts on the root circle and climbs monotonically.
        let (xr, yr, _) = t.point(t.phi_root);
        assert!(((xr * xr + yr * yr).sqrt() - g.root_radius).abs() < 1e-12);
        let mut last = yr;
        for k in 1..=200 {
            let phi = t.phi_root + (t.phi_form - t.phi_root) * k as f64 / 200.0;
            let (_, y, dy) = t.point(phi);
            assert!(y > last && dy < 0.0);
            last = y;
        }
    }
}

/// Tian (2004) closed-form integrals for a tooth whose involute starts at the
/// root (base circle = root circle), evaluated by composite Simpson.
fn tian(alpha1: f64, alpha2: f64, e: f64, nu: f64, l: f64) -> (f64, f64, f64) {
    let n = 20_000;
    let (a, b) = (-alpha1, alpha2);
    let h = (b - a) / n as f64;
    let mut s = [0.0; 3];
    for i in 0..=n {
        let al = a + h * i as f64;
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let d = al.sin() + (alpha2 - al) * al.cos();
        let q = (alpha2 - al) * al.cos();
        let brace = 1.0 + alpha1.cos() * ((alpha2 - al) * al.sin() - al.cos());
        s[0] += w * 3.0 * brace * brace * q / (2.0 * e * l * d.powi(3));
        s[1] += w * 1.2 * (1.0 + nu) * q * alpha1.cos().powi(2) / (e * l * d);
        s[2] += w * q * alpha1.sin().powi(2) / (2.0 * e * l * d);
    }
    (s[0] * h / 3.0, s[1] * h / 3.0, s[2] * h / 3.0)
}

#[test]
fn involute_from_base_circle_matches_classical_closed_form() {
    let p = paper();
    for g in [&p.pinion, &p.gear] {
        let m = g.material;
        let beam = ToothBeam::new(
            vec![ProfileSegment::Involute {
                base_radius: g.base_radius,
                base_half_angle: g.base_half_angle,
                from: -g.base_half_angle,
            }],
            m.youngs_modulus,
            m.shear_modulus(),
            p.face_width,
            None,
        );
        for frac in [0.1, 0.5, 0.9] {
            let roll = g.form_roll + frac * (g.tip_roll - g.form_roll);
            let tau = g.load_angle(roll);
            let (x, y, _) = g.involute_point(tau);
            let c = beam.compliance_at(x, y, tau);
            let (b, s, a) = tian(
                tau,
                g.base_half_angle,
                m.youngs_modulus,
                m.poisson_ratio,
                p.face_width,
            );
            assert!(rel(c.bending, b) < 1e-9, "bending {} vs {}", c.bending, b);
            assert!(rel(c.shear, s) < 1e-9, "shear {} vs {}", c.shear, s);
            assert!(rel(c.axial, a) < 1e-9, "axial {} vs {}", c.axial, a);
            assert_eq!(c.fillet, 0.0);
        }
    }
}

#[test]
fn prismatic_beam_matches_cantilever_formulas() {
    let (e, g, l, half, h) = (2.0e11, 8.0e10, 0.03, 0.004, 0.012);
    let beam = ToothBeam::new(
        vec![ProfileSegment::Straight {
            half_thickness: half,
            from: 0.0,
        }],
        e,
        g,
        l,
        None,
    );
    let tau: f64 = 0.3;
    let c = beam.compliance_at(half, h, tau);
    let (st, ct) = tau.sin_cos();
    let i = (2.0 * half).powi(3) * l / 12.0;
    let a = 2.0 * half * l;
    let b0 = half * st;
    let bend = (ct * ct * h.powi(3) / 3.0 - ct * b0 * h * h + b0 * b0 * h) / (e * i);
    assert!(rel(c.bending, bend) < 1e-12);
    assert!(rel(c.shear, 1.2 * ct * ct * h / (g * a)) < 1e-12);
    assert!(rel(c.axial, st * st * h / (e * a)) < 1e-12);
}

#[test]
fn quadrature_is_converged() {
    let p = paper();
    for g in [&p.pinion, &p.gear] {
        let coarse = ToothBeam::of_gear(g, p.face_width);
        let fine = ToothBeam::of_gear(g, p.face_width).with_quadrature(24, 24);
        for frac in [0.0, 0.3, 0.7, 1.0] {
            let roll = g.form_roll + frac * (g.tip_roll - g.form_roll);
            let tau = g.load_angle(roll);
            let (x, y, _) = g.involute_point(tau);
            let (a, b) = (
                coarse.compliance_at(x, y, tau),
                fine.compliance_at(x, y, tau),
            );
            assert!(rel(a.bending, b.bending) < 1e-11);
            assert!(rel(a.shear, b.shear) < 1e-11);
            assert!(rel(a.axial, b.axial) < 1e-11);
        }
    }
}

fn sample_period(k: &dyn Fn(f64) -> f64, period: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| k(period * (i as f64 + 0.5) / n as f64))
        .collect()
}

#[test]
fn mesh_stiffness_is_periodic_positive_and_has_the_right_double_contact_share() {
    let p = paper();
    let k = PairStiffness::new(&p, StiffnessTerms::ALL);
    let d = p.centre_distance;
    let period = p.mesh_angle();
    for i in 0..50 {
        let th = 0.37 + period * i as f64 / 50.0;
        let a = k.mesh_stiffness(th, d);
        let b = k.mesh_stiffness(th + period, d);
        let c = k.mesh_stiffness(th - 7.0 * period, d);
        assert!(a > 0.0 && rel(a, b) < 1e-12 && rel(a, c) < 1e-12);
    }
    let n = 10_000;
    let doubles = (0..n)
        .filter(|i| k.mesh.pairs(period * (*i as f64 + 0.5) / n as f64, d).count == 2)
        .count();
    let singles = (0..n)
        .filter(|i| k.mesh.pairs(period * (*i as f64 + 0.5) / n as f64, d).count == 1)
        .count();
    assert_eq!(doubles + singles, n);
    let share = doubles as f64 / n as f64;
    assert!(
        (share - (p.contact_ratio() - 1.0)).abs() < 2.0 / n as f64,
        "{share}"
    );
}

#[test]
fn window_moves_with_the_centre_distance() {
    let p = paper();
    let k = PairStiffness::new(&p, StiffnessTerms::ALL);
    let d0 = p.centre_distance;
    let d1 = d0 + 50e-6;
    assert!(p.contact_ratio_at(d1) < p.contact_ratio_at(d0));
    // A wider centre distance moves the gear's contact up its flank: a different stiffness.
    let s = 0.5 * (p.window(d0).start + p.window(d0).end);
    let (k0, k1) = (k.pair_stiffness(s, d0), k.pair_stiffness(s, d1));
    assert!(k0 != k1 && rel(k0, k1) < 1e-2);
}

#[test]
fn tables_match_the_direct_computation() {
    let p = paper();
    for terms in [
        StiffnessTerms::ALL,
        StiffnessTerms {
            fillet: false,
            ..StiffnessTerms::ALL
        },
    ] {
        let direct = PairStiffness::new(&p, terms);
        let tab = PemTables::build(&direct, DEFAULT_TABLE_NODES);
        let period = p.mesh_angle();
        let mut worst: f64 = 0.0;
        for dd in [-20e-6, 0.0, 35e-6, 120e-6] {
            let d = p.centre_distance + dd;
            for i in 0..997 {
                let th = period * (i as f64 * 1.618_033_988_7 % 1.0) + 3.0 * period;
                worst = worst.max(rel(tab.mesh(th, d), direct.mesh_stiffness(th, d)));
            }
        }
        assert!(worst < 1e-6, "worst relative error {worst}");
    }
}

#[test]
fn shared_tables_are_the_built_ones() {
    // build_shared must give what build gives, for each distinct input, also
    // when it hands out a remembered copy; the coefficients are compared bit
    // for bit.
    let p = paper();
    let bits = |t: &PemTables| {
        let (a, b, h) = t.parts();
        let (a, b) = (a.raw().2, b.raw().2);
        let mut v: Vec<u64> = a.iter().chain(b).flatten().map(|x| x.to_bits()).collect();
        v.push(h.to_bits());
        v
    };
    let without_fillet = StiffnessTerms {
        fillet: false,
        ..StiffnessTerms::ALL
    };
    for (terms, nodes) in [
        (StiffnessTerms::ALL, 257),
        (without_fillet, 257),
        (StiffnessTerms::ALL, 129),
    ] {
        let direct = PairStiffness::new(&p, terms);
        let built = bits(&PemTables::build(&direct, nodes));
        for _ in 0..2 {
            assert_eq!(bits(&PemTables::build_shared(&direct, nodes)), built);
        }
    }
    // The fillet term changes the tables: the key tells the inputs apart.
    let a = bits(&PemTables::build_shared(
        &PairStiffness::new(&p, StiffnessTerms::ALL),
        257,
    ));
    let b = bits(&PemTables::build_shared(
        &PairStiffness::new(&p, without_fillet),
        257,
    ));
    assert_ne!(a, b);
    // From several threads at once: the same tables in every thread.
    let direct = PairStiffness::new(&p, StiffnessTerms::ALL);
    let want = bits(&PemTables::build(&direct, 65));
    std::thread::scope(|s| {
        let hs: Vec<_> = (0..4)
            .map(|_| s.spawn(|| bits(&PemTables::build_shared(&direct, 65))))
            .collect();
        for h in hs {
            assert_eq!(h.join().unwrap(), want);
        }
    });
}

#[test]
fn simple_models_and_scaling() {
    let p = paper();
    let mesh = MeshGeometry::of_pair(&p);
    let eps = p.contact_ratio();
    let rect = MeshStiffness::new(
        mesh,
        StiffnessShape::Rectangular {
            high: 5.093e8,
            low: 3.024e8,
            contact_ratio: eps,
        },
    );
    let period = p.mesh_angle();
    let n = 10_000;
    let vals = sample_period(&|t| rect.value(t, p.centre_distance), period, n);
    let share = vals.iter().filter(|&&v| v == 5.093e8).count() as f64 / n as f64;
    assert!((share - (eps - 1.0)).abs() < 2.0 / n as f64);
    // The rectangular wave and the PEM count the same pairs.
    for (i, v) in vals.iter().enumerate() {
        let t = period * (i as f64 + 0.5) / n as f64;
        let two = mesh.pairs(t, p.centre_distance).count == 2;
        assert_eq!(two, *v == 5.093e8, "{i}");
    }
    // Tabulated: linear between points, periodic wrap.
    let tabm = MeshStiffness::tabulated(mesh, vec![0.0, 0.5], vec![1.0e8, 3.0e8], "test").unwrap();
    assert!(rel(tabm.value(0.25 * period, 0.19), 2.0e8) < 1e-12);
    assert!(rel(tabm.value(0.75 * period, 0.19), 2.0e8) < 1e-12);
    assert!(MeshStiffness::tabulated(mesh, vec![0.5, 0.2], vec![1.0, 1.0], "t").is_err());
    assert!(MeshStiffness::tabulated(mesh, vec![0.0, 0.2], vec![1.0, f64::NAN], "t").is_err());
    // Scaling a PEM shape to the paper's Table 1 extremes.
    let direct = PairStiffness::new(
        &p,
        StiffnessTerms {
            fillet: false,
            ..StiffnessTerms::ALL
        },
    );
    let pem = MeshStiffness::new(
        mesh,
        StiffnessShape::PotentialEnergy(Box::new(PemTables::build(&direct, 513))),
    );
    let scaled = pem.scaled_to(p.centre_distance, 3.024e8, 5.093e8).unwrap();
    let (lo, hi, _) = scaled.extremes(p.centre_distance, EXTREME_SAMPLES);
    assert!(
        rel(lo, 3.024e8) < 1e-9 && rel(hi, 5.093e8) < 1e-9,
        "{lo} {hi}"
    );
}

#[test]
fn the_rectangular_wave_counts_the_pairs_at_the_actual_centre_distance() {
    // Under the paper's load (simulation 1) the centre distance grows by about
    // 42 um and the double-contact share of the potential energy method falls
    // from 0.6703 to 0.6622; the rectangular wave must follow it, at every phase.
    let p = paper();
    let mesh = MeshGeometry::of_pair(&p);
    let eps = p.contact_ratio();
    let (high, low) = (5.093e8, 3.024e8);
    let rect = MeshStiffness::new(
        mesh,
        StiffnessShape::Rectangular {
            high,
            low,
            contact_ratio: eps,
        },
    );
    let period = p.mesh_angle();
    let n = 20_000;
    let d0 = p.centre_distance;
    for d in [d0, d0 + 4.2e-5, d0 + 2.0e-4, d0 - 2.0e-5] {
        let vals = sample_period(&|t| rect.value(t, d), period, n);
        let share = vals.iter().filter(|&&v| v == high).count() as f64 / n as f64;
        let want = p.contact_ratio_at(d) - 1.0;
        assert!(
            (share - want).abs() < 2.0 / n as f64,
            "d = d_0 {:+.1e} m: share {share}, window {want}",
            d - d0
        );
        for (i, v) in vals.iter().enumerate() {
            let t = period * (i as f64 + 0.5) / n as f64;
            let two = mesh.pairs(t, d).count == 2;
            assert_eq!(two, *v == high, "d = d_0 {:+.1e} m, sample {i}", d - d0);
        }
        let (_, _, mean) = rect.extremes(d, n);
        assert!(rel(mean, low + (high - low) * want) < 1e-3, "{mean}");
    }
}

#[test]
fn the_rectangular_wave_follows_the_loaded_window_in_a_run() {
    // Simulation 1 with the rectangular wave: the recorded k_m is the double
    // contact stiffness exactly when the potential energy method counts two
    // pairs at the recorded centre distance, with either stepper, and its share
    // over whole mesh periods is that of the loaded window.
    use geardyn::integrate::*;
    use geardyn::model::*;
    use geardyn::presets::paper_system;
    let (high, low) = (5.093e8, 3.024e8);
    for law in [MeshLaw::Paper, MeshLaw::Exact] {
        let mut sp = paper_system(1, law);
        sp.stiffness = MeshStiffness::new(
            sp.stiffness.mesh,
            StiffnessShape::Rectangular {
                high,
                low,
                contact_ratio: sp.pair.contact_ratio(),
            },
        );
        let pair = sp.pair.clone();
        let mesh = sp.stiffness.mesh;
        let m = GearPairModel::new(sp).unwrap();
        let alpha0 = (pair.base_radius_sum() / pair.centre_distance).acos();
        let periods = 6.0;
        let dt = 1e-7;
        let mut reference: Vec<Record> = Vec::new();
        for kernel in [Kernel::Reference, Kernel::Specialised] {
            let s = Settings {
                dt,
                duration: periods * 2.0 * std::f64::consts::PI / m.mesh_frequency(),
                record_every: 1,
                kernel,
                ..Default::default()
            };
            let (rec, _) = simulate_collect(&m, &s, &InitialCondition::StaticEquilibrium).unwrap();
            // The kernel evaluates the wave through MeshStiffness::value: the
            // same trajectory as the reference stepper.
            for (a, b) in rec.iter().zip(&reference) {
                for i in 0..NDOF {
                    assert!(
                        (a.u[i] - b.u[i]).abs() < 1e-12,
                        "{law:?} t = {:e} s {}: {:e} vs {:e}",
                        a.t,
                        DOF_NAMES[i],
                        a.u[i],
                        b.u[i]
                    );
                }
            }
            let mut double = 0usize;
            let mut window = 0.0;
            for r in &rec[1..] {
                let ms = &r.mesh;
                assert_eq!(ms.contact, Contact::Drive);
                let extra = match law {
                    MeshLaw::Paper => 0.0,
                    MeshLaw::Exact => ms.psi - alpha0,
                };
                let angle = m.params.speeds[0] * r.t + r.u[2] + extra;
                let two = mesh.pairs(angle, ms.centre_distance).count == 2;
                assert_eq!(
                    two,
                    ms.stiffness == high,
                    "{law:?} {kernel:?} t = {:e} s: k_m = {:e}",
                    r.t,
                    ms.stiffness
                );
                double += two as usize;
                window += pair.contact_ratio_at(ms.centre_distance) - 1.0;
            }
            let n = (rec.len() - 1) as f64;
            let (share, want) = (double as f64 / n, window / n);
            assert!(
                (share - want).abs() < 1e-3,
                "{law:?} {kernel:?}: double-contact share {share}, loaded window {want}"
            );
            assert!(
                want < pair.contact_ratio() - 1.0 - 5e-3,
                "{law:?}: the load moves the window ({want})"
            );
            reference = rec;
        }
    }
}

fn expect_field(spec: &PairSpec, field: &str) {
    match GearPair::new(spec) {
        Ok(_) => panic!("expected an error on {field}"),
        Err(e) => assert_eq!(e.field(), Some(field), "{e}"),
    }
}

#[test]
fn impossible_gears_are_rejected_with_the_field() {
    let mut s = paper_pair();
    s.centre_distance = Some(0.2); // contact ratio far below 1
    expect_field(&s, "centre_distance");
    let mut s = paper_pair();
    s.centre_distance = Some(0.1899); // below tight mesh
    expect_field(&s, "centre_distance");
    let mut s = paper_pair();
    s.centre_distance = None;
    s.pinion.teeth = 12; // undercut at x = 0 (z_min = 17)
    expect_field(&s, "pinion.teeth");
    let mut s = paper_pair();
    s.centre_distance = None;
    s.pinion.teeth = 18; // just above the undercut limit: accepted
    assert!(GearPair::new(&s).is_ok());
    let mut s = paper_pair();
    s.pinion.profile_shift = 1.2; // pointed teeth
    expect_field(&s, "pinion.profile_shift");
    let mut s = paper_pair();
    s.module = 0.0;
    expect_field(&s, "module");
    let mut s = paper_pair();
    s.face_width = f64::NAN;
    expect_field(&s, "face_width");
    let mut s = paper_pair();
    s.gear.bore_radius = -1.0;
    expect_field(&s, "gear.bore_radius");
    let mut s = paper_pair();
    s.gear.bore_radius = 0.2;
    expect_field(&s, "gear.bore_radius");
    let mut s = paper_pair();
    s.pinion.material.poisson_ratio = 0.7;
    expect_field(&s, "pinion.material.poisson_ratio");
    let mut s = paper_pair();
    s.rack.tip_radius_coeff = Some(0.6);
    expect_field(&s, "rack.tip_radius_coeff");
    let mut s = paper_pair();
    s.rack.dedendum_coeff = 0.9;
    expect_field(&s, "rack.dedendum_coeff");
}

#[test]
fn tip_interference_is_rejected() {
    // A gear blank turned to a longer addendum than the rack that cut the pinion:
    // its tip reaches into the pinion's fillet.
    let mut s = paper_pair();
    s.centre_distance = None;
    s.pinion.teeth = 18;
    s.gear.addendum_coeff = Some(1.3);
    let e = GearPair::new(&s).unwrap_err();
    assert_eq!(e.field(), Some("centre_distance"));
    assert!(e.to_string().contains("tip interference"), "{e}");
    // The same at the standard addendum runs.
    s.gear.addendum_coeff = None;
    assert!(GearPair::new(&s).is_ok());
}
