//! `geardyn`: the command-line interface of the geardyn gear-dynamics library.
//!
//! Exit codes: 0 success, 2 bad usage or bad input, 1 a run that failed.

mod config;
mod output;
mod plot;
mod simulate_cmd;
mod stiffness_cmd;

use clap::{Parser, Subcommand};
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
    },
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
    let result = match cli.command {
        Command::Stiffness {
            config,
            json,
            out,
            term_study,
        } => stiffness_cmd::run(&config, json, out.as_deref(), term_study),
        Command::Simulate { config, out, quiet } => simulate_cmd::run(&config, &out, quiet),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<config::InputError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
