//! `geardyn`: the command-line interface of the geardyn gear-dynamics library.
//!
//! Exit codes: 0 success, 2 bad usage or bad input, 1 a run that failed,
//! 130 a run stopped by SIGINT or SIGTERM.

use geardyn_cli::{
    bench_cmd, doe_cmd, frc_cmd, modes_cmd, orders_cmd, reproduce_cmd, simulate_cmd, stiffness_cmd,
    sweep_cmd,
};

use clap::{CommandFactory, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Nonlinear vibration of spur gear pairs on flexible supports.
///
/// Config files are TOML with units in the key names (module_mm,
/// pressure_angle_deg, youngs_modulus_gpa, ...); everything inside is SI.
#[derive(Debug, Parser)]
#[command(name = "geardyn", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Mesh stiffness of a gear pair: contact ratio, k_max, k_min, k_mean (N/m)
    /// and each term's compliance at the pitch point (m/N).
    Stiffness {
        /// The pair's TOML configuration (e.g. examples/paper/gear_pair.toml).
        config: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Write mesh_stiffness.csv and plots (PNG, SVG) over two mesh periods into this folder.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also print k_max and k_min for each combination of the potential-energy terms.
        #[arg(long)]
        term_study: bool,
    },
    /// Linear modes about the static state: natural frequencies, damping ratios,
    /// mode shapes, strain and kinetic energy shares; with `--campbell FROM TO`
    /// the Campbell diagram and its critical speeds.
    Modes {
        /// The TOML configuration (e.g. examples/paper/sim1.toml).
        config: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Write modes.json, modes.csv, mode_shapes.csv (and the Campbell files and plots) here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Pinion speed range of a Campbell diagram (rad/s): FROM TO.
        #[arg(long, num_args = 2, value_names = ["FROM", "TO"], allow_hyphen_values = true)]
        campbell: Option<Vec<f64>>,
        /// Speeds of the Campbell diagram (2 to 100000).
        #[arg(long, default_value_t = 200)]
        speeds: usize,
        /// Mesh orders of the Campbell diagram: 1 to this (1 to 12).
        #[arg(long, default_value_t = 3)]
        orders: u32,
    },
    /// Waterfall (short-time Fourier transform against speed) and order cuts
    /// (pinion shaft, gear shaft, mesh orders 1 to 3, after resampling to pinion
    /// angle) of one channel of a `geardyn simulate` result, with the critical
    /// speeds of the Campbell diagram marked: CSV, NPZ, PNG and SVG.
    Orders {
        /// The folder of a `geardyn simulate` run.
        dir: PathBuf,
        /// The channel (a column of response.csv).
        #[arg(long, default_value = "dte_m")]
        channel: String,
        /// Output folder (default DIR/orders_CHANNEL).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Waterfall block length (s).
        #[arg(long, default_value_t = 0.02, allow_hyphen_values = true, value_parser = in_range(1e-6, 100.0, "s"))]
        block_s: f64,
        /// Overlap of successive blocks (0 to 0.9).
        #[arg(long, default_value_t = 0.5, allow_hyphen_values = true, value_parser = in_range(0.0, 0.9, ""))]
        overlap: f64,
        /// Window function.
        #[arg(long, value_enum, default_value_t = WindowArg::Hann)]
        window: WindowArg,
        /// Pinion revolutions per order-cut block (1 to 10000).
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=10000))]
        revolutions: u32,
        /// Samples per pinion revolution after resampling (16 to 65536).
        #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(16..=65536))]
        samples_per_rev: u32,
    },
    /// Integrate the 6-DOF gear-pair dynamics and write response.csv,
    /// response.npz (one array per channel, SI units) and run.json.
    Simulate {
        /// The TOML configuration (e.g. examples/paper/sim1.toml).
        config: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Refuse a run whose files would take more than this (GB).
        #[arg(long, default_value_t = 50.0, value_parser = in_range(1e-6, 1e6, "GB"))]
        max_output_gb: f64,
        /// Result files: `npz` (response.csv and response.npz) or `hdf5` (also
        /// response.h5, for h5py and MATLAB).
        #[arg(long, value_enum, default_value_t = simulate_cmd::Format::Npz)]
        format: simulate_cmd::Format,
        /// Another run's folder (or its indicators.json): its synchronous
        /// average and order spectrum are drawn beside this run's in diagnosis.png.
        #[arg(long)]
        compare: Option<PathBuf>,
        /// Also write phase.png/svg and poincare.csv: channel Y against channel X
        /// (columns of response.csv, or dte_rate_m_s) and their Poincaré map,
        /// sampled once per forcing period; `--phase` alone: dte_m,dte_rate_m_s.
        #[arg(long, value_name = "X,Y", num_args = 0..=1, default_missing_value = "dte_m,dte_rate_m_s")]
        phase: Option<String>,
        /// Start of the phase portrait (at most its last 50000 records are
        /// drawn) and of the Poincaré map (s; default: half the duration).
        #[arg(long, requires = "phase")]
        phase_from: Option<f64>,
    },
    /// Run a factorial design of experiments (factors and levels over config keys) in parallel;
    /// writes cases.csv, cases/case_NNNNN.json as each case ends, responses.csv and effects.md.
    Doe {
        /// The design's TOML file (e.g. examples/paper/doe.toml).
        config: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Threads (0: all cores; at most one per case, and at most 1024); results do not depend on it.
        #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1024))]
        threads: u16,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Reuse the cases an earlier, interrupted run of the same design finished in --out.
        #[arg(long)]
        resume: bool,
        /// Refuse a design of more cases than this.
        #[arg(long, default_value_t = doe_cases_default())]
        max_cases: u64,
    },
    /// Parameter sweeps: `geardyn sweep SWEEP.toml --out DIR` on all cores here, or
    /// `plan` / `run-case` / `collect` for Slurm job arrays (docs/cluster.md).
    #[command(args_conflicts_with_subcommands = true)]
    /// Frequency-response curve: periodic orbits by shooting, continued in one
    /// numeric config key (pseudo-arclength), with their stability and bifurcations.
    Frc {
        /// A simulation config, or an FRC file (`base`, `[overrides]`, `[continuation]`).
        config: PathBuf,
        /// The numeric config key continued in (default: the pinion speed).
        #[arg(long)]
        param: Option<String>,
        /// Start of the range (default: the config's value).
        #[arg(long, allow_hyphen_values = true)]
        from: Option<f64>,
        /// End of the range.
        #[arg(long, allow_hyphen_values = true)]
        to: Option<f64>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Fixed steps per mesh period (default 512).
        #[arg(long)]
        steps_per_mesh_period: Option<u64>,
        /// The orbit's period in mesh periods (default: the excitations' common period).
        #[arg(long)]
        mesh_periods: Option<u64>,
        /// A brute-force sweep's results.csv to overlay on frc.png.
        #[arg(long)]
        sweep: Option<PathBuf>,
        /// Also continue the period-doubled branch from each period doubling
        /// found (branch_doubled_N.csv, bifurcations_doubled_N.csv).
        #[arg(long)]
        period_doubled: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    Sweep {
        /// Cluster steps.
        #[command(subcommand)]
        action: Option<SweepAction>,
        /// The sweep's TOML file (for a run on this machine).
        config: Option<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Threads (0: all cores; at most one per case, and at most 1024); results do not depend on it.
        #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1024))]
        threads: u16,
        /// Reuse the cases an earlier, interrupted run of the same sweep finished.
        #[arg(long)]
        resume: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Refuse a sweep of more cases than this.
        #[arg(long, default_value_t = doe_cases_default())]
        max_cases: u64,
    },
    /// Measure: ns per Newmark step on the paper's simulation 1 at dt = 1e-9 (paper and
    /// exact forms, with and without unbalance), the cost of recording, the build
    /// time of the stiffness tables, and the wall time of the default paper
    /// reproduction on 1 and 2 threads (with
    /// `--paper-dt`, also at the paper's fixed dt = 1e-9).
    Bench {
        /// Print one JSON object (keys ns_per_step_paper_form, ns_per_step_exact_form, ...).
        #[arg(long)]
        json: bool,
        /// Steps per measurement (1 to 1e9).
        #[arg(long, default_value_t = 200_000, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
        steps: u64,
        /// Repeats (the median is reported; 1 to 1000).
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u16).range(1..=1000))]
        repeats: u16,
        /// Also run the paper's reproduction at its fixed dt = 1e-9 s, once on 1
        /// and once on 2 threads (wall time, steps, peak memory of each run;
        /// about 40 s on the 2-core machine of docs/benchmarks.md).
        #[arg(long)]
        paper_dt: bool,
        /// Only the cost of a step with one cracked pinion tooth against the
        /// healthy pair (examples/faults, dt = 1e-7 s).
        #[arg(long)]
        faults: bool,
        /// Only the frequency-response curve of the paper's pair by
        /// continuation (examples/paper/frc.toml) against the brute-force
        /// sweep of examples/paper/speed_sweep.toml, both in this run.
        #[arg(long)]
        frc: bool,
        /// Only the cost of a step of the 1 s run-up of
        /// examples/paper/runup.toml against constant-speed runs over its speed
        /// range (60 to 1300 rad/s), at its torque and at its mesh force,
        /// alternately (about 3 s a repeat).
        #[arg(long)]
        runup: bool,
    },
    /// Reproduce a published result: `geardyn reproduce paper` runs the founding
    /// paper's Table 2 and prints its Table 3 beside the paper's values.
    Reproduce {
        /// What to reproduce (only `paper`).
        #[arg(value_enum)]
        target: Target,
        /// Mesh-law form: paper (as the paper) or exact.
        #[arg(long, value_enum, default_value_t = Law::Paper)]
        law: Law,
        /// Fixed integration step (s), e.g. the paper's 1e-9; default: adaptive steps
        /// with event location (docs/validation/paper.md: the same table as dt = 1e-9).
        /// 1e-12 to 1e-5 s, a whole fraction of the 1e-5 s sample interval.
        #[arg(long, allow_hyphen_values = true, value_parser = in_range(1e-12, 1e-5, "s"))]
        dt: Option<f64>,
        /// Fixed step 1e-7 s.
        #[arg(long)]
        fast: bool,
        /// Local error tolerance of the adaptive steps (m), 1e-15 to 1e-6.
        #[arg(long, default_value_t = reproduce_cmd::DEFAULT_TOLERANCE,
              allow_hyphen_values = true, value_parser = in_range(1e-15, 1e-6, "m"))]
        tolerance_m: f64,
        /// DFT window length (s): 0.125 gives the paper's 8 Hz bins; 1e-3 to 10.
        #[arg(long, default_value_t = 0.125, allow_hyphen_values = true,
              value_parser = in_range(1e-3, 10.0, "s"))]
        window_s: f64,
        /// Start-up time to skip before the window (s), 0 to 10.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true,
              value_parser = in_range(0.0, 10.0, "s"))]
        skip_s: f64,
        /// Window function.
        #[arg(long, value_enum, default_value_t = WindowArg::Rectangular)]
        window: WindowArg,
        /// Initial condition: static equilibrium under the mean load, or all zero.
        #[arg(long, value_enum, default_value_t = Initial::Static)]
        initial: Initial,
        /// Threads (0: all cores; at most one per case, and at most 1024); results do not depend on it.
        #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1024))]
        threads: u16,
        /// Write table3.csv, table3_paper_bins.csv, table3.md, figure2.png/.svg, reproduce.json here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print JSON instead of the Markdown tables.
        #[arg(long)]
        json: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

/// Slurm options shared by `plan` and `collect --resubmit`.
#[derive(Debug, clap::Args)]
struct SlurmArgs {
    /// At most this many array tasks at once (`--array=0-N%M`).
    #[arg(long, default_value_t = 32)]
    max_parallel: usize,
    /// Time limit per task (sbatch `--time`).
    #[arg(long, default_value = "01:00:00")]
    time: String,
    /// Memory per task in MB (sbatch `--mem`).
    #[arg(long, default_value_t = 1000)]
    mem_mb: u64,
    /// CPUs per task (sbatch `--cpus-per-task`).
    #[arg(long, default_value_t = 1)]
    cpus: usize,
    /// Partition (sbatch `--partition`).
    #[arg(long)]
    partition: Option<String>,
    /// The geardyn binary the tasks run (default: this one).
    #[arg(long)]
    geardyn: Option<String>,
}

impl SlurmArgs {
    fn options(&self) -> sweep_cmd::SlurmOptions {
        sweep_cmd::SlurmOptions {
            max_parallel: self.max_parallel,
            time: self.time.clone(),
            mem_mb: self.mem_mb,
            cpus: self.cpus,
            partition: self.partition.clone(),
            geardyn: self.geardyn.clone().unwrap_or_else(|| {
                std::env::current_exe()
                    .map(|p| p.display().to_string())
                    .unwrap_or_else(|_| "geardyn".into())
            }),
        }
    }
}

/// `geardyn sweep` steps for a cluster.
#[derive(Debug, Subcommand)]
enum SweepAction {
    /// Write DIR/plan.json, cases.csv and job.sbatch (a Slurm job array).
    Plan {
        /// The sweep's TOML file.
        config: PathBuf,
        /// The sweep folder (shared by all tasks).
        #[arg(long)]
        out: PathBuf,
        /// Cases per array task.
        #[arg(long, default_value_t = 1)]
        chunk: usize,
        /// Refuse a sweep of more cases than this.
        #[arg(long, default_value_t = doe_cases_default())]
        max_cases: u64,
        #[command(flatten)]
        slurm: SlurmArgs,
    },
    /// Run one array task's cases: `--case $SLURM_ARRAY_TASK_ID`.
    RunCase {
        /// The sweep folder.
        dir: PathBuf,
        /// Array task index.
        #[arg(long)]
        case: usize,
    },
    /// Gather DIR/results.csv; list missing and failed cases.
    Collect {
        /// The sweep folder.
        dir: PathBuf,
        /// Also write DIR/job_missing.sbatch for the tasks that lack cases.
        #[arg(long)]
        resubmit: bool,
        #[command(flatten)]
        slurm: SlurmArgs,
    },
}

/// What `reproduce` can reproduce.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Target {
    /// The founding paper's Tables 2 and 3 and Figure 2.
    Paper,
}

/// Mesh-law form on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Law {
    /// As the paper writes it.
    Paper,
    /// Exact involute kinematics.
    Exact,
}

/// Initial condition on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Initial {
    /// Static equilibrium under the mean load.
    Static,
    /// Zero displacements, nominal speeds.
    Zero,
}

/// Window function on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum WindowArg {
    /// None (the paper's DFT).
    Rectangular,
    /// Hann.
    Hann,
    /// Flat-top.
    FlatTop,
}

/// A value parser of a finite number from `lo` to `hi` (in `unit`): the
/// message of a bad value names the range, and clap names the flag.
fn in_range(lo: f64, hi: f64, unit: &'static str) -> impl Fn(&str) -> Result<f64, String> + Clone {
    move |text: &str| {
        // Each bound in its shorter form: 0.9 and 1e-12.
        let short = |x: f64| {
            let (d, e) = (format!("{x}"), format!("{x:e}"));
            if e.len() < d.len() {
                e
            } else {
                d
            }
        };
        let range = format!("{} to {} {unit}", short(lo), short(hi));
        let range = range.trim_end();
        let x: f64 = text
            .trim()
            .parse()
            .map_err(|_| format!("not a number; allowed: {range}"))?;
        if x.is_finite() && (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(format!("out of range; allowed: finite values from {range}"))
        }
    }
}

/// The library's window of a command-line window.
fn window_of(w: WindowArg) -> geardyn::analysis::spectrum::Window {
    match w {
        WindowArg::Rectangular => geardyn::analysis::spectrum::Window::Rectangular,
        WindowArg::Hann => geardyn::analysis::spectrum::Window::Hann,
        WindowArg::FlatTop => geardyn::analysis::spectrum::Window::FlatTop,
    }
}

/// The default of `--max-cases`.
const fn doe_cases_default() -> u64 {
    geardyn_cli::design::DEFAULT_MAX_CASES
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    // No panic reaches a user: a bug shows as an internal error with exit code 1.
    std::panic::set_hook(Box::new(|info| {
        // A closed pipe (`geardyn ... | head`) is not a bug: end quietly, as a
        // program killed by SIGPIPE would (status 141).
        let text = info.to_string();
        if text.contains("Broken pipe") {
            std::process::exit(141);
        }
        eprintln!("error: internal error in geardyn (please report it with the input that caused it): {info}");
    }));
    geardyn_cli::output::catch_signals();
    let outcome = std::panic::catch_unwind(move || dispatch(cli.command));
    let result = match outcome {
        Ok(r) => r,
        Err(_) => return ExitCode::from(1),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// 2 for bad input (a value, a table, a configuration or design file), 1
/// for a run that failed or anything else.
fn exit_code(e: &anyhow::Error) -> u8 {
    use geardyn::Error;
    if e.downcast_ref::<geardyn_cli::output::Interrupted>()
        .is_some()
    {
        return 130;
    }
    match e.chain().find_map(|c| c.downcast_ref::<Error>()) {
        Some(
            Error::InvalidInput { .. }
            | Error::InvalidTable { .. }
            | Error::Schema { .. }
            | Error::Config { .. },
        ) => 2,
        _ => 1,
    }
}

fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Stiffness {
            config,
            json,
            out,
            term_study,
        } => stiffness_cmd::run(&config, json, out.as_deref(), term_study),
        Command::Modes {
            config,
            json,
            out,
            campbell,
            speeds,
            orders,
        } => modes_cmd::run(&modes_cmd::Args {
            config,
            json,
            out,
            campbell: campbell.map(|v| (v[0], v[1])),
            speeds,
            orders,
        }),
        Command::Orders {
            dir,
            channel,
            out,
            block_s,
            overlap,
            window,
            revolutions,
            samples_per_rev,
        } => orders_cmd::run(&orders_cmd::Args {
            dir,
            channel,
            out,
            block_s,
            overlap,
            window: window_of(window),
            revolutions: revolutions as usize,
            per_rev: samples_per_rev as usize,
        }),
        Command::Simulate {
            config,
            out,
            quiet,
            max_output_gb,
            format,
            compare,
            phase,
            phase_from,
        } => simulate_cmd::run(
            &config,
            &out,
            quiet,
            max_output_gb,
            format,
            compare.as_deref(),
            phase.map(|channels| simulate_cmd::Phase { channels, from: phase_from }).as_ref(),
        ),
        Command::Bench {
            json,
            steps,
            repeats,
            paper_dt,
            faults,
            frc,
            runup,
        } => {
            if runup {
                geardyn_cli::bench_runup::run(json, repeats.into())
            } else if frc {
                geardyn_cli::bench_frc::run(json, repeats.into())
            } else if faults {
                geardyn_cli::bench_faults::run(json, steps, repeats.into())
            } else {
                bench_cmd::run(json, steps, repeats.into(), paper_dt)
            }
        }
        Command::Frc { config, param, from, to, out, steps_per_mesh_period, mesh_periods, sweep, period_doubled, quiet } => {
            frc_cmd::run(&frc_cmd::Args {
                config,
                out,
                continuation: frc_cmd::ContinuationConfig { param, from, to, steps_per_mesh_period, mesh_periods, max_parameter_step: None, max_response_change: None, fine_parameter_step: None, period_doubled: period_doubled.then_some(true) },
                sweep,
                quiet,
            })
        }
        Command::Sweep { action: Some(SweepAction::Plan { config, out, chunk, max_cases, slurm }), .. } => {
            sweep_cmd::plan(&config, &out, chunk, &slurm.options(), max_cases)
        }
        Command::Sweep { action: Some(SweepAction::RunCase { dir, case }), .. } => sweep_cmd::run_case(&dir, case),
        Command::Sweep { action: Some(SweepAction::Collect { dir, resubmit, slurm }), .. } => {
            sweep_cmd::collect(&dir, resubmit.then(|| slurm.options()).as_ref())
        }
        Command::Sweep { action: None, config: Some(c), out: Some(o), threads, resume, quiet, max_cases } => {
            sweep_cmd::run_local(&c, &o, threads.into(), resume, quiet, max_cases)
        }
        Command::Sweep { action: None, .. } => Cli::command()
            .error(
                clap::error::ErrorKind::MissingRequiredArgument,
                "usage: geardyn sweep SWEEP.toml --out DIR (or geardyn sweep plan|run-case|collect ...)",
            )
            .exit(),
        Command::Doe {
            config,
            out,
            threads,
            quiet,
            resume,
            max_cases,
        } => doe_cmd::run(&config, &out, threads.into(), quiet, resume, max_cases),
        Command::Reproduce {
            target: Target::Paper,
            law,
            dt,
            fast,
            tolerance_m,
            window_s,
            skip_s,
            window,
            initial,
            threads,
            out,
            json,
            quiet,
        } => reproduce_cmd::run(&reproduce_cmd::Args {
            law: match law {
                Law::Paper => geardyn::model::MeshLaw::Paper,
                Law::Exact => geardyn::model::MeshLaw::Exact,
            },
            dt: dt.unwrap_or(if fast { reproduce_cmd::FAST_DT } else { 1e-9 }),
            adaptive: (dt.is_none() && !fast).then_some(geardyn::integrate::Adaptive {
                tolerance: tolerance_m,
                ..Default::default()
            }),
            window_length: window_s,
            skip: skip_s,
            window: window_of(window),
            initial: match initial {
                Initial::Static => geardyn::integrate::InitialCondition::StaticEquilibrium,
                Initial::Zero => geardyn::integrate::InitialCondition::Zero,
            },
            threads: threads.into(),
            out,
            json,
            quiet,
        }),
    }
}
