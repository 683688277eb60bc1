"""Result tables: named columns of equal length, as numpy arrays."""

from __future__ import annotations

import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple, Union

import numpy as np

__all__ = ["Table", "DoeTable", "save_arrays"]

PathLike = Union[str, "os.PathLike[str]"]


def _suffix(path: PathLike) -> str:
    return os.path.splitext(os.fspath(path))[1].lower()


def _save_npz(path: PathLike, arrays: Mapping[str, np.ndarray]) -> None:
    # (Called through Any: numpy's stubs read the names as its own keyword arguments.)
    savez: Any = np.savez
    savez(path, **{k: np.asarray(v) for k, v in arrays.items()})


def _save_hdf5(
    path: PathLike,
    arrays: Mapping[str, np.ndarray],
    scale: Optional[str] = None,
    attributes: Optional[Mapping[str, str]] = None,
) -> None:
    """Writes ``arrays`` as an HDF5 file (by the package's pure-Rust writer):
    one dataset per array with a ``units`` attribute (from the name's
    suffix: ``x_p_m`` -> ``m``, ``k_mesh_n_per_m`` -> ``N/m``, ``1`` for a
    number without one), the array ``scale`` as the dimension scale of the
    others, and ``attributes`` as string attributes of the root group.
    Float arrays are written as float64, integer and boolean ones as int64,
    string ones as fixed-length strings."""
    from . import _native

    columns: List[Tuple[str, Any]] = []
    for name, v in arrays.items():
        a = np.asarray(v)
        if a.ndim != 1:
            raise ValueError(f"{name!r}: HDF5 columns are 1-D, this one has shape {a.shape}")
        if a.dtype.kind == "f":
            columns.append((name, np.ascontiguousarray(a, dtype=np.float64)))
        elif a.dtype.kind in "iub":
            columns.append((name, np.ascontiguousarray(a, dtype=np.int64)))
        elif a.dtype.kind in "US":
            columns.append((name, [x.decode() if isinstance(x, bytes) else str(x) for x in a.tolist()]))
        else:
            raise ValueError(f"{name!r}: cannot write arrays of dtype {a.dtype} to HDF5")
    if scale is not None and scale not in arrays:
        scale = None
    _native.save_hdf5(os.fspath(path), columns, scale, list((attributes or {}).items()))


#: Writers by file suffix.
_WRITERS = {
    ".npz": _save_npz,
    ".h5": _save_hdf5,
    ".hdf5": _save_hdf5,
}


def save_arrays(
    path: PathLike,
    arrays: Mapping[str, np.ndarray],
    extra: Iterable[str] = (),
    scale: Optional[str] = None,
    attributes: Optional[Mapping[str, str]] = None,
) -> None:
    """Writes named arrays to ``path`` in the format its suffix names
    (``.npz``: one array per name, as ``numpy.savez`` writes; ``.h5`` or
    ``.hdf5``: HDF5, with ``scale`` the dimension scale and ``attributes``
    the root group's string attributes), or the suffixes in ``extra`` that
    the caller handles itself."""
    suffix = _suffix(path)
    if suffix not in _WRITERS:
        allowed = ", ".join(sorted(set(_WRITERS) | set(extra)))
        raise ValueError(f"{os.fspath(path)}: unknown file type (allowed suffixes: {allowed})")
    if suffix == ".npz":
        _save_npz(path, arrays)
    else:
        _save_hdf5(path, arrays, scale, attributes)


class Table(Dict[str, np.ndarray]):
    """A results table: a dict of column name -> numpy array, one row per
    case, units in the column names (SI: ``amp_y_p_m`` in metres,
    ``freq_y_p_rad_s`` in rad/s). Failed cases have NaN responses and their
    message in the ``error`` column (empty for a case that ran)."""

    @property
    def columns(self) -> Tuple[str, ...]:
        """The column names, in order."""
        return tuple(self.keys())

    @property
    def n_rows(self) -> int:
        """The number of rows."""
        return len(next(iter(self.values()))) if self else 0

    def row(self, i: int) -> Dict[str, Any]:
        """Row ``i`` as a dict of column -> value."""
        return {k: v[i].item() if hasattr(v[i], "item") else v[i] for k, v in self.items()}

    def to_pandas(self) -> Any:
        """The table as a ``pandas.DataFrame`` (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Table.to_pandas needs pandas: pip install pandas") from e
        return pd.DataFrame({k: v for k, v in self.items()})

    def save(self, path: PathLike) -> None:
        """Writes the table: ``.npz`` (one array per column), ``.csv`` (a
        header line and one line per row), or ``.h5`` (HDF5: one dataset per
        column with a ``units`` attribute, the ``case`` column the dimension
        scale of the others)."""
        if _suffix(path) == ".csv":
            cols = list(self.items())
            with open(path, "w", encoding="utf-8") as f:
                f.write(",".join(k for k, _ in cols) + "\n")
                for i in range(self.n_rows):
                    f.write(",".join(_csv_cell(v[i]) for _, v in cols) + "\n")
            return
        save_arrays(path, {k: v for k, v in self.items()}, extra=[".csv"], scale="case")

    def __repr__(self) -> str:
        return f"<geardyn.Table {self.n_rows} rows: {', '.join(self.columns)}>"


def _csv_cell(x: Any) -> str:
    if isinstance(x, (float, np.floating)):
        return repr(float(x))
    s = str(x)
    if any(c in s for c in ',"\n'):
        s = '"' + s.replace('"', '""') + '"'
    return s


class DoeTable(Table):
    """The table of a design of experiments (:func:`geardyn.doe`), with the
    effects of its factors on each response.

    ``effects`` maps each response column (``amp_y_p_m``, ...) to, for a
    design whose factors all have two levels, ``{"main": {factor: effect},
    "interactions": {(factor_a, factor_b): effect}}`` (effect: the mean
    response at the high level minus that at the low level, in the
    response's unit; an interaction is half the change of one factor's
    effect between the levels of the other), and otherwise ``{"level_means":
    {factor: [mean at each level]}}``. ``None`` when a case failed.
    """

    effects: Optional[Dict[str, Dict[str, Any]]]

    def __init__(self, columns: Mapping[str, np.ndarray], effects: Optional[Dict[str, Dict[str, Any]]]):
        super().__init__(columns)
        self.effects = effects

    def __reduce__(self) -> Tuple[Any, ...]:
        return (DoeTable, (dict(self), self.effects))
