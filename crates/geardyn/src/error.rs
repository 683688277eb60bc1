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
    /// A time integration that cannot go on: Newton failure, NaN or runaway.
    #[error("run failed at t = {time:.9e} s (step {step}): {reason}; state u = {state:?}")]
    Integration {
        /// What went wrong.
        reason: String,
        /// Time of the failed step (s).
        time: f64,
        /// Index of the failed step.
        step: u64,
        /// Displacements (m, rad) at the failure.
        state: [f64; 6],
    },
    /// The output sink refused a record (for example a full disk).
    #[error("cannot write the results: {reason}")]
    Output {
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
}

impl Error {
    /// Builds an [`Error::InvalidInput`].
    pub fn invalid(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
        allowed: impl Into<String>,
    ) -> Self {
        Error::InvalidInput {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
            allowed: allowed.into(),
        }
    }

    /// The field that failed, where the error names one.
    pub fn field(&self) -> Option<&str> {
        match self {
            Error::InvalidInput { field, .. } => Some(field),
            _ => None,
        }
    }
}

/// Result alias of the library.
pub type Result<T> = std::result::Result<T, Error>;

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
