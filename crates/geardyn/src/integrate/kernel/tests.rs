//! Unit tests of the kernel's parts: the surrogate geometry, the rotors, and
//! batches against single runs.

use super::rotors::*;
use super::surrogate::*;
use super::*;
use crate::fastmath::MulAdd;

#[test]
fn chebyshev_fit_reproduces_cubics() {
    let z = chebyshev_nodes();
    let f = |x: f64| 0.5 - 2.0 * x + 0.25 * x * x - 3.0 * x * x * x;
    let c = chebyshev_monomials(&z.map(f));
    for (got, want) in c.iter().zip([0.5, -2.0, 0.25, -3.0]) {
        assert!((got - want).abs() < 1e-14, "{got} vs {want}");
    }
}

/// A state is fitted about the grid node nearest it, at most half the
/// square's half width away (so a Taylor polynomial about it lies in the
/// square), with the fit made at that node: the same bits whether new or
/// kept, for every state near the node; a collection that outgrows
/// [`FITS_KEPT`] starts again.
#[test]
fn fits_are_made_about_the_nearest_node_and_kept() {
    let pair = crate::geometry::GearPair::new(&crate::presets::paper_pair()).unwrap();
    let sh = Shape::new(pair.base_radius_sum(), pair.centre_distance);
    let hb = 5e-5;
    let hw = GEO_HALF_WIDTH;
    for paper in [false, true] {
        let mut fits = Fits::default();
        // States over a few squares about a static deflection, by a
        // low-discrepancy walk.
        let state = |i: usize| {
            let (u, v) = ((i as f64 * 0.618034) % 1.0, (i as f64 * 0.754878) % 1.0);
            (-1.6e-4 + 4e-5 * (u - 0.5), 3e-5 + 4e-5 * (v - 0.5))
        };
        for i in 0..400 {
            let (ex, ey) = state(i);
            let before = fits.len();
            let g = fits.about(&sh, paper, hb, ex, ey);
            let (nx, ny) = ((ex / hw).round(), (ey / hw).round());
            assert_eq!((g.ex_c, g.ey_c), (nx * hw, ny * hw), "state {i}");
            assert!((ex - g.ex_c).abs() <= 0.5 * hw * (1.0 + 1e-12), "state {i}");
            assert!((ey - g.ey_c).abs() <= 0.5 * hw * (1.0 + 1e-12), "state {i}");
            assert!(g.taylor(ex, ey).is_some(), "state {i}");
            assert_eq!(g, fit_geometry(&sh, paper, hb, g.ex_c, g.ey_c), "state {i}");
            assert!(fits.len() <= before + 1);
        }
        // The walk spans 8 half widths each way: at most 9 x 9 nodes, the
        // rest of the 400 states take kept fits.
        assert!(fits.len() <= 81, "{} fits", fits.len());
        for i in 0..FITS_KEPT + 10 {
            let ex = -0.2 + 2.0 * hw * i as f64;
            fits.about(&sh, paper, hb, ex, 0.0);
            assert!(fits.len() <= FITS_KEPT);
        }
        assert!(fits.len() < FITS_KEPT);
    }
}

/// [`eval_taylor`] for either form.
fn eval_taylor_any<A: MulAdd>(paper: bool, c: &[[f64; NQ]; 6], s: f64, t: f64) -> [f64; NQ] {
    if paper {
        eval_taylor::<f64, A, true>(c, s, t)
    } else {
        eval_taylor::<f64, A, false>(c, s, t)
    }
}

#[test]
fn geometry_polynomials_match_the_functions() {
    let pair = crate::geometry::GearPair::new(&crate::presets::paper_pair()).unwrap();
    let rsum = pair.base_radius_sum();
    let d0 = pair.centre_distance;
    let sh = Shape::new(rsum, d0);
    // What each quantity is added to, whose rounding its error must stay
    // below: sin psi and cos psi, the direction and rate coefficients and
    // psi - alpha_0 (in an angle of order 1 rad) are of order 1; the
    // centre-dependent part of h enters h (micrometres: 1e-5 m); the line
    // length change enters d_0 sin alpha_0.
    let scale = [1.0, 1.0, 1e-5, sh.line0, 1.0, 1.0, 1.0, 1.0];
    for paper in [false, true] {
        for (exc, eyc) in [(0.0, 0.0), (1e-5, -3e-5), (-2e-4, 1e-4)] {
            let geo = LocalGeometry::fit(
                |x, y| sh.quantities(paper, x, y),
                |x, y| sh.backlash_change(x, y),
                paper,
                sh.added(),
                exc,
                eyc,
            );
            let point = |i: usize, j: usize| {
                (
                    GEO_HALF_WIDTH * (i as f64 / 20.0 - 1.0),
                    GEO_HALF_WIDTH * (j as f64 / 20.0 - 1.0),
                )
            };
            // The largest magnitude of each quantity on the square.
            let mut big = [0.0f64; NQ];
            for j in 0..=40 {
                for i in 0..=40 {
                    let (dx, dy) = point(i, j);
                    let want = sh.quantities(paper, exc + dx, eyc + dy);
                    for q in 0..NQ {
                        big[q] = big[q].max(want[q].abs());
                    }
                }
            }
            let mut worst: f64 = 0.0;
            for j in 0..=40 {
                for i in 0..=40 {
                    let (dx, dy) = point(i, j);
                    let got = geo.eval::<Separate>(dx, dy);
                    let want = sh.quantities(paper, exc + dx, eyc + dy);
                    for q in 0..NQ {
                        // Rounding (amplified by the monomial form): 32 ulp of the
                        // quantity's largest value on the square; truncation:
                        // below 1/16 ulp of what it is added to.
                        let err = (got[q] - want[q]).abs();
                        let tol = f64::EPSILON / 16.0 * scale[q] + 32.0 * f64::EPSILON * big[q];
                        worst = worst.max(err / tol);
                        assert!(
                            err <= tol,
                            "paper {paper}, quantity {q} at ({dx:e}, {dy:e}): {} vs {}",
                            got[q],
                            want[q]
                        );
                    }
                    let bt = sh.backlash_change(exc + dx, eyc + dy);
                    assert!(geo.bt_lo <= bt, "{} > {bt}", geo.bt_lo);
                }
            }
            assert!(worst > 0.0);
            // The Taylor polynomials about points of the square, on their
            // own squares: the cubic's tolerance plus 1/16 ulp of what the
            // quantity is added to for the truncation.
            let r = geo.taylor_radius;
            assert!(r > 1e-8 && r <= TAYLOR_MAX, "radius {r:e}");
            let lim = GEO_HALF_WIDTH - TAYLOR_MAX;
            assert!(geo.taylor(exc + 1.01 * lim, eyc).is_none());
            assert!(geo.taylor(exc, eyc - 1.01 * lim).is_none());
            let m = if paper { NQ } else { 5 };
            let mut worst: f64 = 0.0;
            for (a, b) in [
                (0.0, 0.0),
                (0.999 * lim, -0.999 * lim),
                (-0.3 * lim, 0.7 * lim),
            ] {
                let (tx, ty) = (exc + a, eyc + b);
                let t = geo.taylor(tx, ty).unwrap();
                for j in 0..=10 {
                    for i in 0..=10 {
                        let s = r * (i as f64 / 5.0 - 1.0);
                        let u = r * (j as f64 / 5.0 - 1.0);
                        let got = eval_taylor_any::<Separate>(paper, &t.c, s, u);
                        let want = sh.quantities(paper, tx + s, ty + u);
                        for q in 0..NQ {
                            let err = (got[q] - want[q]).abs();
                            if q >= m {
                                assert_eq!(got[q], 0.0);
                                continue;
                            }
                            let tol = f64::EPSILON / 8.0 * scale[q] + 32.0 * f64::EPSILON * big[q];
                            worst = worst.max(err / tol);
                            assert!(
                                err <= tol,
                                "paper {paper}, Taylor about ({a:e}, {b:e}), quantity {q} at \
                                 ({s:e}, {u:e}): {} vs {}",
                                got[q],
                                want[q]
                            );
                        }
                    }
                }
            }
            assert!(worst > 0.0);
        }
    }
    // The functions themselves against the model's formulas (acos and asin of
    // rounded cosines, so only to about 1e-15).
    for k in 0..=200 {
        let s = 2e-3 * (k as f64 / 100.0 - 1.0);
        let d = d0 * (1.0 + s).sqrt();
        let alpha = (rsum / d).acos();
        let alpha0 = (rsum / d0).acos();
        assert!((sh.dalpha(s) - (alpha - alpha0)).abs() < 2e-15, "{s}");
        let inv = |a: f64| a.tan() - a;
        assert!(
            (sh.dinv(s) - (inv(alpha) - inv(alpha0))).abs() < 2e-15,
            "{s}"
        );
        assert!((sh.tan(s) - alpha.tan()).abs() < 4e-15, "{s}");
        let line = d * alpha.sin() - d0 * alpha0.sin();
        assert!(
            (sh.dline(s) - line).abs() < 2e-16,
            "{s}: {:e}",
            sh.dline(s) - line
        );
    }
}

/// Runs `sims` of the paper (paper form) for `steps` steps of `dt` in the
/// kernel, as a batch of four and one by one: the final states and the
/// steps at which each turned to the cubics.
fn batch_and_single(sims: [usize; 4], dt: f64, steps: u64) -> [(Vec<State>, Vec<Option<u64>>); 2] {
    use crate::integrate::{start, InitialCondition, Record};
    let models: Vec<GearPairModel> = sims
        .iter()
        .map(|&s| GearPairModel::new(crate::presets::paper_system(s, MeshLaw::Paper)).unwrap())
        .collect();
    let settings = Settings {
        dt,
        duration: steps as f64 * dt,
        record_every: 0,
        ..Default::default()
    };
    let steppers: Vec<Stepper> = models.iter().map(|m| Stepper::new(m, &settings)).collect();
    let begin: Vec<(State, Contact)> = models
        .iter()
        .zip(&steppers)
        .map(|(m, st)| start(m, st, &InitialCondition::StaticEquilibrium).unwrap())
        .collect();
    let kernels: Vec<Sim> = (0..4)
        .map(|i| Sim::new(&models[i], &settings, &steppers[i], &begin[i].0 .0).unwrap())
        .collect();
    let mut sinks: Vec<Vec<Record>> = vec![Vec::new(); 4];
    let run = |lanes: &mut [Sim], idx: &[usize], sinks: &mut [Vec<Record>]| {
        let mut states: Vec<State> = idx.iter().map(|&i| begin[i].0).collect();
        let mut io: Vec<LaneIo> = idx
            .iter()
            .zip(sinks.iter_mut())
            .map(|(&i, sink)| LaneIo {
                stepper: &steppers[i],
                stats: Stats::default(),
                last: begin[i].1,
                sink,
                result: Ok(()),
                live: true,
                parked: false,
            })
            .collect();
        if idx.len() == 4 {
            run_lanes::<X4>(lanes, &mut io, &mut states, &settings, steps);
        } else {
            run_lanes::<f64>(lanes, &mut io, &mut states, &settings, steps);
        }
        for o in &io {
            assert!(o.result.is_ok());
        }
        states
    };
    let mut batch = kernels.clone();
    let states = run(&mut batch, &[0, 1, 2, 3], &mut sinks);
    let from = batch.iter().map(|k| k.cubic_from).collect();
    let mut one = (Vec::new(), Vec::new());
    for i in 0..4 {
        let mut lane = [kernels[i].clone()];
        let st = run(&mut lane, &[i], &mut sinks[i..i + 1]);
        one.0.push(st[0]);
        one.1.push(lane[0].cubic_from);
    }
    [(states, from), one]
}

#[test]
fn fast_moving_states_turn_to_the_cubics_lane_by_lane() {
    if !batches_available() {
        return;
    }
    // At dt = 1e-7 the Taylor polynomials move every few steps: each
    // simulation turns to the cubics, at its own step, the same in a
    // batch as alone, and the batch's results equal the single runs' bit
    // for bit through the steps where its lanes evaluate different
    // polynomials.
    let [(bs, bf), (ss, sf)] = batch_and_single([1, 4, 6, 7], 1e-7, 3000);
    eprintln!("turned to the cubics at steps {bf:?}");
    assert_eq!(bf, sf);
    assert!(bf.iter().all(|f| f.is_some()), "{bf:?}");
    assert!(
        bf.iter().any(|f| f != &bf[0]),
        "all at the same step: {bf:?}"
    );
    for (b, s) in bs.iter().zip(&ss) {
        assert_eq!(b.0.map(f64::to_bits), s.0.map(f64::to_bits));
        assert_eq!(b.1.map(f64::to_bits), s.1.map(f64::to_bits));
        assert_eq!(b.2.map(f64::to_bits), s.2.map(f64::to_bits));
    }
    // At the paper's dt = 1e-9 they move one step in hundreds: none turns.
    let [(_, bf), (_, sf)] = batch_and_single([1, 4, 6, 7], 1e-9, 30_000);
    assert_eq!(bf, [None; 4]);
    assert_eq!(sf, [None; 4]);
}

#[test]
fn rotor_follows_the_angle() {
    rotor_follows_the_angle_by::<Separate>();
    rotor_follows_the_angle_by::<Fused>();
}

fn rotor_follows_the_angle_by<A: MulAdd>() {
    let rotor = Rotor::new(628.3, 0.3, 1e-9);
    let mut r = Rotors::<f64>::of(&[[rotor, rotor]], 1e-9);
    for m in 1..=100_000u64 {
        let (s, c) = r.at::<A>(m);
        let (s, c) = (s[1], c[1]);
        let (se, ce) = (628.3 * (m as f64 * 1e-9) + 0.3).sin_cos();
        // Each rotation adds at most about 2 ulp; the exact recomputation
        // every RESYNC steps bounds the drift.
        let bound = 2.0 * RESYNC as f64 * f64::EPSILON;
        assert!(
            (s - se).abs() < bound && (c - ce).abs() < bound,
            "step {m}: {:e} {:e}",
            s - se,
            c - ce
        );
    }
    // A jump recomputes exactly.
    let (s, _) = r.at::<A>(5_000_000);
    assert_eq!(s[0], (628.3 * (5_000_000f64 * 1e-9) + 0.3).sin());
}

/// `examples/faults/cracked_pinion.toml` (a 2 mm crack on pinion tooth 0)
/// with `extra` appended (more faults), as a model.
fn cracked_model(extra: &str) -> GearPairModel {
    let base = include_str!("../../../../../examples/faults/cracked_pinion.toml");
    let cfg = crate::config::Config::from_toml_str(&format!("{base}{extra}")).unwrap();
    cfg.simulation().unwrap().model
}

/// A spall on gear tooth 5 and a broken tip (the whole width) on gear tooth 9.
const GEAR_FAULTS: &str = r#"
[[faults]]
gear = "gear"
tooth = 5
kind = "spall"
radius_from_mm = 136.0
radius_to_mm = 139.0
width_mm = 10.0

[[faults]]
gear = "gear"
tooth = 9
kind = "breakage"
height_mm = 2.0
"#;

#[test]
fn the_tooth_resolved_lookup_equals_the_model() {
    use super::lookup::{pem_stiffness, Interval, Slot};
    use crate::stiffness::MAX_PAIRS;
    // The kernel's lookup of a cracked pinion tooth, a spalled and a broken
    // gear tooth against the model's ToothResolved::value, at the nominal
    // centre distance and 40 um further out, over the whole hunting period
    // (1155 pairs) in order, finely over the first pairs (about the steps of
    // dt = 1e-7 s) and in a seeded random order of pairs at a few mesh phases
    // (each candidate then meets the same roll distance with other teeth).
    // Samples within 1e-9 m of a window or band edge, where the lookups may
    // fall on either side, are left out.
    let model = cracked_model(GEAR_FAULTS);
    let ms = &model.params.stiffness;
    let StiffnessShape::ToothResolved(tr) = &ms.shape else {
        panic!("not tooth-resolved")
    };
    let t = ToothLookup::new(ms, tr).expect("the kernel's lookup applies");
    let mesh = ms.mesh;
    let mut edges = [Vec::new(), Vec::new()];
    for side in 0..2 {
        for &e in tr.tooth_entries()[side] {
            if let Some((_, bands)) = tr.faulty_tooth(e) {
                for b in bands {
                    edges[side].extend([b[0], b[1]]);
                }
            }
        }
    }
    assert_eq!(edges[1].len(), 4);
    let pitch_angle = mesh.base_pitch / mesh.pinion_base_radius;
    let rsum = mesh.base_radius_sum;
    let d0 = (rsum * rsum + (mesh.nominal_start + mesh.gear_tip_roll).powi(2)).sqrt();
    let line0 = (d0 * d0 - rsum * rsum).sqrt();
    let mut seed = 12345u64;
    let mut random = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let hunting = 1155usize;
    let mut angles: Vec<f64> = (0..hunting * 16)
        .map(|k| (k as f64 + 0.37) / 16.0 * pitch_angle)
        .collect();
    angles.extend((0..4 * 4000).map(|k| (k as f64 + 0.5) / 4000.0 * pitch_angle));
    angles.extend((0..20_000).map(|_| {
        let pair = (random() * hunting as f64).floor();
        let phase = (random() * 8.0).floor() / 8.0 + 0.01;
        (pair + phase) * pitch_angle
    }));
    for d in [d0, d0 + 40e-6] {
        let (line, start, end) = mesh.window(d);
        let dline = line - line0;
        let mut pitch = f64::NAN;
        let mut last = [[Interval::<f64>::none(); 2]; MAX_PAIRS + 2];
        let mut slots = [Slot::<f64>::healthy(); MAX_PAIRS + 2];
        let (mut compared, mut softer, mut worst) = (0, 0, 0.0f64);
        for &angle in &angles {
            let (kn, kd) = pem_stiffness::<f64, Separate, true>(
                &t.pem,
                Some(&t),
                line0,
                angle,
                dline,
                &mut pitch,
                &mut last,
                &mut slots,
            );
            let want = ms.value(angle, d);
            let pairs = mesh.pairs(angle, d);
            let near = |s: f64| {
                [start, end].iter().any(|e| (s - e).abs() < 1e-9)
                    || edges[0].iter().any(|e| (s - e).abs() < 1e-9)
                    || edges[1].iter().any(|e| (line - s - e).abs() < 1e-9)
            };
            let base = mesh.nominal_start + mesh.phase(angle) * mesh.base_pitch;
            if (0..MAX_PAIRS + 2).any(|j| near(base + (j as f64 - 1.0) * mesh.base_pitch)) {
                continue;
            }
            let err = (kn / kd - want).abs() / want;
            worst = worst.max(err);
            assert!(
                err < 1e-12,
                "angle {angle}, d {d}: {} against {want} ({} pairs)",
                kn / kd,
                pairs.count
            );
            compared += 1;
            if want < 0.999 * tr.healthy().mesh(angle, d) {
                softer += 1;
            }
        }
        eprintln!("d {d}: {compared} compared, {softer} softer than healthy, worst {worst:.2e}");
        assert!(compared > angles.len() * 99 / 100);
        // The faulty pairs were met: about 3 of every 55 sampled pairs hold a
        // faulty tooth (more where a pair holds two).
        assert!(softer > angles.len() / 100, "{softer}");
    }
}

#[test]
fn tooth_resolved_models_take_the_table_lookup_and_batch_with_their_own_faults() {
    let settings = Settings {
        dt: 1e-7,
        duration: 1e-3,
        ..Default::default()
    };
    let cracked = cracked_model("");
    let gear = cracked_model(GEAR_FAULTS);
    let deeper = {
        let base = include_str!("../../../../../examples/faults/cracked_pinion.toml");
        let text = base.replace("depth_mm = 2.0", "depth_mm = 3.0");
        crate::config::Config::from_toml_str(&text)
            .unwrap()
            .simulation()
            .unwrap()
            .model
    };
    let healthy = {
        let text = include_str!("../../../../../examples/faults/healthy.toml");
        crate::config::Config::from_toml_str(text)
            .unwrap()
            .simulation()
            .unwrap()
            .model
    };
    let models = [&cracked, &gear, &deeper, &healthy];
    let steppers: Vec<Stepper> = models.iter().map(|m| Stepper::new(m, &settings)).collect();
    let sims: Vec<Sim> = models
        .iter()
        .zip(&steppers)
        .map(|(m, st)| Sim::new(m, &settings, st, &[0.0; NDOF]).unwrap())
        .collect();
    for k in &sims[..3] {
        assert!(matches!(k.stiff, Stiff::Teeth(_)));
    }
    assert!(matches!(sims[3].stiff, Stiff::Pem(_)));
    for (i, a) in sims.iter().enumerate() {
        for (j, b) in sims.iter().enumerate() {
            assert_eq!(a.batches_with(b), i == j, "{i} with {j}");
        }
    }
    // The same faults at another speed share a batch.
    let mut p = cracked.params.clone();
    p.speeds = p.speeds.map(|w| 1.1 * w);
    let faster = GearPairModel::new(p).unwrap();
    let st = Stepper::new(&faster, &settings);
    let k = Sim::new(&faster, &settings, &st, &[0.0; NDOF]).unwrap();
    assert!(k.batches_with(&sims[0]));
}
