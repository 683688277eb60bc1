//! HDF5 result files ([`geardyn_h5`]): the writer of `Response.save("x.h5")`
//! and `Table.save("x.h5")`.

use crate::errors::to_py;
use geardyn_h5::{encode, write_bytes, Column, Table};
use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The values of one column, as the Python layer passes them.
enum Values<'py> {
    F64(PyReadonlyArray1<'py, f64>),
    I64(PyReadonlyArray1<'py, i64>),
    Text(Vec<String>),
}

/// Writes the HDF5 file `path` (replacing it, atomically): one dataset per
/// column of `columns` ((name, values) pairs, values a float64 or int64
/// numpy array or a list of str, all of one length) with a `units`
/// attribute, the column `scale` as the dimension scale of the others, and
/// the string attributes `attributes` on the root group. A file that cannot
/// be written raises `OSError`; a bad table `ValueError`.
#[pyfunction]
#[pyo3(signature = (path, columns, scale, attributes))]
pub fn save_hdf5(
    py: Python<'_>,
    path: std::path::PathBuf,
    columns: Vec<(String, Bound<'_, PyAny>)>,
    scale: Option<String>,
    attributes: Vec<(String, String)>,
) -> PyResult<()> {
    let mut values = Vec::with_capacity(columns.len());
    for (name, v) in &columns {
        let v = if let Ok(a) = v.extract::<PyReadonlyArray1<'_, f64>>() {
            Values::F64(a)
        } else if let Ok(a) = v.extract::<PyReadonlyArray1<'_, i64>>() {
            Values::I64(a)
        } else if let Ok(s) = v.extract::<Vec<String>>() {
            Values::Text(s)
        } else {
            return Err(PyValueError::new_err(format!(
                "column {name:?}: neither a 1-D float64 or int64 array nor a list of str"
            )));
        };
        values.push(v);
    }
    let mut table = Table {
        scale: scale.as_deref(),
        attributes: attributes
            .iter()
            .map(|(n, t)| (n.as_str(), t.as_str()))
            .collect(),
        ..Table::default()
    };
    for ((name, _), v) in columns.iter().zip(&values) {
        let column = match v {
            Values::F64(a) => Column::F64(a.as_slice()?),
            Values::I64(a) => Column::I64(a.as_slice()?),
            Values::Text(s) => Column::Text(s),
        };
        table.columns.push((name.as_str(), column));
    }
    let bytes = encode(&table)
        .map_err(|reason| PyValueError::new_err(format!("{}: {reason}", path.display())))?;
    py.detach(|| write_bytes(&path, &bytes))
        .map_err(|e| to_py(py, &e))
}
