//! What designs of experiments (`geardyn doe`) and sweeps (`geardyn sweep`)
//! share: the base configuration with its overrides, the spectrum settings,
//! and the fingerprint that identifies a design across runs.

use anyhow::{Context, Result};
use geardyn::analysis::paper::SpectralRun;
use geardyn::analysis::spectrum::Window;
use geardyn::config::{self, Config};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `[analysis]`: the spectrum of every case.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisConfig {
    /// DFT window length (s).
    #[serde(default = "default_window")]
    pub window_s: f64,
    /// Start-up time skipped (s).
    #[serde(default)]
    pub skip_s: f64,
    /// Sampling interval (s), a multiple of the base config's dt.
    #[serde(default = "default_interval")]
    pub sample_interval_s: f64,
    /// `rectangular`, `hann` or `flat_top`.
    #[serde(default = "default_window_kind")]
    pub window: String,
}

fn default_window() -> f64 {
    0.125
}
fn default_interval() -> f64 {
    1e-5
}
fn default_window_kind() -> String {
    "rectangular".into()
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        AnalysisConfig {
            window_s: default_window(),
            skip_s: 0.0,
            sample_interval_s: default_interval(),
            window: default_window_kind(),
        }
    }
}

impl AnalysisConfig {
    /// The window function named in `analysis.window` of the file `path`.
    pub fn window(&self, path: &Path) -> geardyn::Result<Window> {
        match self.window.as_str() {
            "rectangular" => Ok(Window::Rectangular),
            "hann" => Ok(Window::Hann),
            "flat_top" => Ok(Window::FlatTop),
            other => Err(geardyn::Error::in_file(
                path,
                geardyn::Error::invalid(
                    "analysis.window",
                    format!("{other:?}"),
                    "unknown window",
                    "rectangular, hann, flat_top",
                ),
            )),
        }
    }
}

/// Keys of the base config that a spectral run does not read: its duration
/// and records come from `[analysis]`, its scheme is Newmark's with the
/// default Newton tolerance and kernel.
const IGNORED_KEYS: &[&str] = &[
    "integrator.duration_s",
    "integrator.output_interval_s",
    "integrator.method",
    "integrator.rho_inf",
    "integrator.newton_tolerance_m",
    "integrator.kernel",
];

/// Refuses a key (of `[overrides]` or of a factor, `what`) that the cases'
/// spectral runs would ignore.
pub fn check_key(path: &Path, what: &str, key: &str) -> geardyn::Result<()> {
    if IGNORED_KEYS.contains(&key) {
        return Err(invalid(
            path,
            what,
            key,
            "the cases' spectral runs do not read this key: their duration is \
             analysis.skip_s + analysis.window_s, their records every \
             analysis.sample_interval_s, their scheme Newmark's",
            "a key the runs read (e.g. integrator.dt_s, integrator.adaptive_tolerance_m, \
             operating.*, supports.*), or the [analysis] settings",
        ));
    }
    Ok(())
}

/// The spectral run of a case with `settings` and `initial`: `[analysis]`
/// of the design file `path`, checked (an error names the `analysis.` key).
pub fn spectral_run(
    path: &Path,
    analysis: &AnalysisConfig,
    settings: &geardyn::integrate::Settings,
    initial: geardyn::integrate::InitialCondition,
) -> geardyn::Result<SpectralRun> {
    let run = SpectralRun {
        dt: settings.dt,
        window_length: analysis.window_s,
        skip: analysis.skip_s,
        sample_interval: analysis.sample_interval_s,
        window: analysis.window(path)?,
        initial,
        adaptive: settings.adaptive,
    };
    run.duration().map_err(|e| match e {
        geardyn::Error::InvalidInput {
            field,
            value,
            reason,
            allowed,
        } => geardyn::Error::in_file(
            path,
            geardyn::Error::InvalidInput {
                field: format!("analysis.{field}"),
                value,
                reason,
                allowed,
            },
        ),
        e => e,
    })?;
    Ok(run)
}

/// Reads a design file (of any schema `T`): its text and its content.
pub fn read<T: serde::de::DeserializeOwned>(path: &Path) -> geardyn::Result<(String, T)> {
    let text = config::read_text(path)?;
    let design = config::deserialize(&text, Some(path))?;
    Ok((text, design))
}

/// Reads the base config that the design file `path` names (relative to it)
/// and applies the overrides: (its path, its text, the overridden config).
pub fn load_base(
    path: &Path,
    base: &Path,
    overrides: &BTreeMap<String, f64>,
) -> Result<(PathBuf, String, Config)> {
    let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
    let base_text = config::read_text(&base_path)?;
    let mut config = Config::from_toml_str_at(&base_text, &base_path)?;
    for (k, v) in overrides {
        check_key(path, &format!("overrides.\"{k}\""), k)?;
        config
            .set_key(k, *v)
            .with_context(|| format!("{}: [overrides]", path.display()))?;
    }
    Ok((base_path, base_text, config))
}

/// The largest design `doe` and `sweep` run without `--max-cases`.
pub const DEFAULT_MAX_CASES: u64 = 100_000;

/// The number of cases of a full grid of `counts` values per factor,
/// refused (before any allocation) above `limit`, with the estimate and the
/// flag that raises it.
pub fn check_cases(
    path: &Path,
    counts: impl IntoIterator<Item = usize>,
    limit: u64,
) -> geardyn::Result<u64> {
    let mut n: u64 = 1;
    let mut factors = 0u64;
    for c in counts {
        n = n.saturating_mul(c as u64);
        factors += 1;
    }
    if n > limit {
        // Each case holds its levels and a built model while it waits to run.
        let bytes = n as f64 * (8.0 * factors as f64 + 4096.0);
        return Err(invalid(
            path,
            "--max-cases",
            n,
            format!(
                "the design has {n} cases (about {:.3e} bytes of memory before any runs), \
                 more than the limit of {limit} cases",
                bytes
            ),
            format!("at most {limit} cases; raise the limit with --max-cases N"),
        ));
    }
    Ok(n)
}

/// The threads for `jobs` jobs: `requested` (0: every core), at most one per job.
pub fn threads_for(requested: usize, jobs: usize) -> usize {
    let t = if requested == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        requested
    };
    t.min(jobs.max(1))
}

/// The contents of every file `config` refers to ([`Config::referenced_files`]),
/// each after its key: parts of a fingerprint, so that a changed table
/// changes the design.
pub fn referenced_contents(config: &Config) -> geardyn::Result<Vec<Vec<u8>>> {
    let mut parts = Vec::new();
    for f in config.referenced_files() {
        parts.push(f.key.as_bytes().to_vec());
        parts.push(f.contents().map_err(|e| config.input_error(e))?);
    }
    Ok(parts)
}

/// An input error of the design file `path`: the `field` (a key of the
/// design, or a command-line option), its value, why, and what is allowed.
pub fn invalid(
    path: &Path,
    field: impl Into<String>,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
    allowed: impl Into<String>,
) -> geardyn::Error {
    geardyn::Error::in_file(path, geardyn::Error::invalid(field, value, reason, allowed))
}

/// The fingerprint of a design: FNV-1a, a fixed 64-bit hash of its parts
/// (the texts that define it), the same across runs and builds.
pub fn fingerprint<P: AsRef<[u8]>>(parts: &[P]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for &b in p.as_ref().iter().chain(std::iter::once(&0)) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingerprint_is_fnv1a_of_the_parts() {
        // FNV-1a of the empty input is its offset basis; of one NUL byte:
        assert_eq!(fingerprint(&[""]), "af63bd4c8601b7df");
        assert_ne!(fingerprint(&["ab", "c"]), fingerprint(&["a", "bc"]));
    }
}
