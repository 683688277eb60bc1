"""geardyn: nonlinear vibration of spur gear pairs on flexible shafts and
supports, from Python.

The 6-degree-of-freedom model of *Influence of shaft flexibilities and
unbalance moment on a spur gear pair* (x, y and rotation of pinion and gear;
time-varying mesh stiffness by the potential energy method, backlash, a
centre distance and pressure angle that move with the shaft deflections,
unbalance, gravity, torques, static transmission error), integrated by
Newmark's method: the Rust library of the ``geardyn`` CLI, over the same
TOML configuration files, with results as numpy arrays. Everything is in SI
units, with units in the names (``dte_m``, ``mesh_force_n``,
``pinion_speed_rad_s``).

>>> import geardyn
>>> cfg = geardyn.Config.load("examples/paper/sim1.toml").with_values(
...     {"integrator.dt_s": 1e-7, "integrator.duration_s": 0.01})
>>> r = geardyn.simulate(cfg)
>>> r["dte_m"].shape
(1001,)

The API: :class:`Config` (load, from_dict, to_dict, with_values),
:func:`stiffness`, :func:`simulate` -> :class:`Response` (channels
:data:`CHANNELS`, ``spectrum``, ``save``), :func:`sweep` and :func:`doe` ->
:class:`Table`, :func:`reproduce_paper` -> :class:`PaperResult`; errors
:class:`ConfigError` (a ``ValueError``, with the CLI's message) and
:class:`SimulationError` (time, step and state of a failed run). Runs
release the GIL; Ctrl-C raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import os
from typing import Union

from . import _native
from ._native import Config
from ._paper import PAPER_CHANNELS, PaperResult, paper_table_3, reproduce_paper
from ._response import CHANNELS, WINDOWS, Peak, Response, Spectrum, Stiffness, spectrum_of
from ._sweep import RESPONSES, doe, sweep
from ._table import DoeTable, Table
from .errors import AnalysisError, ConfigError, GeardynError, InternalError, SimulationError

__version__: str = _native.__version__

__all__ = [
    "Config",
    "simulate",
    "stiffness",
    "sweep",
    "doe",
    "reproduce_paper",
    "paper_table_3",
    "spectrum_of",
    "Response",
    "Spectrum",
    "Peak",
    "Stiffness",
    "Table",
    "DoeTable",
    "PaperResult",
    "CHANNELS",
    "PAPER_CHANNELS",
    "RESPONSES",
    "WINDOWS",
    "GeardynError",
    "ConfigError",
    "SimulationError",
    "AnalysisError",
    "InternalError",
    "__version__",
]


def _as_config(config: Union[Config, str, "os.PathLike[str]", dict]) -> Config:
    if isinstance(config, Config):
        return config
    if isinstance(config, dict):
        return Config.from_dict(config)
    return Config.load(os.fspath(config))


def simulate(config: Union[Config, str, "os.PathLike[str]", dict]) -> Response:
    """Integrates the configuration's model (a :class:`Config`, a TOML file's
    path, or a dict) as ``geardyn simulate`` does, into a :class:`Response`
    whose arrays equal those of the CLI's ``response.npz`` bit for bit.

    The GIL is released during the run. Raises :class:`ConfigError` for an
    input that cannot run, :class:`SimulationError` (with ``time_s``,
    ``step``, ``state`` and the samples before the failure as ``response``)
    for a run that fails, and ``KeyboardInterrupt`` on Ctrl-C (the run stops
    at its next output sample).
    """
    cfg = _as_config(config)
    d = _native.simulate(cfg)
    r = Response(
        d["channels"],
        d["stats"],
        d["derived"],
        d["natural_frequencies_rad_s"],
        d["sample_interval_s"],
        config=cfg,
    )
    err = d["error"]
    if err is not None:
        if isinstance(err, SimulationError):
            err.response = r
        raise err
    return r


def stiffness(config: Union[Config, str, "os.PathLike[str]", dict], samples_per_period: int = 500) -> Stiffness:
    """The mesh stiffness of the configuration's pair, as ``geardyn
    stiffness`` reports it: contact ratio, k_max, k_min and k_mean (N/m), and
    the curve over two mesh periods (``samples_per_period`` samples each) as
    arrays (:class:`Stiffness`)."""
    return Stiffness(_native.stiffness(_as_config(config), samples_per_period))


