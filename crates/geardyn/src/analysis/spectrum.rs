//! Single-sided amplitude spectra by real FFT, and their highest peaks.

use crate::error::{Error, Result};
use realfft::RealFftPlanner;

/// Window applied before the transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Window {
    /// No window (the paper's DFT).
    #[default]
    Rectangular,
    /// Hann.
    Hann,
    /// Flat-top (accurate amplitudes between bins).
    FlatTop,
}

impl Window {
    fn weight(&self, i: usize, n: usize) -> f64 {
        let x = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
        match self {
            Window::Rectangular => 1.0,
            Window::Hann => 0.5 - 0.5 * x.cos(),
            Window::FlatTop => {
                0.215_578_95 - 0.416_631_58 * x.cos() + 0.277_263_158 * (2.0 * x).cos()
                    - 0.083_578_947 * (3.0 * x).cos()
                    + 0.006_947_368 * (4.0 * x).cos()
            }
        }
    }
}

/// A single-sided amplitude spectrum: a sinusoid of amplitude A at a bin frequency shows as A.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Bin frequencies (rad/s), k * 2 pi / (N dt).
    pub frequencies: Vec<f64>,
    /// Amplitudes, in the unit of the signal.
    pub amplitudes: Vec<f64>,
    /// Bin spacing (rad/s).
    pub resolution: f64,
}

/// The amplitude spectrum of `x` sampled every `dt` seconds, after removing the
/// mean when `remove_mean`, with the window's coherent gain corrected.
pub fn amplitude_spectrum(
    x: &[f64],
    dt: f64,
    window: Window,
    remove_mean: bool,
) -> Result<Spectrum> {
    let n = x.len();
    if n < 4 {
        return Err(Error::invalid(
            "spectrum.samples",
            n,
            "too few samples for a spectrum",
            "at least 4",
        ));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::invalid(
            "spectrum.dt",
            dt,
            "must be finite and > 0",
            "finite values > 0",
        ));
    }
    let mean = if remove_mean {
        x.iter().sum::<f64>() / n as f64
    } else {
        0.0
    };
    let w: Vec<f64> = (0..n).map(|i| window.weight(i, n)).collect();
    let gain = w.iter().sum::<f64>() / n as f64;
    let mut input: Vec<f64> = x.iter().zip(&w).map(|(v, wi)| (v - mean) * wi).collect();
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut out = fft.make_output_vec();
    fft.process(&mut input, &mut out).map_err(|e| {
        Error::invalid("spectrum", n, format!("FFT failed: {e}"), "a finite signal")
    })?;
    let resolution = 2.0 * std::f64::consts::PI / (n as f64 * dt);
    let mut amplitudes: Vec<f64> = out
        .iter()
        .map(|c| 2.0 * c.norm() / (n as f64 * gain))
        .collect();
    amplitudes[0] *= 0.5;
    if n % 2 == 0 {
        let last = amplitudes.len() - 1;
        amplitudes[last] *= 0.5;
    }
    let frequencies = (0..amplitudes.len())
        .map(|k| k as f64 * resolution)
        .collect();
    Ok(Spectrum {
        frequencies,
        amplitudes,
        resolution,
    })
}

/// The highest peak of a spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Bin index.
    pub bin: usize,
    /// Bin frequency (rad/s).
    pub frequency: f64,
    /// Bin amplitude.
    pub amplitude: f64,
    /// Frequency refined by a parabola through the log amplitudes of the three bins around the peak (rad/s).
    pub interpolated_frequency: f64,
}

impl Spectrum {
    /// The highest peak, DC excluded, optionally inside `band` (rad/s).
    pub fn highest_peak(&self, band: Option<(f64, f64)>) -> Option<Peak> {
        let mut best: Option<usize> = None;
        for k in 1..self.amplitudes.len() {
            let f = self.frequencies[k];
            if let Some((lo, hi)) = band {
                if f < lo || f > hi {
                    continue;
                }
            }
            if best.is_none_or(|b| self.amplitudes[k] > self.amplitudes[b]) {
                best = Some(k);
            }
        }
        best.map(|k| {
            let mut fi = self.frequencies[k];
            if k >= 1 && k + 1 < self.amplitudes.len() {
                let (a, b, c) = (
                    self.amplitudes[k - 1],
                    self.amplitudes[k],
                    self.amplitudes[k + 1],
                );
                if a > 0.0 && b > 0.0 && c > 0.0 {
                    let (la, lb, lc) = (a.ln(), b.ln(), c.ln());
                    let den = la - 2.0 * lb + lc;
                    if den < 0.0 {
                        fi += 0.5 * (la - lc) / den * self.resolution;
                    }
                }
            }
            Peak {
                bin: k,
                frequency: self.frequencies[k],
                amplitude: self.amplitudes[k],
                interpolated_frequency: fi,
            }
        })
    }

    /// The amplitude in the bin nearest to `frequency` (rad/s).
    pub fn amplitude_at(&self, frequency: f64) -> (f64, f64) {
        let k = ((frequency / self.resolution).round() as usize).min(self.amplitudes.len() - 1);
        (self.frequencies[k], self.amplitudes[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinusoid_on_a_bin_has_its_amplitude() {
        let n = 1000;
        let dt = 1e-4;
        let w = 2.0 * std::f64::consts::PI / (n as f64 * dt) * 37.0;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                3.0 + 1.5 * (w * i as f64 * dt + 0.4).sin() + 0.2 * (3.0 * w * i as f64 * dt).cos()
            })
            .collect();
        let s = amplitude_spectrum(&x, dt, Window::Rectangular, false).unwrap();
        assert!((s.amplitudes[0] - 3.0).abs() < 1e-12);
        let p = s.highest_peak(None).unwrap();
        assert_eq!(p.bin, 37);
        assert!((p.amplitude - 1.5).abs() < 1e-12);
        assert!((s.amplitude_at(3.0 * w).1 - 0.2).abs() < 1e-12);
        // Between bins the flat-top window keeps the amplitude within its scallop loss, 0.01 dB (0.115 %).
        let w2 = w * 37.5 / 37.0;
        let y: Vec<f64> = (0..n).map(|i| (w2 * i as f64 * dt).sin()).collect();
        let f = amplitude_spectrum(&y, dt, Window::FlatTop, true).unwrap();
        let pk = f.highest_peak(None).unwrap();
        assert!((pk.amplitude - 1.0).abs() < 1.2e-3, "{}", pk.amplitude);
        let h = amplitude_spectrum(&y, dt, Window::Hann, true)
            .unwrap()
            .highest_peak(None)
            .unwrap();
        assert!(
            (h.interpolated_frequency - w2).abs() < 0.05 * f.resolution,
            "{} vs {w2}",
            h.interpolated_frequency
        );
    }
}
