//! `geardyn.Config`: the library's configuration ([`geardyn::config::Config`])
//! as a Python object: loaded from TOML or a dict, overridden by dotted key,
//! turned back into a dict or TOML, pickled as its TOML text.

use crate::errors::to_py;
use geardyn::config::{Config as LibConfig, Value};
use geardyn::Error;
use pyo3::exceptions::{PyKeyError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::path::PathBuf;

/// A geardyn configuration: the TOML format of the CLI, with units in the
/// key names (`module_mm`, `pinion_speed_rad_s`, ...), checked by the same
/// schema. Immutable: `with_values` returns a new configuration.
#[pyclass(module = "geardyn", name = "Config", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct Config {
    /// The library's configuration.
    pub inner: LibConfig,
}

/// A Python value as a TOML value; `key` names it in errors. `None` inside
/// a dict leaves the key out.
fn to_value(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(Value::Integer(obj.extract()?));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::String(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("`{key}`: the keys of a table must be strings"))
            })?;
            if v.is_none() {
                continue;
            }
            let dotted = if key.is_empty() {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            table.insert(k, to_value(&v, &dotted)?);
        }
        return Ok(Value::Table(table));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = obj.try_iter()?.collect::<PyResult<_>>()?;
        return items
            .iter()
            .map(|v| to_value(v, key))
            .collect::<PyResult<Vec<_>>>()
            .map(Value::Array);
    }
    // numpy arrays and scalars, and anything else with `tolist`.
    if obj.hasattr("tolist")? {
        return to_value(&obj.call_method0("tolist")?, key);
    }
    // os.PathLike: a file name.
    if obj.hasattr("__fspath__")? {
        let os = obj.py().import("os")?;
        return to_value(&os.call_method1("fspath", (obj,))?, key);
    }
    if obj.hasattr("__index__")? {
        return Ok(Value::Integer(obj.call_method0("__index__")?.extract()?));
    }
    if obj.hasattr("__float__")? {
        return Ok(Value::Float(obj.call_method0("__float__")?.extract()?));
    }
    Err(PyTypeError::new_err(format!(
        "`{key}`: a {} cannot be a configuration value (numbers, strings, booleans, lists and dicts can)",
        obj.get_type().name()?
    )))
}

/// A TOML value as a Python object (tables as dicts, arrays as lists).
fn from_value<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        Value::Float(f) => PyFloat::new(py, *f).into_any(),
        Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| from_value(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, from_value(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// An error of a configuration made from a dict: its line and the TOML
/// excerpt refer to the text the dict was written as, so both are left out.
fn without_text_position(e: Error) -> Error {
    match e {
        Error::Schema {
            key,
            suggestion,
            message,
            ..
        } => Error::Schema {
            line: None,
            key,
            suggestion,
            message: message.lines().next().unwrap_or_default().to_string(),
        },
        Error::Config { path, error } => Error::Config {
            path,
            error: Box::new(without_text_position(*error)),
        },
        other => other,
    }
}

/// What `__reduce__` returns: the function that rebuilds a configuration and
/// its arguments (the TOML text and the path).
type Reduced<'py> = (Bound<'py, PyAny>, (String, Option<String>));

impl Config {
    fn lib(py: Python<'_>, r: geardyn::Result<LibConfig>) -> PyResult<Config> {
        r.map(|inner| Config { inner }).map_err(|e| to_py(py, &e))
    }
}

#[pymethods]
impl Config {
    /// Reads and checks the TOML configuration file `path` (as `geardyn
    /// simulate PATH` does). File names in it are relative to its folder.
    ///
    /// Raises `geardyn.ConfigError` naming the file, the line, the key and,
    /// for a misspelt key, the closest allowed one.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Config> {
        Config::lib(py, LibConfig::load(&path))
    }

    /// Parses a configuration from TOML text; with `path`, as if read from
    /// that file (errors name it, file names in it are relative to its folder).
    #[staticmethod]
    #[pyo3(signature = (text, path = None))]
    fn from_toml(py: Python<'_>, text: &str, path: Option<PathBuf>) -> PyResult<Config> {
        Config::lib(
            py,
            match path {
                Some(p) => LibConfig::from_toml_str_at(text, p),
                None => LibConfig::from_toml_str(text),
            },
        )
    }

    /// Makes a configuration from a dict of its sections (the form of
    /// `to_dict`), checked by the same schema as a file; with `path`, file
    /// names in it are relative to that file's folder.
    #[staticmethod]
    #[pyo3(signature = (d, path = None))]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>, path: Option<PathBuf>) -> PyResult<Config> {
        let Ok(d) = d.cast::<PyDict>() else {
            return Err(PyTypeError::new_err(format!(
                "Config.from_dict needs a dict, not a {}",
                d.get_type().name()?
            )));
        };
        let value = to_value(d.as_any(), "")?;
        let text = toml::to_string(&value).map_err(|e| not_toml(py, e))?;
        let parsed = match path {
            Some(p) => LibConfig::from_toml_str_at(&text, p),
            None => LibConfig::from_toml_str(&text),
        };
        Config::lib(py, parsed.map_err(without_text_position))
    }

    /// The configuration as a dict of sections, every key with a default
    /// written out; `Config.from_dict` of it gives an equal configuration.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = Value::try_from(&self.inner).map_err(|e| not_toml(py, e))?;
        from_value(py, &v)
    }

    /// The configuration as TOML text, every key with a default written out.
    fn to_toml(&self, py: Python<'_>) -> PyResult<String> {
        self.inner.to_toml().map_err(|e| to_py(py, &e))
    }

    /// A copy with the dotted keys of `values` set, e.g.
    /// `{"operating.pinion_speed_rad_s": 900.0, "integrator.dt_s": 1e-7}`.
    /// Keys need not be in the file yet; an unknown key raises
    /// `geardyn.ConfigError` with the closest allowed one. Values are
    /// checked when the configuration is used (or by `validate`).
    fn with_values(&self, py: Python<'_>, values: &Bound<'_, PyAny>) -> PyResult<Config> {
        let items = if let Ok(d) = values.cast::<PyDict>() {
            d.items().into_any()
        } else if values.hasattr("items")? {
            values.call_method0("items")?
        } else {
            return Err(PyTypeError::new_err(
                "with_values needs a mapping of dotted keys to values",
            ));
        };
        let mut inner = self.inner.clone();
        for item in items.try_iter()? {
            let (key, value): (String, Bound<'_, PyAny>) = item?.extract()?;
            let v = to_value(&value, &key)?;
            inner.set_key(&key, v).map_err(|e| to_py(py, &e))?;
        }
        Ok(Config { inner })
    }

    /// The value at the dotted `key` (e.g. `"pinion.teeth"`), defaults
    /// included; `default` if the key is not set (`KeyError` without one).
    #[pyo3(signature = (key, *args))]
    fn get<'py>(
        &self,
        py: Python<'py>,
        key: &str,
        args: &Bound<'py, PyTuple>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match self.inner.get_key(key) {
            Some(v) => from_value(py, &v),
            None if !args.is_empty() => args.get_item(0),
            None => Err(PyKeyError::new_err(key.to_string())),
        }
    }

    /// Checks every value as a run would: the pair and its mesh stiffness,
    /// and, when the file has a dynamic section, the model, the integration
    /// settings and the initial condition. Raises `geardyn.ConfigError`.
    fn validate(&self, py: Python<'_>) -> PyResult<()> {
        let c = self.inner.clone();
        py.detach(move || -> geardyn::Result<()> {
            let pair = c.pair()?;
            c.mesh_stiffness(&pair)?;
            if c.operating.is_some()
                || c.mesh.is_some()
                || c.supports.is_some()
                || c.integrator.is_some()
            {
                c.simulation()?;
            }
            Ok(())
        })
        .map_err(|e| to_py(py, &e))
    }

    /// The file the configuration was read from, if any.
    #[getter]
    fn path(&self) -> Option<String> {
        self.inner.path().map(|p| p.display().to_string())
    }

    fn __repr__(&self) -> String {
        match self.inner.path() {
            Some(p) => format!("geardyn.Config.load({:?})", p.display().to_string()),
            None => "geardyn.Config(<from text or dict>)".to_string(),
        }
    }

    /// Pickled as its TOML text and path.
    fn __reduce__<'py>(slf: &Bound<'py, Self>, py: Python<'py>) -> PyResult<Reduced<'py>> {
        let this = slf.get();
        let text = this.inner.to_toml().map_err(|e| to_py(py, &e))?;
        let restore = slf.get_type().getattr("from_toml")?;
        Ok((restore, (text, this.path())))
    }
}

/// The error of a value that cannot be written as TOML.
fn not_toml(py: Python<'_>, e: impl std::fmt::Display) -> PyErr {
    to_py(
        py,
        &Error::Schema {
            line: None,
            key: None,
            suggestion: None,
            message: format!("cannot be written as TOML: {e}"),
        },
    )
}
