//! The Campbell diagram: the natural frequencies of the linearisation against
//! the pinion speed, the mesh-order lines n z_p Omega_p, and the critical
//! speeds where they cross.
//!
//! At each speed the model is linearised about its static state
//! ([`crate::analysis::modal::modal_analysis_at`]) and its modes are matched
//! to the previous speed's by the modal assurance criterion ([`track_by_mac`]),
//! so that a line follows one mode shape and two lines that cross do not swap
//! (sorting by frequency would swap them). In geardyn's planar model the
//! linearisation does not depend on the speed (no gyroscopic coupling, the
//! unbalance is a forcing and left out, the mean mesh stiffness and the static
//! state are independent of the speed), so its lines are horizontal; the
//! critical speeds are then Omega_c = w_k / (n z_p). docs/theory/modes.md.

use super::modal::{mac, mac_weights, modal_analysis_at};
use crate::error::{Error, Result};
use crate::model::{GearPairModel, Vec6, NDOF};

/// A crossing of a natural-frequency line with a mesh-order line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalSpeed {
    /// The tracked line (mode index at the first speed).
    pub mode: usize,
    /// The mesh order n (the line n z_p Omega_p).
    pub order: u32,
    /// Pinion speed of the crossing (rad/s), by linear interpolation between
    /// the two speeds of the diagram around it.
    pub speed: f64,
    /// The frequency there (rad/s), n z_p times `speed`.
    pub frequency: f64,
}

/// A Campbell diagram.
#[derive(Debug, Clone, PartialEq)]
pub struct Campbell {
    /// Pinion speeds (rad/s), ascending.
    pub speeds: Vec<f64>,
    /// `frequencies[s][l]`: line l's natural frequency at speed s (rad/s);
    /// line l is mode l (ascending) at the first speed, then tracked.
    pub frequencies: Vec<Vec6>,
    /// The damping ratios of the same lines (NaN for the rigid-body rotation).
    pub damping_ratios: Vec<Vec6>,
    /// `tracking_mac[s][l]`: the MAC of line l's shape at speed s with its
    /// shape at speed s - 1 (1 at the first speed).
    pub tracking_mac: Vec<Vec6>,
    /// Teeth of the pinion (the mesh order 1 is z_p Omega_p).
    pub pinion_teeth: u32,
    /// The mesh orders drawn.
    pub orders: Vec<u32>,
    /// Every crossing of an elastic line with an order line, ascending in speed.
    pub critical_speeds: Vec<CriticalSpeed>,
}

/// Matches the modes of successive steps by MAC: `shapes[s][k]` is mode k's
/// shape at step s; the result's `[s][l]` is the mode index at step s that
/// continues line l (line l is mode l at step 0), and the MAC with which it
/// continues it. Assignment is greedy from the largest MAC of the previous
/// step's line shapes with this step's shapes (`w` weights the components,
/// [`mac_weights`]).
pub fn track_by_mac(shapes: &[[Vec6; NDOF]], w: &Vec6) -> Vec<([usize; NDOF], Vec6)> {
    let mut out: Vec<([usize; NDOF], Vec6)> = Vec::with_capacity(shapes.len());
    for (s, now) in shapes.iter().enumerate() {
        if s == 0 {
            out.push((std::array::from_fn(|k| k), [1.0; NDOF]));
            continue;
        }
        let (prev_perm, _) = out[s - 1];
        let prev = &shapes[s - 1];
        let mut pairs = Vec::with_capacity(NDOF * NDOF);
        for l in 0..NDOF {
            for (k, shape) in now.iter().enumerate() {
                pairs.push((mac(&prev[prev_perm[l]], shape, w), l, k));
            }
        }
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
        let (mut perm, mut macs) = ([usize::MAX; NDOF], [0.0; NDOF]);
        let mut taken = [false; NDOF];
        for (v, l, k) in pairs {
            if perm[l] == usize::MAX && !taken[k] {
                perm[l] = k;
                macs[l] = v;
                taken[k] = true;
            }
        }
        out.push((perm, macs));
    }
    out
}

/// Crossings of the lines `frequencies[s][l]` over `speeds` with the lines
/// n z_p Omega for each order n: where w_l - n z_p Omega changes sign between
/// two speeds, linearly interpolated. Lines that are 0 (the rigid-body
/// rotation) are skipped.
pub fn crossings(
    speeds: &[f64],
    frequencies: &[Vec6],
    pinion_teeth: u32,
    orders: &[u32],
) -> Vec<CriticalSpeed> {
    let mut out = Vec::new();
    for &n in orders {
        let slope = n as f64 * pinion_teeth as f64;
        for l in 0..NDOF {
            for s in 1..speeds.len() {
                let (w0, w1) = (frequencies[s - 1][l], frequencies[s][l]);
                if w0 <= 0.0 || w1 <= 0.0 {
                    continue;
                }
                let g0 = w0 - slope * speeds[s - 1];
                let g1 = w1 - slope * speeds[s];
                // A sign change, or a touch at the upper end only (not counted twice).
                if (g0 > 0.0 && g1 <= 0.0) || (g0 < 0.0 && g1 >= 0.0) {
                    let f = g0 / (g0 - g1);
                    let speed = speeds[s - 1] + f * (speeds[s] - speeds[s - 1]);
                    out.push(CriticalSpeed {
                        mode: l,
                        order: n,
                        speed,
                        frequency: slope * speed,
                    });
                }
            }
        }
    }
    out.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    out
}

/// The Campbell diagram of `model` over the pinion speeds `speeds` (rad/s,
/// ascending, > 0; the gear turns at -Omega_p r_bp / r_bg) with the mesh
/// orders `orders`.
pub fn campbell(model: &GearPairModel, speeds: &[f64], orders: &[u32]) -> Result<Campbell> {
    if speeds.len() < 2 {
        return Err(Error::invalid(
            "campbell.speeds",
            speeds.len(),
            "a Campbell diagram needs at least two speeds",
            "2 or more speeds",
        ));
    }
    for (i, &w) in speeds.iter().enumerate() {
        if !(w.is_finite() && w > 0.0) || (i > 0 && w <= speeds[i - 1]) {
            return Err(Error::invalid(
                "campbell.speeds",
                w,
                "the speeds must be finite, > 0 and ascending",
                "ascending pinion speeds > 0 (rad/s)",
            ));
        }
    }
    let u0 = crate::integrate::static_equilibrium(model)?;
    let k = model.mean_mesh_stiffness(&u0);
    let rb = model.base_radii();
    let weights = mac_weights(model);
    let mut shapes = Vec::with_capacity(speeds.len());
    let mut freqs = Vec::with_capacity(speeds.len());
    let mut zetas = Vec::with_capacity(speeds.len());
    for &w in speeds {
        let mut p = model.params.clone();
        p.speeds = [w, -w * rb[0] / rb[1]];
        p.speed_profile = None;
        let m = GearPairModel::new(p)?;
        let ma = modal_analysis_at(&m, &u0, k).map_err(|e| {
            Error::invalid(
                "campbell.speeds",
                w,
                format!("the linearisation at this pinion speed has no modes: {e}"),
                "speeds whose terms in Omega^2 stay finite",
            )
        })?;
        shapes.push(std::array::from_fn::<Vec6, NDOF, _>(|j| ma.modes[j].shape));
        freqs.push(std::array::from_fn::<f64, NDOF, _>(|j| {
            ma.modes[j].frequency
        }));
        zetas.push(std::array::from_fn::<f64, NDOF, _>(|j| {
            ma.modes[j].damping_ratio.unwrap_or(f64::NAN)
        }));
    }
    let tracks = track_by_mac(&shapes, &weights);
    let mut frequencies = Vec::with_capacity(speeds.len());
    let mut damping_ratios = Vec::with_capacity(speeds.len());
    let mut tracking_mac = Vec::with_capacity(speeds.len());
    for (s, (perm, macs)) in tracks.iter().enumerate() {
        frequencies.push(std::array::from_fn(|l| freqs[s][perm[l]]));
        damping_ratios.push(std::array::from_fn(|l| zetas[s][perm[l]]));
        tracking_mac.push(*macs);
    }
    let z = model.params.pair.pinion.teeth;
    let critical_speeds = crossings(speeds, &frequencies, z, orders);
    Ok(Campbell {
        speeds: speeds.to_vec(),
        frequencies,
        damping_ratios,
        tracking_mac,
        pinion_teeth: z,
        orders: orders.to_vec(),
        critical_speeds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::linear::LinearSystem;
    use crate::model::MeshLaw;
    use crate::presets::paper_system;

    /// Mode shapes of a family whose first two frequencies cross: the line
    /// that starts as the lower mode must follow its shape up through the
    /// crossing; sorting by frequency would hand it the other shape.
    #[test]
    fn tracking_follows_the_shape_through_a_crossing() {
        let diag = |d: Vec6| -> [[f64; NDOF]; NDOF] {
            std::array::from_fn(|i| std::array::from_fn(|j| if i == j { d[i] } else { 0.0 }))
        };
        let steps: Vec<f64> = (0..21).map(|i| 0.5e6 + 0.1e6 * i as f64).collect();
        let mut shapes = Vec::new();
        let mut freqs = Vec::new();
        for &k0 in &steps {
            let sys = LinearSystem {
                mass: diag([1.0; NDOF]),
                damping: diag([0.0; NDOF]),
                // k0 rises through 1.5e6 (the second DOF's) at step 10.
                stiffness: diag([k0, 1.5e6 + 1.0, 4e6, 9e6, 16e6, 25e6]),
            };
            let m = sys.modes();
            shapes.push(m.shapes);
            freqs.push(m.frequencies);
        }
        let tracks = track_by_mac(&shapes, &[1.0; NDOF]);
        for (s, (perm, macs)) in tracks.iter().enumerate() {
            // Line 0 is DOF 0's mode: sqrt(k0), whichever position it sorts into.
            let w0 = freqs[s][perm[0]];
            assert!((w0 - steps[s].sqrt()).abs() < 1e-9 * w0, "step {s}: {w0}");
            let w1 = freqs[s][perm[1]];
            assert!((w1 - (1.5e6f64 + 1.0).sqrt()).abs() < 1e-9 * w1, "step {s}");
            assert!(macs.iter().all(|&m| m > 1.0 - 1e-12), "step {s}: {macs:?}");
        }
        // And sorted order did swap.
        assert!((freqs[20][1] - steps[20].sqrt()).abs() < 1e-9 * freqs[20][1]);
    }

    #[test]
    fn crossings_of_a_flat_line_are_w_over_n_z() {
        let speeds: Vec<f64> = (0..11).map(|i| 100.0 + 100.0 * i as f64).collect();
        let f: Vec<Vec6> = speeds
            .iter()
            .map(|_| [0.0, 21_000.0, 50_000.0, 1e9, 1e9, 1e9])
            .collect();
        let c = crossings(&speeds, &f, 21, &[1, 2, 3]);
        // 21000 / 21 = 1000 (order 1); / 42 = 500; / 63 = 333.3; 50000 / 63 = 793.65.
        let want = [333.333_333_333, 500.0, 793.650_793_65, 1000.0];
        assert_eq!(c.len(), want.len(), "{c:?}");
        for (ci, w) in c.iter().zip(want) {
            assert!((ci.speed - w).abs() < 1e-6, "{ci:?}");
            assert!((ci.frequency - ci.order as f64 * 21.0 * ci.speed).abs() < 1e-9);
        }
    }

    #[test]
    fn the_paper_pairs_lines_are_flat_and_its_critical_speeds_exact() {
        for law in [MeshLaw::Paper, MeshLaw::Exact] {
            let m = GearPairModel::new(paper_system(1, law)).unwrap();
            let speeds: Vec<f64> = (0..200).map(|i| 50.0 + 5.0 * i as f64).collect();
            let c = campbell(&m, &speeds, &[1, 2, 3]).unwrap();
            let w0 = c.frequencies[0];
            for (s, f) in c.frequencies.iter().enumerate() {
                for l in 1..NDOF {
                    assert!(
                        (f[l] - w0[l]).abs() < 1e-9 * w0[l],
                        "{law:?} speed {s} line {l}"
                    );
                    assert!(c.tracking_mac[s][l] > 1.0 - 1e-9);
                }
            }
            // Every critical speed is w_l / (n z_p), and every such speed in range is listed.
            let mut want = Vec::new();
            for n in [1u32, 2, 3] {
                for &w in &w0[1..] {
                    let sp = w / (n as f64 * 21.0);
                    if sp > speeds[0] && sp <= speeds[speeds.len() - 1] {
                        want.push(sp);
                    }
                }
            }
            want.sort_by(f64::total_cmp);
            assert_eq!(c.critical_speeds.len(), want.len(), "{law:?}");
            for (ci, w) in c.critical_speeds.iter().zip(want) {
                assert!((ci.speed - w).abs() < 1e-9 * w, "{law:?} {ci:?} vs {w}");
            }
        }
    }
}
