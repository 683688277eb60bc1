//! `geardyn doe`: a factorial design of experiments over any config keys.

use crate::design::{self, AnalysisConfig};
use crate::output::write_atomic;
use anyhow::{anyhow, Context, Result};
use geardyn::analysis::doe::{
    cases_per_batch, full_factorial, level_means, numbered, run_parallel, two_level_effects, Case,
    Factor,
};
use geardyn::analysis::paper::{run_and_analyse_batch, SpectralRun, CHANNELS};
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
///
/// A design of more than `max_cases` cases is refused before anything is built.
pub fn run(
    path: &Path,
    out: &Path,
    threads: usize,
    quiet: bool,
    resume: bool,
    max_cases: u64,
) -> Result<()> {
    let (text, doe): (String, DoeConfig) = design::read(path)?;
    if doe.factors.is_empty() {
        return Err(design::invalid(
            path,
            "factors",
            "[]",
            "no factor",
            "at least one [[factors]]",
        )
        .into());
    }
    for (i, f) in doe.factors.iter().enumerate() {
        if f.levels.is_empty() || f.levels.iter().any(|l| !l.is_finite()) || f.keys.is_empty() {
            return Err(design::invalid(
                path,
                format!("factors[{i}]"),
                &f.name,
                "a factor needs keys and levels",
                "one key or more and one finite level or more",
            )
            .into());
        }
    }
    for (i, f) in doe.factors.iter().enumerate() {
        for k in &f.keys {
            design::check_key(path, &format!("factors[{i}].keys"), k)?;
        }
    }
    let (_, base_text, base) = design::load_base(path, &doe.base, &doe.overrides)?;
    let factors: Vec<Factor> = doe
        .factors
        .iter()
        .map(|f| Factor {
            name: f.name.clone(),
            levels: f.levels.clone(),
        })
        .collect();
    design::check_cases(path, factors.iter().map(|f| f.levels.len()), max_cases)?;
    let cases = full_factorial(&factors);
    // Build and check every case before running any.
    let mut sims = Vec::new();
    let mut runs: Vec<SpectralRun> = Vec::new();
    for c in &cases {
        let mut config = base.clone();
        for (f, &l) in doe.factors.iter().zip(&c.levels) {
            for k in &f.keys {
                config.set_key(k, f.levels[l]).with_context(|| {
                    format!("{}: factor `{}` (case {})", path.display(), f.name, c.index)
                })?;
            }
        }
        let sim = config
            .simulation()
            .with_context(|| format!("case {}", c.index))?;
        let run = design::spectral_run(path, &doe.analysis, &sim.settings, sim.initial)
            .with_context(|| format!("case {}", c.index))?;
        sims.push(sim);
        runs.push(run);
    }
    let _lock = crate::output::OutputLock::take(out)?;
    std::fs::create_dir_all(out.join("cases"))
        .with_context(|| format!("cannot create {}", out.display()))?;
    let mut parts = vec![text.as_bytes().to_vec(), base_text.as_bytes().to_vec()];
    parts.extend(design::referenced_contents(&base)?);
    let fingerprint = design::fingerprint(&parts);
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
    // The cases still to run, in groups of up to four consecutive cases with
    // the same run settings, as many groups as threads: a group runs as one
    // batch, whose results equal single runs bit for bit.
    let pending: Vec<usize> = cases
        .iter()
        .filter(|c| reused[c.index].is_none())
        .map(|c| c.index)
        .collect();
    let threads = design::threads_for(threads, pending.len());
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
            Err(e) => failed.push(format!("case {}: {}", c.index, base.input_error(e.clone()))),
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
        "{} cases ({n_reused} reused from an earlier run, {} computed), {} failed; wrote {}/cases.csv, responses.csv, {}cases/",
        cases.len(),
        cases.len() - n_reused,
        failed.len(),
        out.display(),
        if failed.is_empty() { "effects.md, " } else { "" }
    );
    if !failed.is_empty() {
        eprintln!("no effects.md: the effects need every case");
    }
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
