//! `geardyn doe`: a factorial design of experiments over any config keys.

use crate::config::{self, input_error, Config, Loaded};
use crate::simulate_cmd::lib_error;
use crate::stiffness_cmd::write_atomic;
use anyhow::{anyhow, Context, Result};
use geardyn::analysis::doe::{
    cases_per_batch, full_factorial, level_means, numbered, run_parallel, two_level_effects, Case,
    Factor,
};
use geardyn::analysis::paper::{run_and_analyse_batch, SpectralRun, CHANNELS};
use geardyn::analysis::spectrum::Window;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The design file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DoeConfig {
    /// The simulation config every case starts from (relative to this file).
    pub base: PathBuf,
    /// Keys of the base config set to one value for every case (e.g. `"integrator.dt_s" = 1e-7`).
    #[serde(default)]
    pub overrides: std::collections::BTreeMap<String, f64>,
    /// Factors.
    pub factors: Vec<FactorConfig>,
    /// Spectrum settings.
    #[serde(default)]
    pub analysis: AnalysisConfig,
}

/// One factor: the keys it sets (dotted paths in the base config) and its levels.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FactorConfig {
    /// Name in the tables.
    pub name: String,
    /// Config keys set to the level, e.g. `unbalance.pinion.moment_kg_m`.
    pub keys: Vec<String>,
    /// Levels (numbers).
    pub levels: Vec<f64>,
}

/// `[analysis]`.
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

pub(crate) fn default_window() -> f64 {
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

/// Sets the dotted `key` of a parsed config to `value` (the key must exist).
pub fn set_key(root: &mut toml::Value, key: &str, value: f64) -> std::result::Result<(), String> {
    let mut cur = root;
    let parts: Vec<&str> = key.split('.').collect();
    for (i, p) in parts.iter().enumerate() {
        let table = cur
            .as_table_mut()
            .ok_or_else(|| format!("`{key}`: `{p}` is not inside a table"))?;
        if i + 1 == parts.len() {
            let old = table.get(*p).ok_or_else(|| {
                format!("`{key}` is not in the base config (set it there first, to any value)")
            })?;
            let new = match old {
                toml::Value::Integer(_) if value.fract() == 0.0 && value.abs() < 9e15 => {
                    toml::Value::Integer(value as i64)
                }
                toml::Value::Float(_) | toml::Value::Integer(_) => toml::Value::Float(value),
                _ => return Err(format!("`{key}` is not a number in the base config")),
            };
            table.insert((*p).to_string(), new);
            return Ok(());
        }
        cur = table
            .get_mut(*p)
            .ok_or_else(|| format!("`{key}`: no table `{p}` in the base config"))?;
    }
    Err(format!("`{key}`: empty key"))
}

/// Reads the base config that `path` names (relative to it) and applies the
/// overrides: (its path, its text, the parsed and overridden config).
pub fn load_base(
    path: &Path,
    base: &Path,
    overrides: &std::collections::BTreeMap<String, f64>,
) -> Result<(PathBuf, String, toml::Value)> {
    let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
    let base_text = std::fs::read_to_string(&base_path).map_err(|e| {
        anyhow::Error::new(config::InputError(format!(
            "cannot read the base config {}: {e}",
            base_path.display()
        )))
    })?;
    let mut value: toml::Value =
        toml::from_str(&base_text).map_err(|e| input_error(&base_path, e))?;
    for (k, v) in overrides {
        set_key(&mut value, k, *v).map_err(|e| input_error(path, format!("overrides: {e}")))?;
    }
    Ok((base_path, base_text, value))
}

/// The window function named in `[analysis] window`.
pub fn parse_window(path: &Path, name: &str) -> Result<Window> {
    match name {
        "rectangular" => Ok(Window::Rectangular),
        "hann" => Ok(Window::Hann),
        "flat_top" => Ok(Window::FlatTop),
        other => Err(input_error(
            path,
            format!("`analysis.window` = {other:?}: allowed rectangular, hann, flat_top"),
        )),
    }
}

/// The config of one case.
fn case_config(
    base: &toml::Value,
    factors: &[FactorConfig],
    case: &Case,
) -> std::result::Result<Config, String> {
    let mut v = base.clone();
    for (f, &l) in factors.iter().zip(&case.levels) {
        for k in &f.keys {
            set_key(&mut v, k, f.levels[l])?;
        }
    }
    v.try_into::<Config>().map_err(|e| e.to_string())
}

fn peaks_json(a: &geardyn::analysis::paper::Analysed) -> serde_json::Value {
    serde_json::json!({
        "channels": CHANNELS.map(|(n, _)| n),
        "amplitude_m": a.peaks.map(|p| p.amplitude),
        "frequency_rad_s": a.peaks.map(|p| p.frequency),
        "interpolated_frequency_rad_s": a.peaks.map(|p| p.interpolated_frequency),
        "steps": a.stats.steps,
        "kernel_steps": a.stats.kernel_steps,
        "newton_iterations": a.stats.newton_iterations,
        "contact_losses": a.stats.contact_losses,
        "wall_time_s": a.stats.wall_time_s,
    })
}

/// FNV-1a, a fixed 64-bit hash: identifies a design across runs and builds.
pub fn fnv1a(parts: &[&str]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain(std::iter::once(0)) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// A finished case read back for `--resume`: its result if the file belongs to this design.
fn finished(path: &Path, fingerprint: &str, levels: &[f64]) -> Option<serde_json::Value> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    let stored = v["levels"]
        .as_array()?
        .iter()
        .map(|x| x.as_f64())
        .collect::<Option<Vec<f64>>>()?;
    (v["status"] == "ok" && v["design"] == fingerprint && stored == levels)
        .then(|| v["result"].clone())
}

/// Runs `geardyn doe`.
pub fn run(path: &Path, out: &Path, threads: usize, quiet: bool, resume: bool) -> Result<()> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        anyhow::Error::new(config::InputError(format!(
            "cannot read {}: {e}",
            path.display()
        )))
    })?;
    let doe: DoeConfig = toml::from_str(&text).map_err(|e| input_error(path, e))?;
    if doe.factors.is_empty() {
        return Err(input_error(
            path,
            "`factors`: at least one factor is needed",
        ));
    }
    for (i, f) in doe.factors.iter().enumerate() {
        if f.levels.is_empty() || f.levels.iter().any(|l| !l.is_finite()) || f.keys.is_empty() {
            return Err(input_error(
                path,
                format!(
                    "`factors[{i}]` ({}): needs keys and at least one finite level",
                    f.name
                ),
            ));
        }
    }
    let (base_path, base_text, base) = load_base(path, &doe.base, &doe.overrides)?;
    let factors: Vec<Factor> = doe
        .factors
        .iter()
        .map(|f| Factor {
            name: f.name.clone(),
            levels: f.levels.clone(),
        })
        .collect();
    let cases = full_factorial(&factors);
    let window = parse_window(path, &doe.analysis.window)?;
    // Build and check every case before running any.
    let mut sims = Vec::new();
    for c in &cases {
        let cfg = case_config(&base, &doe.factors, c)
            .map_err(|e| input_error(path, format!("case {}: {e}", c.index)))?;
        let loaded = Loaded {
            config: cfg,
            path: base_path.clone(),
        };
        let sim = loaded
            .simulation()
            .with_context(|| format!("case {}", c.index))?;
        sims.push(sim);
    }
    std::fs::create_dir_all(out.join("cases"))
        .with_context(|| format!("cannot create {}", out.display()))?;
    let fingerprint = fnv1a(&[&text, &base_text]);
    let case_file = |c: &Case| out.join("cases").join(format!("case_{:05}.json", c.index));
    let level_values = |c: &Case| -> Vec<f64> {
        factors
            .iter()
            .zip(&c.levels)
            .map(|(f, &l)| f.levels[l])
            .collect()
    };
    let reused: Vec<Option<serde_json::Value>> = cases
        .iter()
        .map(|c| {
            if resume {
                finished(&case_file(c), &fingerprint, &level_values(c))
            } else {
                None
            }
        })
        .collect();
    let n_reused = reused.iter().filter(|r| r.is_some()).count();
    let mut list = String::from("case");
    for f in &factors {
        let _ = write!(list, ",{}", f.name);
    }
    list.push('\n');
    for c in &cases {
        let _ = write!(list, "{}", c.index);
        for (f, &l) in factors.iter().zip(&c.levels) {
            let _ = write!(list, ",{}", f.levels[l]);
        }
        list.push('\n');
    }
    write_atomic(&out.join("cases.csv"), list.as_bytes())?;
    let bar = (!quiet).then(|| indicatif::ProgressBar::new(cases.len() as u64));
    if let Some(b) = &bar {
        b.set_position(n_reused as u64);
    }
    let runs: Vec<SpectralRun> = sims
        .iter()
        .map(|sim| SpectralRun {
            dt: sim.settings.dt,
            window_length: doe.analysis.window_s,
            skip: doe.analysis.skip_s,
            sample_interval: doe.analysis.sample_interval_s,
            window,
            initial: sim.initial,
            adaptive: sim.settings.adaptive,
        })
        .collect();
    // The cases still to run, in groups of up to four consecutive cases with
    // the same run settings, as many groups as threads: a group runs as one
    // batch, whose results equal single runs bit for bit.
    let pending: Vec<usize> = cases
        .iter()
        .filter(|c| reused[c.index].is_none())
        .map(|c| c.index)
        .collect();
    let per_group = cases_per_batch(pending.len(), threads);
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for &i in &pending {
        match groups.last_mut() {
            Some(g) if g.len() < per_group && runs[g[0]] == runs[i] => g.push(i),
            _ => groups.push(vec![i]),
        }
    }
    let group_cases = numbered(groups.len());
    let outputs = run_parallel(
        &group_cases,
        threads,
        |g| -> std::result::Result<
            Vec<std::result::Result<serde_json::Value, geardyn::Error>>,
            (),
        > {
            let members = &groups[g.index];
            let models: Vec<&geardyn::model::GearPairModel> =
                members.iter().map(|&i| &sims[i].model).collect();
            let references = vec![[0.0; 4]; members.len()];
            Ok(
                run_and_analyse_batch(&models, &runs[members[0]], &references)
                    .into_iter()
                    .map(|r| r.map(|a| peaks_json(&a)))
                    .collect(),
            )
        },
        |g, r| {
            let Ok(out) = r else { return };
            for (&i, r) in groups[g.index].iter().zip(out) {
                let c = &cases[i];
                if let Some(b) = &bar {
                    b.inc(1);
                }
                let mut v = serde_json::json!({ "case": c.index, "design": fingerprint, "levels": level_values(c) });
                match r {
                    Ok(res) => {
                        v["status"] = "ok".into();
                        v["result"] = res.clone();
                    }
                    Err(e) => {
                        v["status"] = "failed".into();
                        v["error"] = e.to_string().into();
                    }
                }
                // Atomic: a killed run leaves either the whole file or none.
                let _ = write_atomic(&case_file(c), v.to_string().as_bytes());
            }
        },
    );
    let mut computed: Vec<Option<std::result::Result<serde_json::Value, geardyn::Error>>> =
        (0..cases.len()).map(|_| None).collect();
    for (group, out) in groups.iter().zip(outputs) {
        for (&i, r) in group.iter().zip(out.unwrap_or_default()) {
            computed[i] = Some(r);
        }
    }
    let results: Vec<std::result::Result<serde_json::Value, geardyn::Error>> = cases
        .iter()
        .zip(computed)
        .map(|(c, r)| match (&reused[c.index], r) {
            (Some(v), _) => Ok(v.clone()),
            (None, Some(r)) => r,
            (None, None) => Err(geardyn::Error::Analysis {
                reason: format!("case {} was not run", c.index),
            }),
        })
        .collect();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut table = list.lines().next().unwrap_or("case").to_string();
    for (n, _) in CHANNELS {
        let _ = write!(table, ",amp_{n}_um");
    }
    for (n, _) in CHANNELS {
        let _ = write!(table, ",freq_{n}_rad_s");
    }
    table.push('\n');
    let mut responses: Vec<Vec<f64>> = vec![Vec::new(); 4];
    let mut failed = Vec::new();
    for (c, (r, row)) in cases.iter().zip(results.iter().zip(list.lines().skip(1))) {
        match r {
            Ok(v) => {
                let amp = |k: usize| v["amplitude_m"][k].as_f64().unwrap_or(f64::NAN);
                let freq = |k: usize| v["frequency_rad_s"][k].as_f64().unwrap_or(f64::NAN);
                let _ = write!(table, "{row}");
                for k in 0..4 {
                    let _ = write!(table, ",{:.6}", amp(k) * 1e6);
                    responses[k].push(amp(k) * 1e6);
                }
                for k in 0..4 {
                    let _ = write!(table, ",{:.2}", freq(k));
                }
                table.push('\n');
            }
            Err(e) => failed.push(format!("case {}: {}", c.index, lib_error(path, e.clone()))),
        }
    }
    write_atomic(&out.join("responses.csv"), table.as_bytes())?;
    let mut md = String::new();
    if failed.is_empty() {
        let two = factors.iter().all(|f| f.levels.len() == 2);
        for (k, (n, _)) in CHANNELS.iter().enumerate() {
            if two {
                if let Some(e) = two_level_effects(&factors, &cases, &responses[k]) {
                    let _ = write!(md, "| amp {n} (um) |");
                    for v in &e.main {
                        let _ = write!(md, " {v:+.5} |");
                    }
                    for (_, _, v) in &e.interactions {
                        let _ = write!(md, " {v:+.5} |");
                    }
                    md.push('\n');
                }
            } else {
                let means = level_means(&factors, &cases, &responses[k]);
                let _ = writeln!(
                    md,
                    "| amp {n} (um) | {} |",
                    means
                        .iter()
                        .map(|m| format!("{m:.5?}"))
                        .collect::<Vec<_>>()
                        .join(" | ")
                );
            }
        }
        let head = if two {
            let mut h: Vec<String> = factors.iter().map(|f| f.name.clone()).collect();
            for i in 0..factors.len() {
                for j in i + 1..factors.len() {
                    h.push(format!("{} x {}", factors[i].name, factors[j].name));
                }
            }
            h
        } else {
            factors
                .iter()
                .map(|f| format!("{} (mean per level)", f.name))
                .collect()
        };
        md = format!(
            "| response | {} |\n|---|{}\n{md}",
            head.join(" | "),
            "---|".repeat(head.len())
        );
        write_atomic(&out.join("effects.md"), md.as_bytes())?;
    }
    println!(
        "{} cases ({n_reused} reused from an earlier run, {} computed), {} failed; wrote {}/cases.csv, responses.csv, effects.md, cases/",
        cases.len(),
        cases.len() - n_reused,
        failed.len(),
        out.display()
    );
    if !md.is_empty() {
        println!("{md}");
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(anyhow!(
            "{} case(s) failed:\n{}",
            failed.len(),
            failed.join("\n")
        ))
    }
}
