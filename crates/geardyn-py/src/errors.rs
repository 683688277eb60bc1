//! The library's errors as the package's exceptions (`geardyn.errors`): the
//! message is the library error's text, the one the CLI prints, and the
//! exception carries its parts as attributes.

use geardyn::Error;
use pyo3::exceptions::{PyOSError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// An exception of `geardyn.errors` named `class`, raised with `message`
/// and the keyword arguments `kwargs`.
fn package_error(
    py: Python<'_>,
    class: &str,
    message: String,
    kwargs: &Bound<'_, PyDict>,
) -> PyErr {
    let made = py
        .import("geardyn.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call((message.clone(),), Some(kwargs)));
    match made {
        Ok(obj) => PyErr::from_value(obj),
        // The package is broken (geardyn.errors cannot be imported): the text
        // still reaches the user.
        Err(_) => PyRuntimeError::new_err(message),
    }
}

/// The innermost error of an [`Error::Config`] chain, and the file it names.
fn innermost(e: &Error) -> (&Error, Option<&str>) {
    match e {
        Error::Config { path, error } => {
            let (inner, p) = innermost(error);
            (inner, p.or(Some(path.as_str())))
        }
        other => (other, None),
    }
}

/// The Python exception for a library error: `geardyn.ConfigError` for bad
/// input, `geardyn.SimulationError` for a failed run, `geardyn.AnalysisError`,
/// `OSError` for a file that cannot be read or written.
pub fn to_py(py: Python<'_>, e: &Error) -> PyErr {
    match build(py, e) {
        Ok(err) => err,
        Err(err) => err,
    }
}

fn build(py: Python<'_>, e: &Error) -> PyResult<PyErr> {
    let kw = PyDict::new(py);
    let message = e.to_string();
    let (inner, path) = innermost(e);
    let class = match inner {
        Error::InvalidInput {
            field,
            value,
            reason,
            allowed,
        } => {
            kw.set_item("key", field)?;
            kw.set_item("value", value)?;
            kw.set_item("reason", reason)?;
            kw.set_item("allowed", allowed)?;
            "ConfigError"
        }
        Error::Schema {
            key, suggestion, ..
        } => {
            kw.set_item("key", key)?;
            kw.set_item("suggestion", suggestion)?;
            "ConfigError"
        }
        Error::InvalidTable { what, reason } => {
            kw.set_item("key", what)?;
            kw.set_item("reason", reason)?;
            "ConfigError"
        }
        // A file that a configuration names and that cannot be read is an
        // input error; any other file error is the operating system's.
        Error::Io { .. } if path.is_some() => "ConfigError",
        Error::Io { path, reason } => {
            return Ok(PyOSError::new_err(format!("{path}: {reason}")));
        }
        Error::NewtonNotConverged {
            time, step, state, ..
        } => run_failure(&kw, "newton", Some((*time, *step)), state)?,
        Error::Singular {
            time, step, state, ..
        } => run_failure(&kw, "singular", Some((*time, *step)), state)?,
        Error::NonFinite {
            time, step, state, ..
        } => run_failure(&kw, "non_finite", Some((*time, *step)), state)?,
        Error::Runaway {
            time, step, state, ..
        } => run_failure(&kw, "runaway", Some((*time, *step)), state)?,
        Error::StaticEquilibrium { state, .. } => {
            run_failure(&kw, "static_equilibrium", None, state)?
        }
        Error::Analysis { .. } => "AnalysisError",
        Error::Sink { .. } | Error::Config { .. } => "GeardynError",
    };
    if class == "ConfigError" {
        kw.set_item("path", path)?;
    }
    Ok(package_error(py, class, message, &kw))
}

fn run_failure(
    kw: &Bound<'_, PyDict>,
    kind: &str,
    at: Option<(f64, u64)>,
    state: &[f64; 6],
) -> PyResult<&'static str> {
    kw.set_item("kind", kind)?;
    kw.set_item("time_s", at.map(|a| a.0))?;
    kw.set_item("step", at.map(|a| a.1))?;
    kw.set_item("state", state.to_vec())?;
    Ok("SimulationError")
}

/// `geardyn.InternalError` for a panic of the library (a bug), with the
/// panic's message.
pub fn internal(py: Python<'_>, message: &str) -> PyErr {
    package_error(
        py,
        "InternalError",
        format!("internal error in geardyn (please report it): {message}"),
        &PyDict::new(py),
    )
}

/// The message of a panic's payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}
