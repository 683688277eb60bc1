//! Static transmission error e(t): none, a harmonic series at the mesh
//! frequency, a seeded band-limited random error, or a table.

use crate::error::{Error, Result};
use std::f64::consts::PI;

/// A static transmission error e(t) along the line of action (m), with its rate.
#[derive(Debug, Clone, PartialEq)]
pub enum StaticTransmissionError {
    /// e(t) = 0.
    None,
    /// e(t) = sum_j A_j sin(j w_mesh t + phi_j), j = 1, 2, ...
    Harmonic {
        /// Mesh frequency w_mesh (rad/s).
        mesh_frequency: f64,
        /// Amplitudes A_j (m) of harmonics 1, 2, ...
        amplitudes: Vec<f64>,
        /// Phases phi_j (rad) (missing ones are zero).
        phases: Vec<f64>,
    },
    /// A sum of sinusoids with seeded random frequencies in a band, random
    /// phases and Rayleigh-distributed amplitudes, scaled to a given RMS: a
    /// band-limited random error in the spirit of Kim, Yoo and Chung (2010).
    /// The same seed always gives the same e(t).
    Random {
        /// Angular frequencies (rad/s).
        frequencies: Vec<f64>,
        /// Amplitudes (m).
        amplitudes: Vec<f64>,
        /// Phases (rad).
        phases: Vec<f64>,
    },
    /// A table of (time, e), linearly interpolated, repeating with `period` (s)
    /// when given, else holding its end values.
    Table {
        /// Strictly increasing times (s).
        times: Vec<f64>,
        /// Values (m).
        values: Vec<f64>,
        /// Repeat period (s), at least the span of `times`.
        period: Option<f64>,
    },
}

/// SplitMix64: a tiny, fixed pseudo-random generator, so that a seed gives the
/// same numbers on every platform and every version of geardyn.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

impl StaticTransmissionError {
    /// The random error: `components` sinusoids with frequencies uniform in
    /// [f_min, f_max] (rad/s), scaled to the RMS `rms` (m).
    pub fn random(rms: f64, f_min: f64, f_max: f64, components: usize, seed: u64) -> Result<Self> {
        if !(rms.is_finite() && rms >= 0.0) {
            return Err(Error::invalid(
                "ste.rms_um",
                rms,
                "must be finite and >= 0",
                "finite values >= 0",
            ));
        }
        if !(f_min.is_finite() && f_min > 0.0 && f_max.is_finite() && f_max > f_min) {
            return Err(Error::invalid(
                "ste.band",
                format!("[{f_min}, {f_max}]"),
                "the band must be finite with 0 < f_min < f_max",
                "0 < f_min < f_max",
            ));
        }
        if components == 0 || components > 100_000 {
            return Err(Error::invalid(
                "ste.components",
                components,
                "out of range",
                "1 to 100000",
            ));
        }
        let mut rng = SplitMix64::new(seed);
        let mut frequencies = Vec::with_capacity(components);
        let mut amplitudes = Vec::with_capacity(components);
        let mut phases = Vec::with_capacity(components);
        for _ in 0..components {
            frequencies.push(f_min + (f_max - f_min) * rng.uniform());
            // Rayleigh amplitude: sqrt(-2 ln U), U in (0, 1].
            let u = 1.0 - rng.uniform();
            amplitudes.push((-2.0 * u.ln()).sqrt());
            phases.push(2.0 * PI * rng.uniform());
        }
        let ms: f64 = amplitudes.iter().map(|a| 0.5 * a * a).sum();
        let scale = if ms > 0.0 { rms / ms.sqrt() } else { 0.0 };
        for a in &mut amplitudes {
            *a *= scale;
        }
        Ok(StaticTransmissionError::Random {
            frequencies,
            amplitudes,
            phases,
        })
    }

    /// A table, validated.
    pub fn table(times: Vec<f64>, values: Vec<f64>, period: Option<f64>) -> Result<Self> {
        let bad = |reason: String| Error::InvalidTable {
            what: "static transmission error".into(),
            reason,
        };
        if times.len() < 2 || times.len() != values.len() {
            return Err(bad("needs at least two (time, e) rows".into()));
        }
        for i in 0..times.len() {
            if !times[i].is_finite() || !values[i].is_finite() {
                return Err(bad(format!("row {}: non-finite value", i + 1)));
            }
            if i > 0 && times[i] <= times[i - 1] {
                return Err(bad(format!("row {}: time does not increase", i + 1)));
            }
        }
        if let Some(p) = period {
            let span = times[times.len() - 1] - times[0];
            if !(p.is_finite() && p >= span && p > 0.0) {
                return Err(bad(format!(
                    "period {p} shorter than the table's span {span}"
                )));
            }
        }
        Ok(StaticTransmissionError::Table {
            times,
            values,
            period,
        })
    }

    /// Checks that every number of the error is finite (a NaN or an infinite
    /// amplitude, phase, frequency, time or value would make e(t) NaN), naming
    /// the field and the index that is not.
    pub fn validate(&self) -> Result<()> {
        let lists: Vec<(&str, &[f64])> = match self {
            StaticTransmissionError::None => vec![],
            StaticTransmissionError::Harmonic {
                mesh_frequency,
                amplitudes,
                phases,
            } => vec![
                ("ste.mesh_frequency", std::slice::from_ref(mesh_frequency)),
                ("ste.amplitudes", amplitudes),
                ("ste.phases", phases),
            ],
            StaticTransmissionError::Random {
                frequencies,
                amplitudes,
                phases,
            } => vec![
                ("ste.frequencies", frequencies),
                ("ste.amplitudes", amplitudes),
                ("ste.phases", phases),
            ],
            StaticTransmissionError::Table { times, values, .. } => {
                vec![("ste.times", times), ("ste.values", values)]
            }
        };
        for (field, list) in lists {
            if let Some(i) = list.iter().position(|x| !x.is_finite()) {
                return Err(Error::invalid(
                    format!("{field}[{i}]"),
                    list[i],
                    "is not a finite number",
                    "finite values",
                ));
            }
        }
        Ok(())
    }

    /// e(t) (m) and de/dt (m/s).
    pub fn eval(&self, t: f64) -> (f64, f64) {
        match self {
            StaticTransmissionError::None => (0.0, 0.0),
            StaticTransmissionError::Harmonic {
                mesh_frequency,
                amplitudes,
                phases,
            } => sum_of_sines(
                t,
                amplitudes.iter().enumerate().map(|(j, a)| {
                    (
                        mesh_frequency * (j + 1) as f64,
                        *a,
                        phases.get(j).copied().unwrap_or(0.0),
                    )
                }),
            ),
            StaticTransmissionError::Random {
                frequencies,
                amplitudes,
                phases,
            } => sum_of_sines(
                t,
                frequencies
                    .iter()
                    .zip(amplitudes)
                    .zip(phases)
                    .map(|((w, a), ph)| (*w, *a, *ph)),
            ),
            StaticTransmissionError::Table {
                times,
                values,
                period,
            } => {
                let n = times.len();
                let mut tt = t;
                if let Some(p) = period {
                    tt = times[0] + (t - times[0]).rem_euclid(*p);
                }
                if tt <= times[0] {
                    return (values[0], 0.0);
                }
                if tt >= times[n - 1] {
                    // Inside a periodic gap: interpolate back to the first value.
                    if let Some(p) = period {
                        let t1 = times[0] + p;
                        if t1 > times[n - 1] {
                            let slope = (values[0] - values[n - 1]) / (t1 - times[n - 1]);
                            return (values[n - 1] + slope * (tt - times[n - 1]), slope);
                        }
                    }
                    return (values[n - 1], 0.0);
                }
                let j = times.partition_point(|&x| x <= tt);
                let slope = (values[j] - values[j - 1]) / (times[j] - times[j - 1]);
                (values[j - 1] + slope * (tt - times[j - 1]), slope)
            }
        }
    }
}

/// sum a sin(w t + ph) and its time derivative over (w, a, ph) terms.
fn sum_of_sines(t: f64, terms: impl Iterator<Item = (f64, f64, f64)>) -> (f64, f64) {
    let (mut e, mut de) = (0.0, 0.0);
    for (w, a, ph) in terms {
        let (s, c) = (w * t + ph).sin_cos();
        e += a * s;
        de += a * w * c;
    }
    (e, de)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_error_is_seeded_and_scaled() {
        let a = StaticTransmissionError::random(2e-6, 1e3, 2e4, 64, 7).unwrap();
        let b = StaticTransmissionError::random(2e-6, 1e3, 2e4, 64, 7).unwrap();
        let c = StaticTransmissionError::random(2e-6, 1e3, 2e4, 64, 8).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        // RMS over a long window approaches the target.
        let n = 200_000;
        let ms: f64 = (0..n)
            .map(|i| a.eval(i as f64 * 1e-5).0.powi(2))
            .sum::<f64>()
            / n as f64;
        assert!((ms.sqrt() - 2e-6).abs() < 0.1e-6, "{}", ms.sqrt());
    }

    #[test]
    fn rates_match_finite_differences() {
        let cases = [
            StaticTransmissionError::Harmonic {
                mesh_frequency: 13194.7,
                amplitudes: vec![1e-6, 0.3e-6],
                phases: vec![0.2],
            },
            StaticTransmissionError::random(1e-6, 1e3, 2e4, 16, 1).unwrap(),
            StaticTransmissionError::table(
                vec![0.0, 1e-3, 2e-3],
                vec![0.0, 1e-6, -1e-6],
                Some(3e-3),
            )
            .unwrap(),
        ];
        for s in &cases {
            for t in [1.234e-4, 0.5e-3, 2.5e-3, 4.1e-3] {
                let h = 1e-9;
                let fd = (s.eval(t + h).0 - s.eval(t - h).0) / (2.0 * h);
                let (_, de) = s.eval(t);
                assert!((fd - de).abs() <= 1e-5 * de.abs().max(1e-3), "{fd} {de}");
            }
        }
    }
}
