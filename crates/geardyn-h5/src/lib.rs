//! geardyn's HDF5 result files, written by a pure-Rust encoder
//! ([`hdf5_writer`], no libhdf5), readable by h5py, MATLAB (`h5read`,
//! `h5readatt`) and the HDF5 tools (`h5dump`).
//!
//! A table of named columns of equal length becomes one 1-D dataset per
//! column, named as the column, in the file's root group:
//!
//! - every dataset has a `units` attribute, the unit its name ends in
//!   ([`units`]: `x_p_m` -> `m`, `vx_p_m_s` -> `m/s`, `k_mesh_n_per_m` ->
//!   `N/m`; `1` for a number without a unit such as `contact`);
//! - the scale column (the time `t_s` of a response) is an HDF5 dimension
//!   scale (`CLASS = "DIMENSION_SCALE"`, `NAME`, `REFERENCE_LIST`) attached to
//!   dimension 0 of every other dataset (`DIMENSION_LIST`), so that h5py's
//!   `f["dte_m"].dims[0][0]` is `f["t_s"]`;
//! - the file's root group carries string attributes given by the caller:
//!   [`write_response`] writes the configuration as `config_toml` (TOML text)
//!   and the run summary as `run_json` (the JSON text of `run.json`).
//!
//! String attributes are fixed-length, null-terminated (ASCII, or UTF-8 when
//! the text is not ASCII); h5py reads them as `bytes`
//! (`f.attrs["config_toml"].decode()`), MATLAB's `h5readatt` as `char`.
//!
//! Files are written atomically: to a temporary name in the same folder,
//! then renamed, so that a reader never sees a partial file.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("geardyn-h5-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("response.h5");
//! let t = [0.0, 1e-5, 2e-5];
//! let x = [0.0, 1e-6, 2e-6];
//! geardyn_h5::write_response(&path, &[("t_s", &t[..]), ("x_p_m", &x[..])], "[gears]\n", "{}")
//!     .unwrap();
//! assert!(std::fs::metadata(&path).unwrap().len() > 0);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::path::Path;

use geardyn::{Error, Result};
use hdf5_writer::{AttributeBuilder, DatasetBuilder, Hdf5Builder, WriteOptions};

/// One column of a table: its values, all of one type.
#[derive(Debug, Clone, Copy)]
pub enum Column<'a> {
    /// 64-bit floats (an HDF5 little-endian IEEE double, `H5T_IEEE_F64LE`).
    F64(&'a [f64]),
    /// 64-bit signed integers (`H5T_STD_I64LE`): case numbers, step counts.
    I64(&'a [i64]),
    /// Text, one string per row (a fixed-length string dataset as wide as the
    /// longest string): a sweep's error messages.
    Text(&'a [String]),
}

impl Column<'_> {
    /// The number of rows.
    pub fn len(&self) -> usize {
        match self {
            Column::F64(v) => v.len(),
            Column::I64(v) => v.len(),
            Column::Text(v) => v.len(),
        }
    }

    /// Whether the column has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A table to write: named columns of equal length, the column that is the
/// dimension scale of the others, and string attributes of the root group.
#[derive(Debug, Clone, Default)]
pub struct Table<'a> {
    /// The columns, by name, in file order; every name is a valid HDF5 link
    /// name (no `/`, not `.`).
    pub columns: Vec<(&'a str, Column<'a>)>,
    /// The name of the column attached to every other column as its dimension
    /// scale (`t_s` for a response), if any.
    pub scale: Option<&'a str>,
    /// String attributes of the root group, (name, text).
    pub attributes: Vec<(&'a str, &'a str)>,
}

/// The unit of a quantity from the suffix of its geardyn name
/// (`geardyn::integrate::Record::CHANNELS`, the result tables' columns):
/// `t_s` -> `s`, `x_p_m` -> `m`, `vx_p_m_s` -> `m/s`, `wphi_p_rad_s` ->
/// `rad/s`, `phi_p_rad` -> `rad`, `mesh_force_n` -> `N`, `k_mesh_n_per_m` ->
/// `N/m`, `torques_n_m` -> `N m`, `masses_kg` -> `kg`, `inertias_kg_m2` ->
/// `kg m^2`; `1` for a number without a unit (`contact`, a code;
/// `dynamic_factor`; `case`).
pub fn units(name: &str) -> &'static str {
    // Longest suffixes first: `_m_s` before `_s`, `_n_per_m` before `_m`.
    const SUFFIXES: [(&str, &str); 12] = [
        ("_n_per_m", "N/m"),
        ("_kg_m2", "kg m^2"),
        ("_rad_s", "rad/s"),
        ("_m_s", "m/s"),
        ("_n_m", "N m"),
        ("_rad", "rad"),
        ("_kg", "kg"),
        ("_hz", "Hz"),
        ("_pa", "Pa"),
        ("_m", "m"),
        ("_s", "s"),
        ("_n", "N"),
    ];
    SUFFIXES
        .iter()
        .find(|(suffix, _)| name.len() > suffix.len() && name.ends_with(suffix))
        .map_or("1", |&(_, unit)| unit)
}

/// Writes a response as [`write_table`] does, with `t_s` as the dimension
/// scale of the other channels and the root attributes `config_toml` (the
/// configuration's TOML text) and `run_json` (the JSON text of the CLI's
/// `run.json`).
///
/// `channels` are (name, values) pairs, typically
/// `geardyn::integrate::Record::CHANNELS` with one array each; a response
/// without a `t_s` channel is written without a dimension scale.
pub fn write_response(
    path: impl AsRef<Path>,
    channels: &[(&str, &[f64])],
    config_toml: &str,
    run_json: &str,
) -> Result<()> {
    let has_time = channels.iter().any(|(n, _)| *n == "t_s");
    write_table(
        path,
        &Table {
            columns: channels.iter().map(|&(n, v)| (n, Column::F64(v))).collect(),
            scale: has_time.then_some("t_s"),
            attributes: vec![("config_toml", config_toml), ("run_json", run_json)],
        },
    )
}

/// Writes `table` to the HDF5 file `path` (replacing it), atomically: the
/// file is written under a temporary name in the same folder and renamed.
///
/// Errors: [`Error::Io`] naming `path` when the columns differ in length,
/// a name is empty, repeated or not a valid link name, the scale names no
/// column, an attribute holds a NUL byte, or the file cannot be written.
pub fn write_table(path: impl AsRef<Path>, table: &Table<'_>) -> Result<()> {
    let path = path.as_ref();
    let bytes = encode(table).map_err(|reason| Error::Io {
        path: path.display().to_string(),
        reason,
    })?;
    write_bytes(path, &bytes)
}

/// The bytes of the HDF5 file of `table`, or why there are none (the
/// reasons of [`write_table`]'s errors, without the path).
pub fn encode(table: &Table<'_>) -> std::result::Result<Vec<u8>, String> {
    let rows = table.columns.first().map_or(0, |(_, c)| c.len());
    for (i, (name, column)) in table.columns.iter().enumerate() {
        if name.is_empty() || *name == "." || name.contains('/') || name.contains('\0') {
            return Err(format!(
                "column {name:?}: not a valid HDF5 dataset name (empty, \".\", or holding '/' or NUL)"
            ));
        }
        if table.columns[..i].iter().any(|(n, _)| n == name) {
            return Err(format!("column {name:?} appears twice"));
        }
        if column.len() != rows {
            return Err(format!(
                "column {name:?} has {} rows, column {:?} {rows}: all columns need the same length",
                column.len(),
                table.columns[0].0
            ));
        }
    }
    if let Some(scale) = table.scale {
        if !table.columns.iter().any(|(n, _)| *n == scale) {
            return Err(format!("dimension scale {scale:?}: no such column"));
        }
    }
    for (name, text) in &table.attributes {
        if text.contains('\0') {
            return Err(format!("attribute {name:?}: text holds a NUL byte"));
        }
    }
    let others: Vec<&str> = table
        .columns
        .iter()
        .map(|(n, _)| *n)
        .filter(|n| Some(*n) != table.scale)
        .collect();

    let hdf5 = |e: hdf5_writer::Error| format!("cannot encode the HDF5 file: {e}");
    let shape = vec![rows as u64];
    let mut builder = Hdf5Builder::new();
    for &(name, column) in &table.columns {
        let mut ds = match column {
            Column::F64(v) => DatasetBuilder::typed_data(name, shape.clone(), v),
            Column::I64(v) => DatasetBuilder::typed_data(name, shape.clone(), v),
            // Fixed-length strings as wide as the longest (at least one byte).
            Column::Text(v) => DatasetBuilder::fixed_string_data(name, shape.clone(), v),
        }
        .map_err(hdf5)?;
        if !matches!(column, Column::Text(_)) {
            ds = ds.attribute(AttributeBuilder::fixed_string("units", units(name)));
        }
        if Some(name) == table.scale {
            ds = ds
                .attribute(AttributeBuilder::fixed_string("CLASS", "DIMENSION_SCALE"))
                .attribute(AttributeBuilder::fixed_string("NAME", name));
            if !others.is_empty() {
                ds = ds.attribute(AttributeBuilder::object_reference_list(
                    "REFERENCE_LIST",
                    others.iter().map(|n| (n.to_string(), 0)).collect(),
                ));
            }
        } else if let Some(scale) = table.scale {
            ds = ds.attribute(AttributeBuilder::vlen_object_references(
                "DIMENSION_LIST",
                vec![vec![scale.to_string()]],
            ));
        }
        builder = builder.dataset(ds);
    }
    for &(name, text) in &table.attributes {
        builder = builder.attribute(AttributeBuilder::fixed_string(name, text));
    }
    builder
        .into_plan()
        .and_then(|plan| plan.encode(WriteOptions::default()))
        .map_err(hdf5)
}

/// Writes `bytes` (a file's, such as [`encode`] returns) to `path`,
/// replacing it, atomically: under a temporary name in the same folder, then
/// renamed. Errors: [`Error::Io`].
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let name = path
        .file_name()
        .ok_or_else(|| Error::Io {
            path: path.display().to_string(),
            reason: "not a file name".into(),
        })?
        .to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = std::fs::File::create(&tmp)
        .and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_all()
        })
        .map_err(|e| Error::io(&tmp, &e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, &e)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
