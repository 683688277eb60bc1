//! Waterfalls and order cuts of a run-up: a short-time Fourier transform
//! against time and speed, and the amplitude of chosen orders of the pinion's
//! rotation after resampling the signal to uniform steps of pinion angle.
//!
//! Order o is o times the pinion's rotation frequency: the mesh order n is the
//! order n z_p, the gear's shaft order 1 the order z_p / z_g. In a block of
//! R whole pinion revolutions resampled to S samples per revolution, order o
//! falls on bin o R of the block's DFT (exactly, for o R whole), whatever the
//! speed did inside the block; the block's speed is its angle span over its
//! time span. docs/theory/runup.md.

use super::spectrum::{amplitude_spectrum, Window};
use crate::error::{Error, Result};

/// A short-time Fourier transform: amplitude spectra of overlapping blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct Waterfall {
    /// Block centres (s).
    pub times: Vec<f64>,
    /// Pinion speed at each block centre (rad/s).
    pub speeds: Vec<f64>,
    /// Bin frequencies (rad/s).
    pub frequencies: Vec<f64>,
    /// `amplitudes[b][k]`: block b, bin k (the signal's unit; window gain corrected).
    pub amplitudes: Vec<Vec<f64>>,
}

/// Amplitudes of orders against speed.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderCuts {
    /// The orders (multiples of the pinion's rotation frequency).
    pub orders: Vec<f64>,
    /// Block centres (s).
    pub times: Vec<f64>,
    /// Mean pinion speed of each block (rad/s).
    pub speeds: Vec<f64>,
    /// `amplitudes[o][b]`: order o in block b (the signal's unit).
    pub amplitudes: Vec<Vec<f64>>,
    /// Pinion revolutions per block.
    pub revolutions: usize,
    /// Samples per revolution after resampling.
    pub samples_per_revolution: usize,
}

fn check_overlap(overlap: f64) -> Result<()> {
    if overlap.is_finite() && (0.0..0.95).contains(&overlap) {
        Ok(())
    } else {
        Err(Error::invalid(
            "overlap",
            overlap,
            "the share of a block the next one overlaps",
            "0 <= overlap < 0.95",
        ))
    }
}

/// The start indices of blocks of `len` samples in `n`, overlapping by `overlap`.
fn block_starts(n: usize, len: usize, overlap: f64) -> Vec<usize> {
    let hop = ((len as f64 * (1.0 - overlap)).round() as usize).max(1);
    let mut out = Vec::new();
    let mut s = 0;
    while s + len <= n {
        out.push(s);
        s += hop;
    }
    out
}

/// The waterfall of `x` sampled every `dt` s from t = 0: blocks of `block`
/// samples overlapping by the share `overlap`, each windowed by `window`, its
/// mean removed; `speed(t)` gives the pinion speed at a block's centre.
pub fn waterfall(
    x: &[f64],
    dt: f64,
    block: usize,
    overlap: f64,
    window: Window,
    speed: impl Fn(f64) -> f64,
) -> Result<Waterfall> {
    check_overlap(overlap)?;
    if block < 4 || block > x.len() {
        return Err(Error::invalid(
            "block",
            block,
            format!("a block must hold 4 to {} samples (the signal's)", x.len()),
            format!("4 to {}", x.len()),
        ));
    }
    let mut out = Waterfall {
        times: Vec::new(),
        speeds: Vec::new(),
        frequencies: Vec::new(),
        amplitudes: Vec::new(),
    };
    for s in block_starts(x.len(), block, overlap) {
        let sp = amplitude_spectrum(&x[s..s + block], dt, window, true)?;
        let tc = (s as f64 + 0.5 * (block - 1) as f64) * dt;
        out.times.push(tc);
        out.speeds.push(speed(tc));
        if out.frequencies.is_empty() {
            out.frequencies = sp.frequencies;
        }
        out.amplitudes.push(sp.amplitudes);
    }
    Ok(out)
}

/// The samples of `x` (uniform in time, every `dt` s) at uniform steps of the
/// angle `angle` (rad, the same samples, strictly increasing): `per_rev`
/// samples per revolution from the first whole step above `angle[0]`. The
/// time of each angle step by linear interpolation of the angle (smooth, it
/// is the integral of the speed), the value by 4-point Lagrange interpolation
/// in time. Returns the resampled values and their times. Samples more than
/// [`super::angular::MAX_ANGLE_STEP`] apart are refused.
pub fn resample_to_angle(
    x: &[f64],
    dt: f64,
    angle: &[f64],
    per_rev: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    if x.len() != angle.len() || x.len() < 4 {
        return Err(Error::invalid(
            "angle",
            angle.len(),
            format!("one angle per sample ({} samples), at least 4", x.len()),
            "as many angles as samples",
        ));
    }
    for i in 1..angle.len() {
        if angle[i].partial_cmp(&angle[i - 1]) != Some(std::cmp::Ordering::Greater) {
            return Err(Error::invalid(
                "angle",
                angle[i],
                format!(
                    "the pinion angle must increase (sample {i}): resampling to angle needs a \
                     speed > 0"
                ),
                "a strictly increasing angle",
            ));
        }
        super::angular::check_angle_step(i, angle[i] - angle[i - 1], "angle")?;
    }
    let step = 2.0 * std::f64::consts::PI / per_rev as f64;
    let first = (angle[0] / step).ceil() as i64;
    let last = (angle[angle.len() - 1] / step).floor() as i64;
    let mut values = Vec::with_capacity((last - first + 1).max(0) as usize);
    let mut times = Vec::with_capacity(values.capacity());
    let mut j = 0usize;
    for k in first..=last {
        let a = k as f64 * step;
        while j + 2 < angle.len() && angle[j + 1] < a {
            j += 1;
        }
        let f = (a - angle[j]) / (angle[j + 1] - angle[j]);
        let tf = j as f64 + f;
        // 4-point Lagrange on samples i0..i0+3 around tf.
        let i0 = (tf.floor() as usize).saturating_sub(1).min(x.len() - 4);
        let s = tf - i0 as f64;
        let l = [
            -(s - 1.0) * (s - 2.0) * (s - 3.0) / 6.0,
            s * (s - 2.0) * (s - 3.0) / 2.0,
            -s * (s - 1.0) * (s - 3.0) / 2.0,
            s * (s - 1.0) * (s - 2.0) / 6.0,
        ];
        values.push((0..4).map(|q| l[q] * x[i0 + q]).sum());
        times.push(tf * dt);
    }
    Ok((values, times))
}

/// Order cuts of `x` (sampled every `dt` s from t = 0) with `angle` the
/// pinion's angle at the same samples (rad): resampled to `per_rev` samples
/// per revolution, blocks of `revolutions` revolutions overlapping by
/// `overlap`, windowed by `window`; the amplitude of each order in `orders`
/// from its bin (the nearest, o R rounded).
#[allow(clippy::too_many_arguments)]
pub fn order_cuts(
    x: &[f64],
    dt: f64,
    angle: &[f64],
    orders: &[f64],
    revolutions: usize,
    per_rev: usize,
    overlap: f64,
    window: Window,
) -> Result<OrderCuts> {
    check_overlap(overlap)?;
    if revolutions == 0 || per_rev < 4 {
        return Err(Error::invalid(
            "revolutions",
            revolutions,
            "a block needs at least one revolution of at least 4 samples",
            ">= 1 revolution, >= 4 samples per revolution",
        ));
    }
    let nyquist = per_rev as f64 / 2.0;
    for &o in orders {
        if !(o.is_finite() && o > 0.0 && o < nyquist) {
            return Err(Error::invalid(
                "orders",
                o,
                format!("an order must lie between 0 and the resampled Nyquist order {nyquist}"),
                format!("0 < order < {nyquist} (more samples per revolution for higher orders)"),
            ));
        }
    }
    let (xs, ts) = resample_to_angle(x, dt, angle, per_rev)?;
    let len = revolutions * per_rev;
    if xs.len() < len {
        return Err(Error::invalid(
            "revolutions",
            revolutions,
            format!(
                "the signal spans {:.2} revolutions, fewer than one block",
                xs.len() as f64 / per_rev as f64
            ),
            "fewer revolutions per block or a longer run",
        ));
    }
    let step = 2.0 * std::f64::consts::PI / per_rev as f64;
    let mut out = OrderCuts {
        orders: orders.to_vec(),
        times: Vec::new(),
        speeds: Vec::new(),
        amplitudes: vec![Vec::new(); orders.len()],
        revolutions,
        samples_per_revolution: per_rev,
    };
    for s in block_starts(xs.len(), len, overlap) {
        // The spectrum's "frequencies" are orders: bin spacing 2 pi / (len step) = 1 / R.
        let sp = amplitude_spectrum(&xs[s..s + len], step, window, true)?;
        let (t0, t1) = (ts[s], ts[s + len - 1]);
        out.times.push(0.5 * (t0 + t1));
        out.speeds.push((len - 1) as f64 * step / (t1 - t0));
        for (o, cut) in orders.iter().zip(out.amplitudes.iter_mut()) {
            let k = ((o * revolutions as f64).round() as usize).min(sp.amplitudes.len() - 1);
            cut.push(sp.amplitudes[k]);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::SpeedProfile;

    /// A chirp locked to a ramp's angle, a sin(o phi(t)), has amplitude a at
    /// order o in every block, whatever the speed, and 0 at other orders;
    /// its block speeds are the ramp's.
    #[test]
    fn an_angle_locked_chirp_has_a_flat_order_cut() {
        let prof = SpeedProfile::Ramp {
            from: 300.0,
            to: 900.0,
            duration: 1.0,
        };
        let dt = 1e-5;
        let n = 100_000;
        let ang: Vec<f64> = (0..n).map(|i| prof.eval(i as f64 * dt).0).collect();
        let x: Vec<f64> = ang
            .iter()
            .map(|a| 2.0 * (21.0 * a).sin() + 0.5 * (42.0 * a + 0.3).cos())
            .collect();
        let c = order_cuts(&x, dt, &ang, &[21.0, 42.0, 30.0], 4, 256, 0.5, Window::Hann).unwrap();
        assert!(c.speeds.len() > 40, "{}", c.speeds.len());
        for b in 0..c.speeds.len() {
            assert!(
                (c.amplitudes[0][b] - 2.0).abs() < 1e-3,
                "{}",
                c.amplitudes[0][b]
            );
            assert!(
                (c.amplitudes[1][b] - 0.5).abs() < 1e-3,
                "{}",
                c.amplitudes[1][b]
            );
            assert!(c.amplitudes[2][b] < 1e-3);
            let w = prof.eval(c.times[b]).1;
            assert!((c.speeds[b] - w).abs() < 1e-3 * w, "{} vs {w}", c.speeds[b]);
        }
    }

    /// A sinusoid of fixed frequency shows in the waterfall's bin of that frequency.
    #[test]
    fn a_tone_in_the_waterfall() {
        let dt = 1e-4;
        let n = 20_000;
        let w = 2.0 * std::f64::consts::PI * 125.0;
        let x: Vec<f64> = (0..n).map(|i| 3.0 * (w * i as f64 * dt).sin()).collect();
        let wf = waterfall(&x, dt, 800, 0.5, Window::Hann, |_| 1.0).unwrap();
        assert_eq!(wf.times.len(), 49);
        let k = (w / wf.frequencies[1]).round() as usize;
        for a in &wf.amplitudes {
            assert!((a[k] - 3.0).abs() < 1e-9, "{}", a[k]);
        }
        assert!(waterfall(&x, dt, 800, 0.99, Window::Hann, |_| 1.0).is_err());
    }
}
