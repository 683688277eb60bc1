//! The founding paper's design of experiments (Tables 2 and 3): eight
//! simulations, the highest DFT peak of each translation.

use super::doe::{full_factorial, numbered, run_parallel, Case, Factor};
pub use super::modes::{natural_frequencies, natural_modes};
pub use super::run::{
    run_and_analyse, run_and_analyse_batch, Analysed, ChannelPeak, SpectralRun, CHANNELS,
};
use super::spectrum::Spectrum;
use crate::error::{Error, Result};
use crate::integrate::Stats;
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
