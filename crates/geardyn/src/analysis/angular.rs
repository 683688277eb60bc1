//! Angular resampling, the time-synchronous average and the order spectrum.
//!
//! Gear diagnostics look at a signal against the angle of a shaft rather than
//! against time (McFadden 1987, "A revised model for the extraction of
//! periodic waveforms by time domain averaging", Mech. Syst. Signal Process.
//! 1:83): a signal sampled at equal shaft-angle steps, averaged over whole
//! revolutions, keeps what repeats once per revolution of that shaft (the
//! mesh with each of its teeth) and loses what does not (the other shaft's
//! teeth, noise). Its spectrum over one revolution has a bin at every integer
//! shaft order, so the mesh order z and its sidebands z +/- k sit on bins.

use crate::error::{Error, Result};
use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// A signal sampled at equal shaft-angle steps, starting at a whole revolution.
#[derive(Debug, Clone, PartialEq)]
pub struct AngularSignal {
    /// Samples, `samples_per_rev` per revolution, the first at shaft angle
    /// `start_angle` (a multiple of 2 pi).
    pub values: Vec<f64>,
    /// Samples per revolution.
    pub samples_per_rev: usize,
    /// Shaft angle of the first sample (rad), a multiple of 2 pi.
    pub start_angle: f64,
}

impl AngularSignal {
    /// Number of complete revolutions held.
    pub fn revolutions(&self) -> usize {
        self.values.len() / self.samples_per_rev
    }
}

pub(crate) fn check_samples_per_rev(n: usize) -> Result<()> {
    if n < 4 {
        return Err(Error::invalid(
            "angular.samples_per_rev",
            n,
            "too few samples per revolution",
            "at least 4",
        ));
    }
    Ok(())
}

/// The largest angle (rad) between two records that resampling to angle
/// takes: half a revolution. Records further apart do not sample the
/// shaft's first order, and resampling them would invent the signal between
/// them (and, over many revolutions, allocate without bound).
pub const MAX_ANGLE_STEP: f64 = PI;

/// Refuses a step of `step` rad before record `i` beyond [`MAX_ANGLE_STEP`],
/// naming `field`.
pub(crate) fn check_angle_step(i: usize, step: f64, field: &str) -> Result<()> {
    if step <= MAX_ANGLE_STEP {
        return Ok(());
    }
    Err(Error::invalid(
        field,
        step,
        format!(
            "the shaft turns {} rad between records {} and {i}, more than half a revolution: \
             the records do not sample the shaft's orders (record more often: \
             integrator.output_interval_s)",
            crate::error::num(step),
            i - 1
        ),
        "records at most pi rad apart",
    ))
}

/// Resamples `x`, recorded together with the shaft angle `angle` (rad,
/// strictly increasing), at `samples_per_rev` equal angle steps per
/// revolution, from the first whole revolution (angle a multiple of 2 pi) at
/// or after `angle[0]` to the last whole revolution completed by the record.
/// Between records the signal is interpolated by the cubic through the four
/// nearest records (Lagrange; linear next to the ends), so a record sampled
/// finely against the mesh period is resampled to well below its own
/// amplitude error. Records more than [`MAX_ANGLE_STEP`] apart are refused.
pub fn resample_to_angle(
    angle: &[f64],
    x: &[f64],
    samples_per_rev: usize,
) -> Result<AngularSignal> {
    check_samples_per_rev(samples_per_rev)?;
    if angle.len() != x.len() || angle.len() < 4 {
        return Err(Error::invalid(
            "angular.samples",
            format!("{} angles, {} values", angle.len(), x.len()),
            "angles and values must pair up, at least 4 of them",
            "equal lengths >= 4",
        ));
    }
    for (i, w) in angle.windows(2).enumerate() {
        if w[1] <= w[0] || !w[1].is_finite() || !w[0].is_finite() {
            return Err(Error::invalid(
                "angular.angle",
                w[1],
                format!("the shaft angle must increase strictly (sample {})", i + 1),
                format!("values > {}", w[0]),
            ));
        }
        check_angle_step(i + 1, w[1] - w[0], "angular.angle")?;
    }
    let two_pi = 2.0 * PI;
    let first_rev = (angle[0] / two_pi).ceil();
    let last_rev = (angle[angle.len() - 1] / two_pi).floor();
    let revs = last_rev - first_rev;
    if revs < 1.0 {
        return Err(Error::invalid(
            "angular.angle",
            format!("{} to {} rad", angle[0], angle[angle.len() - 1]),
            "the record does not hold one whole revolution",
            "a record spanning at least one whole revolution",
        ));
    }
    let n = revs as usize * samples_per_rev;
    let start = first_rev * two_pi;
    let step = two_pi / samples_per_rev as f64;
    let mut values = Vec::with_capacity(n);
    let mut j = 0usize; // angle[j] <= target < angle[j + 1]
    for i in 0..n {
        let target = start + step * i as f64;
        while j + 2 < angle.len() && angle[j + 1] <= target {
            j += 1;
        }
        values.push(interpolate(angle, x, j, target));
    }
    Ok(AngularSignal {
        values,
        samples_per_rev,
        start_angle: start,
    })
}

/// Cubic Lagrange interpolation through records j-1..j+2 (linear at the ends).
fn interpolate(a: &[f64], x: &[f64], j: usize, t: f64) -> f64 {
    if j == 0 || j + 2 >= a.len() {
        let j = j.min(a.len() - 2);
        let w = (t - a[j]) / (a[j + 1] - a[j]);
        return x[j] + w * (x[j + 1] - x[j]);
    }
    let idx = [j - 1, j, j + 1, j + 2];
    let mut s = 0.0;
    for (m, &im) in idx.iter().enumerate() {
        let mut l = 1.0;
        for (q, &iq) in idx.iter().enumerate() {
            if q != m {
                l *= (t - a[iq]) / (a[im] - a[iq]);
            }
        }
        s += l * x[im];
    }
    s
}

/// [`resample_to_angle`] for a shaft turning at the constant `speed` (rad/s,
/// > 0) from angle `angle0` at the first sample, with samples every `dt` s.
pub fn resample_constant_speed(
    x: &[f64],
    dt: f64,
    speed: f64,
    angle0: f64,
    samples_per_rev: usize,
) -> Result<AngularSignal> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(Error::invalid(
            "angular.speed",
            speed,
            "the shaft speed must be finite and > 0",
            "finite values > 0",
        ));
    }
    let angle: Vec<f64> = (0..x.len())
        .map(|i| angle0 + speed * dt * i as f64)
        .collect();
    resample_to_angle(&angle, x, samples_per_rev)
}

/// The time-synchronous average: the mean over the complete revolutions of
/// `signal`, `samples_per_rev` samples long.
pub fn time_synchronous_average(signal: &AngularSignal) -> Result<Vec<f64>> {
    check_samples_per_rev(signal.samples_per_rev)?;
    let n = signal.samples_per_rev;
    let revs = signal.revolutions();
    if revs == 0 {
        return Err(Error::invalid(
            "angular.revolutions",
            0,
            "no complete revolution to average",
            "at least 1",
        ));
    }
    let mut avg = vec![0.0; n];
    for r in 0..revs {
        for (a, v) in avg.iter_mut().zip(&signal.values[r * n..(r + 1) * n]) {
            *a += v;
        }
    }
    let inv = 1.0 / revs as f64;
    avg.iter_mut().for_each(|a| *a *= inv);
    Ok(avg)
}

/// One revolution `x` (a synchronous average, periodic) band-limited to the
/// orders below `n / 2` and sampled `n` times: the Fourier series of `x`
/// truncated there (orders from `n / 2` up, the Nyquist order included, are
/// removed). With `n` below the length of `x` this is decimation with an
/// ideal anti-aliasing filter: a component above the Nyquist order of `n`
/// samples disappears instead of folding onto a lower order, as plain
/// resampling would fold it. `n` equal to the length returns `x` unchanged.
pub fn band_limit(x: &[f64], n: usize) -> Result<Vec<f64>> {
    check_samples_per_rev(n)?;
    let m = x.len();
    if m < n {
        return Err(Error::invalid(
            "angular.samples_per_rev",
            n,
            format!("more samples than the {m} of the revolution"),
            format!("4 to {m}"),
        ));
    }
    if m == n {
        return Ok(x.to_vec());
    }
    let spec = dft(x)?;
    let keep = n.div_ceil(2); // orders 0..keep-1, all below n / 2
    let scale = n as f64 / m as f64;
    let mut out = vec![realfft::num_complex::Complex::new(0.0, 0.0); n / 2 + 1];
    for (o, c) in out.iter_mut().zip(&spec).take(keep) {
        *o = c * scale;
    }
    idft(&out, n)
}

/// A single-sided amplitude spectrum over shaft orders (cycles per revolution).
#[derive(Debug, Clone, PartialEq)]
pub struct OrderSpectrum {
    /// Orders of the bins (cycles per revolution).
    pub orders: Vec<f64>,
    /// Amplitudes (unit of the signal): a component A cos(k theta + phi) at a bin shows as A.
    pub amplitudes: Vec<f64>,
    /// Bin spacing in orders, 1 / (revolutions in the record).
    pub resolution: f64,
}

impl OrderSpectrum {
    /// Amplitude at the bin nearest `order` (0 outside the spectrum).
    pub fn amplitude_at(&self, order: f64) -> f64 {
        let k = (order / self.resolution).round();
        if k < 0.0 {
            return 0.0;
        }
        self.amplitudes.get(k as usize).copied().unwrap_or(0.0)
    }
}

/// Complex DFT of an angular record (forward, unnormalised).
pub(crate) fn dft(x: &[f64]) -> Result<Vec<realfft::num_complex::Complex<f64>>> {
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(x.len());
    let mut input = x.to_vec();
    let mut out = fft.make_output_vec();
    fft.process(&mut input, &mut out).map_err(|e| {
        Error::invalid(
            "angular.fft",
            x.len(),
            format!("FFT failed: {e}"),
            "a valid length",
        )
    })?;
    Ok(out)
}

/// Inverse of [`dft`] for a record of length `n`, normalised.
pub(crate) fn idft(spec: &[realfft::num_complex::Complex<f64>], n: usize) -> Result<Vec<f64>> {
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_inverse(n);
    let mut input = spec.to_vec();
    // The imaginary parts of the DC and Nyquist bins must be zero.
    input[0].im = 0.0;
    if n % 2 == 0 {
        let last = input.len() - 1;
        input[last].im = 0.0;
    }
    let mut out = fft.make_output_vec();
    fft.process(&mut input, &mut out).map_err(|e| {
        Error::invalid(
            "angular.ifft",
            n,
            format!("inverse FFT failed: {e}"),
            "a valid length",
        )
    })?;
    let inv = 1.0 / n as f64;
    out.iter_mut().for_each(|v| *v *= inv);
    Ok(out)
}

/// The order spectrum of `x`, sampled at `samples_per_rev` equal angle steps
/// per revolution over whole revolutions (the mean is kept at order 0; no window).
pub fn order_spectrum(x: &[f64], samples_per_rev: usize) -> Result<OrderSpectrum> {
    check_samples_per_rev(samples_per_rev)?;
    let n = x.len();
    if n < samples_per_rev || n % samples_per_rev != 0 {
        return Err(Error::invalid(
            "angular.samples",
            n,
            "an order spectrum needs whole revolutions",
            format!("a positive multiple of {samples_per_rev}"),
        ));
    }
    let out = dft(x)?;
    let revs = (n / samples_per_rev) as f64;
    let resolution = 1.0 / revs;
    let mut orders = Vec::with_capacity(out.len());
    let mut amplitudes = Vec::with_capacity(out.len());
    for (k, c) in out.iter().enumerate() {
        let edge = k == 0 || (n % 2 == 0 && k == n / 2);
        let scale = if edge { 1.0 } else { 2.0 } / n as f64;
        orders.push(k as f64 * resolution);
        amplitudes.push(c.norm() * scale);
    }
    Ok(OrderSpectrum {
        orders,
        amplitudes,
        resolution,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records more than half a revolution apart are refused, by both
    /// resamplers, naming the record, instead of being resampled into many
    /// revolutions of invented signal (at 1e15 rad/s and records 1e-5 s
    /// apart, 1.6e9 revolutions from 11 records); half a revolution passes.
    #[test]
    fn records_more_than_half_a_revolution_apart_are_refused() {
        let x = vec![0.0; 11];
        for (step, ok) in [(PI, true), (PI * (1.0 + 1e-12), false), (1e10, false)] {
            let angle: Vec<f64> = (0..11).map(|i| step * i as f64).collect();
            let r = resample_to_angle(&angle, &x, 16);
            let o = crate::analysis::orders::resample_to_angle(&x, 1e-5, &angle, 16);
            assert_eq!(r.is_ok(), ok, "{step}");
            assert_eq!(o.is_ok(), ok, "{step}");
            if !ok {
                let e = r.unwrap_err();
                assert_eq!(e.field(), Some("angular.angle"), "{e}");
                assert!(e.to_string().contains("records 0 and 1"), "{e}");
                assert_eq!(o.unwrap_err().field(), Some("angle"));
            }
        }
    }

    #[test]
    fn resampling_a_constant_speed_sine_is_exact_to_interpolation_error() {
        // x(t) = cos(5 theta(t)), theta = 3 + 100 t, sampled 64 times per order period.
        let speed = 100.0;
        let dt = 2.0 * PI / (speed * 5.0 * 64.0);
        let x: Vec<f64> = (0..20_000)
            .map(|i| (5.0 * (3.0 + speed * dt * i as f64)).cos())
            .collect();
        let s = resample_constant_speed(&x, dt, speed, 3.0, 128).unwrap();
        assert_eq!(s.start_angle, 2.0 * PI);
        assert!(s.revolutions() >= 50);
        for (i, v) in s.values.iter().enumerate() {
            let th = s.start_angle + 2.0 * PI * i as f64 / 128.0;
            assert!((v - (5.0 * th).cos()).abs() < 2e-6, "{i}: {v}");
        }
    }

    #[test]
    fn resampling_follows_a_varying_speed() {
        // theta(t) = 10 t + 2 t^2 (speed rising), x = sin(3 theta).
        let dt = 1e-4;
        let t: Vec<f64> = (0..60_000).map(|i| i as f64 * dt).collect();
        let th: Vec<f64> = t.iter().map(|&t| 10.0 * t + 2.0 * t * t).collect();
        let x: Vec<f64> = th.iter().map(|&a| (3.0 * a).sin()).collect();
        let s = resample_to_angle(&th, &x, 64).unwrap();
        let err = s
            .values
            .iter()
            .enumerate()
            .map(|(i, v)| (v - (3.0 * (s.start_angle + 2.0 * PI * i as f64 / 64.0)).sin()).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-7, "{err}");
        // A non-increasing angle is refused.
        let mut bad = th.clone();
        bad[10] = bad[9];
        assert!(resample_to_angle(&bad, &x, 64).is_err());
    }

    #[test]
    fn synchronous_average_keeps_the_shaft_periodic_part_and_removes_another_shaft() {
        // Order 7 (locked to this shaft) plus order 2.5 (another shaft: it
        // changes sign every revolution and cancels over an even count).
        let n = 256;
        let revs = 40;
        let values: Vec<f64> = (0..n * revs)
            .map(|i| {
                let th = 2.0 * PI * i as f64 / n as f64;
                (7.0 * th).cos() + 0.5 * (2.5 * th).sin()
            })
            .collect();
        let s = AngularSignal {
            values,
            samples_per_rev: n,
            start_angle: 0.0,
        };
        let tsa = time_synchronous_average(&s).unwrap();
        for (i, v) in tsa.iter().enumerate() {
            let th = 2.0 * PI * i as f64 / n as f64;
            assert!((v - (7.0 * th).cos()).abs() < 1e-12, "{i}");
        }
    }

    #[test]
    fn band_limiting_removes_orders_above_nyquist_instead_of_folding_them() {
        // Orders 21 and 273 sampled 1024 times a revolution; 512 samples have
        // their Nyquist order at 256: plain decimation (every other sample)
        // folds 273 onto 512 - 273 = 239, band limiting removes it.
        let m = 1024;
        let x: Vec<f64> = (0..m)
            .map(|i| {
                let th = 2.0 * PI * i as f64 / m as f64;
                (21.0 * th + 0.4).cos() + 0.3 * (273.0 * th).cos()
            })
            .collect();
        let y = band_limit(&x, 512).unwrap();
        for (i, v) in y.iter().enumerate() {
            let th = 2.0 * PI * i as f64 / 512.0;
            assert!((v - (21.0 * th + 0.4).cos()).abs() < 1e-12, "{i}: {v}");
        }
        let folded: Vec<f64> = x.iter().step_by(2).copied().collect();
        let s = order_spectrum(&folded, 512).unwrap();
        assert!((s.amplitude_at(239.0) - 0.3).abs() < 1e-12);
        assert!(order_spectrum(&y, 512).unwrap().amplitude_at(239.0) < 1e-12);
        // An odd count keeps the orders below n / 2 exactly; the same count is the identity.
        let z = band_limit(&x, 101).unwrap();
        assert_eq!(z.len(), 101);
        assert!((z[0] - 0.4f64.cos()).abs() < 1e-12);
        assert_eq!(band_limit(&x, 1024).unwrap(), x);
        assert!(band_limit(&x, 2048).is_err());
    }

    #[test]
    fn order_spectrum_puts_components_on_their_orders_with_their_amplitudes() {
        let n = 512;
        let x: Vec<f64> = (0..2 * n)
            .map(|i| {
                let th = 2.0 * PI * i as f64 / n as f64;
                0.25 + 1.5 * (21.0 * th + 0.3).cos() + 0.2 * (20.0 * th).sin()
            })
            .collect();
        let s = order_spectrum(&x, n).unwrap();
        assert_eq!(s.resolution, 0.5);
        assert!((s.amplitude_at(0.0) - 0.25).abs() < 1e-12);
        assert!((s.amplitude_at(21.0) - 1.5).abs() < 1e-12);
        assert!((s.amplitude_at(20.0) - 0.2).abs() < 1e-12);
        assert!(s.amplitude_at(22.0) < 1e-12);
        assert!(order_spectrum(&x[..n + 3], n).is_err());
    }
}
