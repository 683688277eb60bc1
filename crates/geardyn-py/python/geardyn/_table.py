"""Result tables: named columns of equal length, as numpy arrays."""

from __future__ import annotations

import os
from typing import Any, Dict, Iterable, Mapping, Optional, Tuple, Union

import numpy as np

__all__ = ["Table", "DoeTable", "save_arrays"]

PathLike = Union[str, "os.PathLike[str]"]


def _suffix(path: PathLike) -> str:
    return os.path.splitext(os.fspath(path))[1].lower()


def _save_npz(path: PathLike, arrays: Mapping[str, np.ndarray]) -> None:
    # (Called through Any: numpy's stubs read the names as its own keyword arguments.)
    savez: Any = np.savez
    savez(path, **{k: np.asarray(v) for k, v in arrays.items()})


def _save_hdf5(path: PathLike, arrays: Mapping[str, np.ndarray]) -> None:
    raise ValueError("HDF5 support is not built")


#: Writers by file suffix; ``.h5`` and ``.hdf5`` have their place here.
_WRITERS = {
    ".npz": _save_npz,
    ".h5": _save_hdf5,
    ".hdf5": _save_hdf5,
}


def save_arrays(path: PathLike, arrays: Mapping[str, np.ndarray], extra: Iterable[str] = ()) -> None:
    """Writes named arrays to ``path`` in the format its suffix names
    (``.npz``: one array per name, as ``numpy.savez`` writes; ``.h5``:
    HDF5), or the suffixes in ``extra`` that the caller handles itself."""
    writer = _WRITERS.get(_suffix(path))
    if writer is None:
        allowed = ", ".join(sorted(set(_WRITERS) | set(extra)))
        raise ValueError(f"{os.fspath(path)}: unknown file type (allowed suffixes: {allowed})")
    writer(path, arrays)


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
        header line and one line per row), or ``.h5``."""
        if _suffix(path) == ".csv":
            cols = list(self.items())
            with open(path, "w", encoding="utf-8") as f:
                f.write(",".join(k for k, _ in cols) + "\n")
                for i in range(self.n_rows):
                    f.write(",".join(_csv_cell(v[i]) for _, v in cols) + "\n")
            return
        save_arrays(path, {k: v for k, v in self.items()}, extra=[".csv"])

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
