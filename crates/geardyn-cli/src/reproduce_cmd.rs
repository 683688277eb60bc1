//! `geardyn reproduce paper`: the paper's Tables 2 and 3 and Figure 2.

use crate::output::write_atomic;
use crate::plot;
use anyhow::{anyhow, Context, Result};
use geardyn::analysis::doe::two_level_effects;
use geardyn::analysis::paper::{
    reproduce, table_2_design, CaseResult, PaperOptions, SpectralRun, CHANNELS, PAPER_TABLE_3,
};
use geardyn::analysis::spectrum::Window;
use geardyn::model::MeshLaw;
use serde_json::json;
use std::fmt::Write as _;
use std::sync::Mutex;

/// The step of the fast mode (s).
pub const FAST_DT: f64 = 1e-7;
/// Default local error tolerance of the adaptive mode (m): docs/validation/paper.md.
pub const DEFAULT_TOLERANCE: f64 = 6e-12;

/// Options of the command.
pub struct Args {
    /// Mesh-law form.
    pub law: MeshLaw,
    /// Step (s) of the fixed-step mode.
    pub dt: f64,
    /// Adaptive stepping (the default), or fixed steps of `dt` when `None`.
    pub adaptive: Option<geardyn::integrate::Adaptive>,
    /// Window (s).
    pub window_length: f64,
    /// Skipped start-up (s).
    pub skip: f64,
    /// Window function.
    pub window: Window,
    /// Initial condition.
    pub initial: geardyn::integrate::InitialCondition,
    /// Threads (0: all).
    pub threads: usize,
    /// Output folder.
    pub out: Option<std::path::PathBuf>,
    /// Print JSON.
    pub json: bool,
    /// No progress bar.
    pub quiet: bool,
}

fn csv_header() -> &'static str {
    "sim,amp_yp_um,amp_xp_um,amp_yg_um,amp_xg_um,freq_yp_rad_s,freq_xp_rad_s,freq_yg_rad_s,freq_xg_rad_s"
}

fn table_csv(results: &[CaseResult], paper_bins: bool) -> String {
    let mut s = String::from(csv_header());
    s.push('\n');
    for r in results {
        let _ = write!(s, "{}", r.sim);
        for p in &r.peaks {
            let a = if paper_bins {
                p.paper_bin_amplitude
            } else {
                p.amplitude
            };
            let _ = write!(s, ",{:.6}", a * 1e6);
        }
        for p in &r.peaks {
            let f = if paper_bins {
                p.paper_bin_frequency
            } else {
                p.frequency
            };
            let _ = write!(s, ",{:.2}", f);
        }
        s.push('\n');
    }
    s
}

fn pct(a: f64, b: f64) -> String {
    if b == 0.0 {
        "n/a".into()
    } else {
        format!("{:+.1} %", (a - b) / b * 100.0)
    }
}

fn markdown(results: &[CaseResult], opts: &PaperOptions) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Reproduced Table 3 ({:?} mesh law, {}, window {} s after {} s, {:?} window, initial condition {:?}). Each cell: geardyn's highest peak, then the paper's value.\n",
        opts.mesh_law,
        match opts.run.adaptive {
            Some(ad) => format!("adaptive steps with event location, tolerance {:e} m", ad.tolerance),
            None => format!("fixed dt = {:e} s", opts.run.dt),
        },
        opts.run.window_length, opts.run.skip, opts.run.window, opts.run.initial
    );
    let _ = writeln!(
        s,
        "| sim | {} | {} |",
        CHANNELS
            .map(|(n, _)| format!("amp {n} um (paper)"))
            .join(" | "),
        CHANNELS
            .map(|(n, _)| format!("freq {n} rad/s (paper)"))
            .join(" | ")
    );
    let _ = writeln!(s, "|---|{}", "---|".repeat(8));
    for r in results {
        let t = PAPER_TABLE_3[r.sim - 1];
        let _ = write!(s, "| {} |", r.sim);
        for (c, p) in r.peaks.iter().enumerate() {
            let _ = write!(s, " {:.3} ({:.3}) |", p.amplitude * 1e6, t[c]);
        }
        for (c, p) in r.peaks.iter().enumerate() {
            let _ = write!(s, " {:.1} ({}) |", p.frequency, t[4 + c]);
        }
        s.push('\n');
    }
    let _ = writeln!(s, "\nAmplitude in the bin where the paper found its peak (um), beside the paper's value and the difference:\n");
    let _ = writeln!(
        s,
        "| sim | {} |",
        CHANNELS.map(|(n, _)| n.to_string()).join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for r in results {
        let t = PAPER_TABLE_3[r.sim - 1];
        let _ = write!(s, "| {} |", r.sim);
        for (c, p) in r.peaks.iter().enumerate() {
            let _ = write!(
                s,
                " {:.3} at {:.1} ({:.3}, {}) |",
                p.paper_bin_amplitude * 1e6,
                p.paper_bin_frequency,
                t[c],
                pct(p.paper_bin_amplitude * 1e6, t[c])
            );
        }
        s.push('\n');
    }
    s
}

/// Main effects and two-factor interactions of Table 2's factors on every
/// response (um), ours and the paper's, as CSV and Markdown.
fn effects(results: &[CaseResult]) -> (String, String) {
    let (factors, cases) = table_2_design();
    let short = ["pinion unbalance", "gear unbalance", "support stiffness"];
    let mut responses: Vec<(String, Vec<f64>)> = Vec::new();
    for (c, (name, _)) in CHANNELS.iter().enumerate() {
        responses.push((
            format!("geardyn peak amp {name}"),
            results.iter().map(|r| r.peaks[c].amplitude * 1e6).collect(),
        ));
        responses.push((
            format!("geardyn amp {name} in the paper's bin"),
            results
                .iter()
                .map(|r| r.peaks[c].paper_bin_amplitude * 1e6)
                .collect(),
        ));
        responses.push((
            format!("paper amp {name}"),
            results
                .iter()
                .map(|r| PAPER_TABLE_3[r.sim - 1][c])
                .collect(),
        ));
    }
    let mut csv = String::from("response,effect,value_um\n");
    let mut md = String::from("| response (um) | A: pinion unbalance | B: gear unbalance | C: support stiffness | AB | AC | BC |\n|---|---|---|---|---|---|---|\n");
    for (name, y) in &responses {
        let Some(e) = two_level_effects(&factors, &cases, y) else {
            continue;
        };
        let _ = write!(md, "| {name} |");
        for (i, v) in e.main.iter().enumerate() {
            let _ = writeln!(csv, "{name},{},{v:.6}", short[i]);
            let _ = write!(md, " {v:+.4} |");
        }
        for (i, j, v) in &e.interactions {
            let _ = writeln!(csv, "{name},{} x {},{v:.6}", short[*i], short[*j]);
            let _ = write!(md, " {v:+.4} |");
        }
        md.push('\n');
    }
    (csv, md)
}

/// Runs the command.
pub fn run(a: &Args) -> Result<()> {
    let opts = PaperOptions {
        mesh_law: a.law,
        run: SpectralRun {
            dt: a.dt,
            window_length: a.window_length,
            skip: a.skip,
            window: a.window,
            initial: a.initial,
            adaptive: a.adaptive,
            ..SpectralRun::default()
        },
    };
    // The settings, checked before any work, named by their flags.
    opts.run.duration().map_err(|e| match e {
        geardyn::Error::InvalidInput {
            field,
            value,
            reason,
            allowed,
        } => geardyn::Error::InvalidInput {
            field: match field.as_str() {
                "sample_interval_s" => "--dt (with the 1e-5 s sample interval)".into(),
                "window_s" => "--window-s".into(),
                "skip_s" => "--skip-s".into(),
                _ => field,
            },
            value,
            reason,
            allowed,
        },
        e => e,
    })?;
    let bar = (!a.quiet).then(|| {
        let b = indicatif::ProgressBar::new(8);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} simulations {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b.set_message(match a.adaptive {
            Some(ad) => format!("(adaptive, tolerance {:e} m)", ad.tolerance),
            None => format!("(dt = {:e} s)", a.dt),
        });
        b.tick();
        b
    });
    let saved = Mutex::new(());
    let _lock = a
        .out
        .as_deref()
        .map(crate::output::OutputLock::take)
        .transpose()?;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir.join("cases"))
            .with_context(|| format!("cannot create {}", dir.join("cases").display()))?;
    }
    let clock = std::time::Instant::now();
    let results = reproduce(
        &opts,
        crate::design::threads_for(a.threads, 8),
        &[4],
        |sim, r| {
            if let Some(b) = &bar {
                b.inc(1);
            }
            // Save each case as soon as it is done.
            if let (Some(dir), Ok(res)) = (&a.out, r) {
                let _guard = saved.lock();
                let v = case_json(res);
                let _ = write_atomic(
                    &dir.join("cases").join(format!("sim{sim}.json")),
                    v.to_string().as_bytes(),
                );
            }
        },
    );
    let wall = clock.elapsed().as_secs_f64();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut ok = Vec::new();
    for r in results {
        ok.push(r.context("a simulation failed")?);
    }
    let (effects_csv, effects_md) = effects(&ok);
    let md = format!(
        "{}\nMain effects and interactions of Table 2's factors (high minus low level; interaction AB is half the change of A's effect between the levels of B):\n\n{effects_md}",
        markdown(&ok, &opts)
    );
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary_json(&ok, &opts, wall))?
        );
    } else {
        println!("{md}");
        let steps: u64 = ok.iter().map(|r| r.stats.steps).sum();
        println!(
            "{} simulations, {steps} steps in all, in {wall:.2} s",
            ok.len()
        );
    }
    if let Some(dir) = &a.out {
        write_atomic(&dir.join("table3.csv"), table_csv(&ok, false).as_bytes())?;
        write_atomic(
            &dir.join("table3_paper_bins.csv"),
            table_csv(&ok, true).as_bytes(),
        )?;
        write_atomic(&dir.join("table3.md"), md.as_bytes())?;
        write_atomic(&dir.join("effects.csv"), effects_csv.as_bytes())?;
        write_atomic(
            &dir.join("reproduce.json"),
            serde_json::to_string_pretty(&summary_json(&ok, &opts, wall))?.as_bytes(),
        )?;
        let sim4 = ok
            .iter()
            .find(|r| r.sim == 4)
            .ok_or_else(|| anyhow!("simulation 4 missing"))?;
        plot::figure2(dir, sim4)?;
        if !a.json {
            println!("wrote {0}/table3.csv, table3_paper_bins.csv, table3.md, effects.csv, figure2.png, figure2.svg, reproduce.json, cases/", dir.display());
        }
    }
    Ok(())
}

fn case_json(r: &CaseResult) -> serde_json::Value {
    json!({
        "sim": r.sim,
        "channels": CHANNELS.map(|(n, _)| n),
        "amplitude_m": r.peaks.map(|p| p.amplitude),
        "frequency_rad_s": r.peaks.map(|p| p.frequency),
        "interpolated_frequency_rad_s": r.peaks.map(|p| p.interpolated_frequency),
        "paper_bin_amplitude_m": r.peaks.map(|p| p.paper_bin_amplitude),
        "paper_bin_frequency_rad_s": r.peaks.map(|p| p.paper_bin_frequency),
        "natural_frequencies_rad_s": r.natural_frequencies,
        "rotation_frequencies_rad_s": r.rotation_frequencies,
        "mesh_frequency_rad_s": r.mesh_frequency,
        "steps": r.stats.steps,
        "rejected_steps": r.stats.rejected_steps,
        "kernel_steps": r.stats.kernel_steps,
        "newton_iterations": r.stats.newton_iterations,
        "contact_losses": r.stats.contact_losses,
        "wall_time_s": r.stats.wall_time_s,
    })
}

fn summary_json(results: &[CaseResult], opts: &PaperOptions, wall: f64) -> serde_json::Value {
    json!({
        "mesh_law": format!("{:?}", opts.mesh_law),
        "dt_s": if opts.run.adaptive.is_some() { serde_json::Value::Null } else { opts.run.dt.into() },
        "adaptive_tolerance_m": opts.run.adaptive.map(|a| a.tolerance),
        "window_s": opts.run.window_length,
        "skip_s": opts.run.skip,
        "window": format!("{:?}", opts.run.window),
        "sample_interval_s": opts.run.sample_interval,
        "initial": format!("{:?}", opts.run.initial),
        "wall_time_s": wall,
        "paper_table_3": PAPER_TABLE_3,
        "cases": results.iter().map(case_json).collect::<Vec<_>>(),
    })
}
