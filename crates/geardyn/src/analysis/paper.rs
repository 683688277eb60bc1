//! The founding paper's design of experiments (Tables 2 and 3): eight
//! simulations, the highest DFT peak of each translation.

use super::doe::{full_factorial, numbered, run_parallel, Case, Factor};
use super::spectrum::{amplitude_spectrum, Spectrum, Window};
use crate::error::{Error, Result};
use crate::integrate::{
    simulate, simulate_batch, Adaptive, InitialCondition, Record, RecordSink, Settings, Stats,
};
use crate::model::linear::Modes;
use crate::model::{GearPairModel, MeshLaw, Vec6};
use crate::presets::paper_system;

/// The paper's Table 3: per simulation, amplitudes (um) of y_p, x_p, y_g, x_g,
/// then the frequencies (rad/s) of the same four peaks.
pub const PAPER_TABLE_3: [[f64; 8]; 8] = [
    [1.456, 0.001, 0.578, 0.007, 13220.0, 13220.0, 2262.0, 2262.0],
    [1.455, 0.260, 0.606, 0.007, 13220.0, 653.5, 2262.0, 2262.0],
    [1.466, 0.001, 0.578, 0.054, 13220.0, 13220.0, 2262.0, 251.3],
    [1.466, 0.259, 0.578, 0.054, 13220.0, 653.5, 2262.0, 251.3],
    [1.374, 0.003, 0.615, 0.011, 13220.0, 13220.0, 1609.0, 1659.0],
    [1.373, 0.525, 0.615, 0.011, 13220.0, 653.5, 1609.0, 1659.0],
    [1.374, 0.003, 0.615, 0.110, 13220.0, 13220.0, 1609.0, 251.3],
    [1.373, 0.525, 0.615, 0.110, 13220.0, 653.5, 1609.0, 251.3],
];

/// Table 3's channels in its column order, with their DOF index.
pub const CHANNELS: [(&str, usize); 4] = [("y_p", 1), ("x_p", 0), ("y_g", 4), ("x_g", 3)];

/// How to run a case and take its spectra.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralRun {
    /// Integration step (s); the paper used 1e-9.
    pub dt: f64,
    /// DFT window length (s); 0.125 s gives the paper's 8 Hz bins.
    pub window_length: f64,
    /// Start-up time skipped before the window (s); the paper skipped none.
    pub skip: f64,
    /// Sampling interval of the DFT (s), a multiple of dt.
    pub sample_interval: f64,
    /// Window function (the paper's DFT is rectangular).
    pub window: Window,
    /// Initial condition (the paper does not say; geardyn starts from the static equilibrium).
    pub initial: InitialCondition,
    /// Error-controlled steps with event location instead of the fixed `dt`.
    pub adaptive: Option<Adaptive>,
}

impl Default for SpectralRun {
    fn default() -> Self {
        SpectralRun {
            dt: 1e-9,
            window_length: 0.125,
            skip: 0.0,
            sample_interval: 1e-5,
            window: Window::Rectangular,
            initial: InitialCondition::StaticEquilibrium,
            adaptive: None,
        }
    }
}

/// How to run and analyse the paper's cases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperOptions {
    /// Mesh-law form (the paper's by default).
    pub mesh_law: MeshLaw,
    /// Integration and spectrum settings.
    pub run: SpectralRun,
}

impl Default for PaperOptions {
    fn default() -> Self {
        PaperOptions {
            mesh_law: MeshLaw::Paper,
            run: SpectralRun::default(),
        }
    }
}

/// The highest peak of one channel and its value in the paper's bin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelPeak {
    /// Peak amplitude (m).
    pub amplitude: f64,
    /// Peak bin frequency (rad/s).
    pub frequency: f64,
    /// Peak frequency interpolated between bins (rad/s).
    pub interpolated_frequency: f64,
    /// Amplitude in the bin nearest the paper's peak frequency (m).
    pub paper_bin_amplitude: f64,
    /// That bin's frequency (rad/s).
    pub paper_bin_frequency: f64,
}

/// One simulation's result.
#[derive(Debug, Clone)]
pub struct CaseResult {
    /// Simulation number 1 to 8.
    pub sim: usize,
    /// Peaks of y_p, x_p, y_g, x_g (Table 3's order).
    pub peaks: [ChannelPeak; 4],
    /// The four spectra, when asked for.
    pub spectra: Option<Vec<Spectrum>>,
    /// Linear natural frequencies about the static state, mean mesh stiffness (rad/s).
    pub natural_frequencies: Vec6,
    /// Pinion and gear rotation frequencies |Omega| (rad/s).
    pub rotation_frequencies: [f64; 2],
    /// Mesh frequency (rad/s).
    pub mesh_frequency: f64,
    /// Integration statistics.
    pub stats: Stats,
}

/// The paper's Table 2 as a factorial design: pinion unbalance, gear unbalance,
/// support stiffness, in the paper's order (simulation = case index + 1).
pub fn table_2_design() -> (Vec<Factor>, Vec<Case>) {
    let factors = vec![
        Factor {
            name: "unbalance.pinion.moment_kg_m".into(),
            levels: vec![0.0, 1e-4],
        },
        Factor {
            name: "unbalance.gear.moment_kg_m".into(),
            levels: vec![0.0, 1e-4],
        },
        Factor {
            name: "supports.stiffness_n_per_m".into(),
            levels: vec![1e8, 5e7],
        },
    ];
    let cases = full_factorial(&factors);
    (factors, cases)
}

struct Samples {
    first: u64,
    n: usize,
    count: u64,
    data: Vec<[f64; 4]>,
    /// Per sample: DTE (m), mesh force (N), separated (0/1).
    mesh: Vec<[f64; 3]>,
}

impl RecordSink for Samples {
    fn record(&mut self, r: &Record) -> Result<()> {
        let k = self.count;
        self.count += 1;
        if k >= self.first && self.data.len() < self.n {
            self.data.push(CHANNELS.map(|(_, i)| r.u[i]));
            let sep = if r.mesh.contact == crate::model::Contact::Separated {
                1.0
            } else {
                0.0
            };
            self.mesh.push([r.mesh.dte, r.mesh.force, sep]);
        }
        Ok(())
    }
}

impl SpectralRun {
    /// The time the run integrates (s): from t = 0 to the last sample of the
    /// window (0.12499 s for the paper's run, whose 12,500 samples lie 1e-5 s
    /// apart from t = 0), or why the settings are invalid.
    pub fn duration(&self) -> Result<f64> {
        let (_, first, n) = self.validate()?;
        Ok(self.duration_of(first, n))
    }

    /// [`SpectralRun::duration`] from the index of the window's first sample
    /// and the number of samples.
    fn duration_of(&self, first: u64, n: usize) -> f64 {
        (first as f64 + n as f64 - 1.0) * self.sample_interval
    }

    fn validate(&self) -> Result<(u64, u64, usize)> {
        let every = if self.adaptive.is_some() {
            1.0
        } else {
            self.sample_interval / self.dt
        };
        if !(every.is_finite()
            && every >= 0.999_999
            && (every - every.round()).abs() < 1e-6 * every)
        {
            return Err(Error::invalid(
                "sample_interval_s",
                self.sample_interval,
                format!("must be a whole multiple of dt = {:e} s", self.dt),
                "k * dt, k >= 1",
            ));
        }
        let n = (self.window_length / self.sample_interval).round();
        if !(16.0..1e9).contains(&n) {
            return Err(Error::invalid(
                "window_s",
                self.window_length,
                "too short for a spectrum",
                "at least 16 samples",
            ));
        }
        let first = (self.skip / self.sample_interval).round();
        if !(first >= 0.0 && first.is_finite()) {
            return Err(Error::invalid(
                "skip_s",
                self.skip,
                "must be finite and >= 0",
                ">= 0",
            ));
        }
        Ok((every.round() as u64, first as u64, n as usize))
    }
}

/// The peaks, spectra and statistics of one analysed run.
#[derive(Debug, Clone)]
pub struct Analysed {
    /// Peaks of y_p, x_p, y_g, x_g.
    pub peaks: [ChannelPeak; 4],
    /// Their spectra (same order).
    pub spectra: Vec<Spectrum>,
    /// Integration statistics.
    pub stats: Stats,
    /// RMS of the dynamic transmission error about its mean over the window (m).
    pub dte_rms: f64,
    /// Largest mesh force magnitude over the window (N).
    pub max_mesh_force: f64,
    /// Dynamic factor: the largest mesh force over the nominal T_p / r_bp (-).
    pub dynamic_factor: f64,
    /// Share of the samples in which the teeth are separated (-).
    pub contact_loss_fraction: f64,
    /// Half the peak-to-peak dynamic transmission error over the window (m).
    pub dte_amplitude: f64,
}

/// Runs `model` as `run` says and takes the spectra of the four translations;
/// `reference` gives, per channel, the frequency whose bin is also reported.
pub fn run_and_analyse(
    model: &GearPairModel,
    run: &SpectralRun,
    reference: [f64; 4],
) -> Result<Analysed> {
    run_and_analyse_batch(&[model], run, &[reference])
        .pop()
        .unwrap_or_else(|| {
            Err(Error::Analysis {
                reason: "no result".into(),
            })
        })
}

/// [`run_and_analyse`] for several models with the same run settings, stepped
/// together by [`simulate_batch`] at fixed steps (the same results as one by one).
pub fn run_and_analyse_batch(
    models: &[&GearPairModel],
    run: &SpectralRun,
    references: &[[f64; 4]],
) -> Vec<Result<Analysed>> {
    let (every, first, n) = match run.validate() {
        Ok(x) => x,
        Err(e) => return models.iter().map(|_| Err(e.clone())).collect(),
    };
    let duration = run.duration_of(first, n);
    let settings = match run.adaptive {
        None => Settings {
            dt: run.dt,
            duration: duration.max(run.dt),
            record_every: every,
            progress_every: 0,
            ..Settings::default()
        },
        Some(ad) => Settings {
            dt: run.sample_interval,
            duration: duration.max(run.sample_interval),
            record_every: 1,
            progress_every: 0,
            adaptive: Some(ad),
            ..Settings::default()
        },
    };
    let mut sinks: Vec<Samples> = models
        .iter()
        .map(|_| Samples {
            first,
            n,
            count: 0,
            data: Vec::with_capacity(n),
            mesh: Vec::with_capacity(n),
        })
        .collect();
    let stats: Vec<Result<Stats>> = {
        let mut dyn_sinks: Vec<&mut dyn RecordSink> =
            sinks.iter_mut().map(|s| s as &mut dyn RecordSink).collect();
        if settings.adaptive.is_some() {
            models
                .iter()
                .zip(dyn_sinks.iter_mut())
                .map(|(m, sink)| simulate(m, &settings, &run.initial, &mut **sink))
                .collect()
        } else {
            let ics = vec![run.initial; models.len()];
            simulate_batch(models, &settings, &ics, &mut dyn_sinks)
        }
    };
    models
        .iter()
        .zip(sinks)
        .zip(stats)
        .zip(references)
        .map(|(((m, sink), st), r)| analyse(m, run, *r, sink, st?))
        .collect()
}

/// The spectra and responses of one run's samples.
fn analyse(
    model: &GearPairModel,
    run: &SpectralRun,
    reference: [f64; 4],
    sink: Samples,
    stats: Stats,
) -> Result<Analysed> {
    let n = sink.n;
    if sink.data.len() != n {
        return Err(Error::Analysis {
            reason: format!("expected {n} samples, got {}", sink.data.len()),
        });
    }
    let mut spectra = Vec::new();
    let mut peaks = [ChannelPeak {
        amplitude: 0.0,
        frequency: 0.0,
        interpolated_frequency: 0.0,
        paper_bin_amplitude: 0.0,
        paper_bin_frequency: 0.0,
    }; 4];
    for (c, peak) in peaks.iter_mut().enumerate() {
        let x: Vec<f64> = sink.data.iter().map(|s| s[c]).collect();
        let spec = amplitude_spectrum(&x, run.sample_interval, run.window, true)?;
        let p = spec.highest_peak(None).ok_or_else(|| Error::Analysis {
            reason: "empty spectrum".into(),
        })?;
        let (bf, ba) = spec.amplitude_at(reference[c]);
        *peak = ChannelPeak {
            amplitude: p.amplitude,
            frequency: p.frequency,
            interpolated_frequency: p.interpolated_frequency,
            paper_bin_amplitude: ba,
            paper_bin_frequency: bf,
        };
        spectra.push(spec);
    }
    let nf = sink.mesh.len() as f64;
    let mean = sink.mesh.iter().map(|m| m[0]).sum::<f64>() / nf;
    let dte_rms = (sink.mesh.iter().map(|m| (m[0] - mean).powi(2)).sum::<f64>() / nf).sqrt();
    let max_mesh_force = sink.mesh.iter().map(|m| m[1].abs()).fold(0.0, f64::max);
    let nominal = model.params.drive_torque.abs() / model.base_radii()[0];
    Ok(Analysed {
        peaks,
        spectra,
        stats,
        dte_rms,
        max_mesh_force,
        dynamic_factor: if nominal > 0.0 {
            max_mesh_force / nominal
        } else {
            f64::NAN
        },
        contact_loss_fraction: sink.mesh.iter().map(|m| m[2]).sum::<f64>() / nf,
        dte_amplitude: 0.5
            * (sink
                .mesh
                .iter()
                .map(|m| m[0])
                .fold(f64::NEG_INFINITY, f64::max)
                - sink.mesh.iter().map(|m| m[0]).fold(f64::INFINITY, f64::min)),
    })
}

/// Undamped linear modes about the static state, with the mesh stiffness held at
/// its mean over a mesh period at the static state's centre distance
/// ([`GearPairModel::mean_mesh_stiffness`]): the full, non-symmetric eigenproblem
/// of the numerical linearisation ([`crate::model::linear::LinearSystem::modes`]).
pub fn natural_modes(model: &GearPairModel) -> Result<Modes> {
    let u0 = crate::integrate::static_equilibrium(model)?;
    let k_mean = model.mean_mesh_stiffness(&u0);
    let modes = model.linearise_numeric(0.0, &u0, k_mean).modes();
    if !modes.frequencies.iter().all(|w| w.is_finite()) {
        return Err(Error::invalid(
            "natural_frequencies",
            "NaN",
            "the eigenvalue iteration of the linearised system failed",
            "a positive definite mass matrix and finite stiffness",
        ));
    }
    Ok(modes)
}

/// Linear natural frequencies (rad/s, ascending, the rigid-body rotation first
/// at 0) of [`natural_modes`]. A flutter pair (complex eigenvalues, see
/// [`Modes`]) shows as two equal frequencies; its growth rates are in
/// [`natural_modes`].
pub fn natural_frequencies(model: &GearPairModel) -> Result<Vec6> {
    Ok(natural_modes(model)?.frequencies)
}

/// Runs simulation `sim` (1 to 8) and analyses it.
pub fn run_case(sim: usize, opts: &PaperOptions, keep_spectra: bool) -> Result<CaseResult> {
    let keep = if keep_spectra { vec![sim] } else { vec![] };
    run_cases(&[sim], opts, &keep).pop().unwrap_or_else(|| {
        Err(Error::Analysis {
            reason: "no result".into(),
        })
    })
}

/// Runs all eight simulations on `threads` threads (0: all cores), keeping the
/// spectra of the simulations in `keep`; `on_done` is called as each finishes.
pub fn reproduce(
    opts: &PaperOptions,
    threads: usize,
    keep: &[usize],
    on_done: impl Fn(usize, &Result<CaseResult>) + Sync,
) -> Vec<Result<CaseResult>> {
    let groups = if opts.run.adaptive.is_none() {
        fixed_step_batches(threads)
    } else {
        (1..=table_2_design().1.len()).map(|s| vec![s]).collect()
    };
    let group_cases = numbered(groups.len());
    let results = run_parallel(
        &group_cases,
        threads,
        |c| -> std::result::Result<Vec<Result<CaseResult>>, ()> {
            let sims = &groups[c.index];
            let out = run_cases(sims, opts, keep);
            for (sim, r) in sims.iter().zip(&out) {
                on_done(*sim, r);
            }
            Ok(out)
        },
        |_, _| {},
    );
    results
        .into_iter()
        .flat_map(|r| r.unwrap_or_default())
        .collect()
}

/// How [`reproduce`] groups the paper's simulations (1 to 8) at fixed steps on
/// `threads` threads (0: all cores): up to four per batch, as many batches as
/// threads (a batch's results equal the one-by-one results bit for bit, so
/// the grouping does not change the table). On two threads: 1-4 and 5-8.
pub fn fixed_step_batches(threads: usize) -> Vec<Vec<usize>> {
    let cases = table_2_design().1.len();
    let per_batch = super::doe::cases_per_batch(cases, threads);
    (1..=cases)
        .collect::<Vec<_>>()
        .chunks(per_batch)
        .map(|c| c.to_vec())
        .collect()
}

/// Runs simulations `sims` (1 to 8) as one batch and analyses them.
fn run_cases(sims: &[usize], opts: &PaperOptions, keep: &[usize]) -> Vec<Result<CaseResult>> {
    let mut models = Vec::new();
    for &sim in sims {
        let m = if (1..=8).contains(&sim) {
            GearPairModel::new(paper_system(sim, opts.mesh_law))
        } else {
            Err(Error::invalid(
                "sim",
                sim,
                "the paper has simulations 1 to 8",
                "1 to 8",
            ))
        };
        match m {
            Ok(m) => models.push(m),
            Err(e) => return sims.iter().map(|_| Err(e.clone())).collect(),
        }
    }
    let refs: Vec<&GearPairModel> = models.iter().collect();
    let references: Vec<[f64; 4]> = sims
        .iter()
        .map(|&sim| {
            let t = PAPER_TABLE_3[sim - 1];
            [t[4], t[5], t[6], t[7]]
        })
        .collect();
    let analysed = run_and_analyse_batch(&refs, &opts.run, &references);
    sims.iter()
        .zip(&models)
        .zip(analysed)
        .map(|((&sim, model), a)| {
            let a = a?;
            Ok(CaseResult {
                sim,
                peaks: a.peaks,
                spectra: keep.contains(&sim).then_some(a.spectra),
                natural_frequencies: natural_frequencies(model)?,
                rotation_frequencies: [model.params.speeds[0].abs(), model.params.speeds[1].abs()],
                mesh_frequency: model.mesh_frequency(),
                stats: a.stats,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_run_integrates_to_its_last_sample() {
        // 12,500 samples 1e-5 s apart from t = 0: the last at 0.12499 s.
        let run = SpectralRun::default();
        assert!((run.duration().unwrap() - 0.12499).abs() < 1e-15);
        // Skipping 0.01 s moves the window, and the end, by as much.
        let skipped = SpectralRun {
            skip: 0.01,
            ..SpectralRun::default()
        };
        assert!((skipped.duration().unwrap() - 0.13499).abs() < 1e-15);
        // A sample interval that is no whole multiple of dt is refused.
        let bad = SpectralRun {
            sample_interval: 1.5e-9,
            ..SpectralRun::default()
        };
        assert!(bad.duration().is_err());
    }

    #[test]
    fn two_threads_step_the_paper_in_two_batches_of_four() {
        assert_eq!(
            fixed_step_batches(2),
            vec![vec![1, 2, 3, 4], vec![5, 6, 7, 8]]
        );
        assert_eq!(fixed_step_batches(8).len(), 8);
    }
}
