//! Typed errors of the geardyn library.
//!
//! Every input error names the field that failed (a dotted path such as
//! `pinion.teeth`), the value that was given, why it cannot run and what is
//! allowed, so that a user can fix the input without reading the source.

use thiserror::Error;

/// Errors returned by the geardyn library.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// An input value is out of its allowed range, or inconsistent with others.
    #[error("invalid input `{field}` = {value}: {reason} (allowed: {allowed})")]
    InvalidInput {
        /// Dotted path of the field, e.g. `pinion.profile_shift`.
        field: String,
        /// The offending value as given (SI units unless the field name says otherwise).
        value: String,
        /// Why the value cannot be used.
        reason: String,
        /// What would be accepted.
        allowed: String,
    },
    /// Newton's iteration on a step's acceleration did not meet its tolerance.
    #[error(
        "run failed at t = {time:.9e} s (step {step}): Newton did not converge in {iterations} \
         iterations (last correction {correction:.3e} m, residual {residual:.3e}); state u = {state:?}"
    )]
    NewtonNotConverged {
        /// Time of the failed step (s).
        time: f64,
        /// Index of the failed step.
        step: u64,
        /// Iterations taken.
        iterations: u32,
        /// Size of the last correction, as displacement (m, rotations weighted by their base radius).
        correction: f64,
        /// Largest component of the last iterate's residual (N, or N m for a rotation).
        residual: f64,
        /// Displacements (m, rad) at the start of the failed step.
        state: [f64; 6],
    },
    /// A matrix that must be inverted was singular or not finite.
    #[error(
        "run failed at t = {time:.9e} s (step {step}): singular {matrix}; state u = {state:?}"
    )]
    Singular {
        /// Which matrix: `mass matrix`, `Newton tangent`, `static stiffness`.
        matrix: &'static str,
        /// Time (s).
        time: f64,
        /// Step index.
        step: u64,
        /// Displacements (m, rad).
        state: [f64; 6],
    },
    /// A computed quantity became NaN or infinite.
    #[error("run failed at t = {time:.9e} s (step {step}): {quantity} is not finite; state u = {state:?}")]
    NonFinite {
        /// Which quantity or output channel, e.g. `Newton correction`, `dte_m`.
        quantity: String,
        /// Time (s).
        time: f64,
        /// Step index.
        step: u64,
        /// Displacements (m, rad).
        state: [f64; 6],
    },
    /// A displacement or the mesh deflection grew beyond the runaway limit.
    #[error(
        "run failed at t = {time:.9e} s (step {step}): runaway: a displacement or the mesh \
         deflection exceeds {limit:e} m; state u = {state:?}"
    )]
    Runaway {
        /// The limit (m), `integrator.runaway_limit_m`.
        limit: f64,
        /// Time (s).
        time: f64,
        /// Step index.
        step: u64,
        /// Displacements (m, rad).
        state: [f64; 6],
    },
    /// The static equilibrium (the start of a run) could not be found.
    #[error("the static equilibrium did not converge: {reason}; last iterate u = {state:?}")]
    StaticEquilibrium {
        /// Why.
        reason: String,
        /// The last iterate (m, rad).
        state: [f64; 6],
    },
    /// Reading or writing a file failed.
    #[error("{path}: {reason}")]
    Io {
        /// The file or folder.
        path: String,
        /// What failed (the operating system's message).
        reason: String,
    },
    /// A record sink refused a record for a reason other than file I/O.
    #[error("cannot take the results: {reason}")]
    Sink {
        /// Why.
        reason: String,
    },
    /// An analysis of results that cannot be carried out (too few samples, no peak).
    #[error("analysis failed: {reason}")]
    Analysis {
        /// Why.
        reason: String,
    },
    /// A tabulated input (for example a stiffness curve from a CSV file) is malformed.
    #[error("invalid table {what}: {reason}")]
    InvalidTable {
        /// Which table, e.g. the file name.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A configuration text that does not fit its schema: a TOML syntax error,
    /// an unknown key or value, a value of the wrong type, a missing key or section.
    #[error("{}{message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Schema {
        /// Line of the text (from 1), where known.
        line: Option<usize>,
        /// The dotted TOML key concerned, e.g. `pair.modxe_mm`, where known.
        key: Option<String>,
        /// For an unknown key or value, the allowed one closest to it (a
        /// dotted key, or a value), if one is close enough to be a typo.
        suggestion: Option<String>,
        /// What is wrong, with the allowed keys or values.
        message: String,
    },
    /// An input file (a configuration, or a file it names) that cannot be used:
    /// the file and the error found in it, whose fields are TOML keys.
    #[error("{}", in_file_message(path, error))]
    Config {
        /// The file, as it was given.
        path: String,
        /// What is wrong: [`Error::Schema`], [`Error::InvalidInput`] (its `field`
        /// the TOML key), [`Error::InvalidTable`], or [`Error::Io`] for a file
        /// that cannot be read.
        error: Box<Error>,
    },
}

fn in_file_message(path: &str, error: &Error) -> String {
    match error {
        Error::Io { path: p, reason } if p == path => format!("cannot read {path}: {reason}"),
        e => format!("{path}: {e}"),
    }
}

impl Error {
    /// Builds an [`Error::InvalidInput`]. A number whose decimal form runs
    /// past 24 characters (1e300 has 301 digits) is shown in exponent form.
    pub fn invalid(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
        allowed: impl Into<String>,
    ) -> Self {
        let value = value.to_string();
        let value = match value.parse::<f64>() {
            Ok(x) if value.len() > 24 => num(x),
            _ => value,
        };
        Error::InvalidInput {
            field: field.into(),
            value,
            reason: reason.into(),
            allowed: allowed.into(),
        }
    }

    /// Builds an [`Error::Config`]: `error`, found in the input file `path`.
    pub fn in_file(path: impl AsRef<std::path::Path>, error: Error) -> Self {
        Error::Config {
            path: path.as_ref().display().to_string(),
            error: Box::new(error),
        }
    }

    /// Builds an [`Error::Io`] from an I/O error and the path it concerns.
    pub fn io(path: impl AsRef<std::path::Path>, e: &std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            reason: e.to_string(),
        }
    }

    /// Whether this is the failure of one time step (Newton, a singular tangent,
    /// a non-finite value) that a smaller step may avoid; input, I/O and runaway
    /// errors are not.
    pub fn is_step_failure(&self) -> bool {
        matches!(
            self,
            Error::NewtonNotConverged { .. } | Error::Singular { .. } | Error::NonFinite { .. }
        )
    }

    /// Time (s) and step of a run failure, where the error is one.
    pub fn run_failure(&self) -> Option<(f64, u64)> {
        match self {
            Error::NewtonNotConverged { time, step, .. }
            | Error::Singular { time, step, .. }
            | Error::NonFinite { time, step, .. }
            | Error::Runaway { time, step, .. } => Some((*time, *step)),
            _ => None,
        }
    }

    /// The field that failed, where the error names one (for an error in a
    /// configuration file, the TOML key).
    pub fn field(&self) -> Option<&str> {
        match self {
            Error::InvalidInput { field, .. } => Some(field),
            Error::Schema { key, .. } => key.as_deref(),
            Error::Config { error, .. } => error.field(),
            _ => None,
        }
    }
}

/// Result alias of the library.
pub type Result<T> = std::result::Result<T, Error>;

/// `x` for a message: its shortest decimal form, or its exponent form where
/// that runs past 24 characters (1e300 has 301 digits, 1e-300 as many).
pub(crate) fn num(x: f64) -> String {
    let d = x.to_string();
    if d.len() > 24 {
        format!("{x:e}")
    } else {
        d
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(
            field,
            value,
            "must be a finite number greater than zero",
            "finite values > 0",
        ))
    }
}

/// Checks that `value` is finite and lies in `[lo, hi]`.
pub(crate) fn in_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(Error::invalid(
            field,
            value,
            "out of range",
            format!("finite values in [{lo}, {hi}]"),
        ))
    }
}
