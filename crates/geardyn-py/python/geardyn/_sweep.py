"""Parameter sweeps and designs of experiments over configuration keys, on
local threads or any ``concurrent.futures.Executor``."""

from __future__ import annotations

import concurrent.futures as cf
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import Config
from ._table import DoeTable, Table

__all__ = ["sweep", "doe", "RESPONSES"]

Keys = Union[str, Tuple[str, ...]]
#: Values of a parameter: a sequence of numbers or a 1-D numpy array.
Values = Union[Sequence[float], np.ndarray]

#: The responses of every case, per translation channel of the paper's Table 3
#: (``y_p``, ``x_p``, ``y_g``, ``x_g``): the highest peak of its amplitude
#: spectrum (m) and its frequency (rad/s, the bin's and interpolated); then
#: over the window: the RMS of the dynamic transmission error about its mean
#: (m), half its peak-to-peak (m), the largest mesh force (N), the dynamic
#: factor (largest mesh force over the nominal T_p / r_bp, -) and the share of
#: samples with the teeth separated (-).
RESPONSES: Tuple[str, ...] = tuple(
    [f"{kind}_{ch}_{unit}" for ch in _native.PAPER_CHANNELS for kind, unit in (("amp", "m"), ("freq", "rad_s"), ("interp_freq", "rad_s"))]
    + ["dte_rms_m", "dte_amplitude_m", "max_mesh_force_n", "dynamic_factor", "contact_loss_fraction"]
)

#: Run statistics of every case.
_STATS = ("steps", "kernel_steps", "newton_iterations", "contact_losses", "wall_time_s")


def _parameters(parameters: Mapping[Keys, Values], what: str) -> List[Tuple[str, Tuple[str, ...], np.ndarray]]:
    if not isinstance(parameters, Mapping) or not parameters:
        raise ValueError(f"{what}: give a non-empty mapping of dotted key -> values")
    out = []
    for k, v in parameters.items():
        keys = (k,) if isinstance(k, str) else tuple(k)
        if not keys or not all(isinstance(x, str) for x in keys):
            raise ValueError(f"{what}: {k!r} is neither a dotted key nor a tuple of dotted keys")
        values = np.asarray(v, dtype=np.float64).ravel()
        if values.size == 0 or not np.all(np.isfinite(values)):
            raise ValueError(f"{what} {k!r}: needs at least one value, all finite")
        out.append((k if isinstance(k, str) else "+".join(keys), keys, values))
    return out


def _case_configs(config: Config, params: List[Tuple[str, Tuple[str, ...], np.ndarray]]) -> Tuple[List[List[int]], List[Config]]:
    levels = _native.full_factorial_levels([len(v) for _, _, v in params])
    configs = []
    for case in levels:
        values = {key: float(v[l]) for (_, keys, v), l in zip(params, case) for key in keys}
        c = config.with_values(values)
        c.validate()
        configs.append(c)
    return levels, configs


def _run_group(configs: List[Config], analysis: Dict[str, Any]) -> List[Dict[str, Any]]:
    """Runs one group of cases (a task of an executor)."""
    return _native.run_group(configs, **analysis)


def _run(
    configs: List[Config],
    analysis: Dict[str, Any],
    threads: Optional[int],
    executor: Optional[cf.Executor],
    chunk: Optional[int],
) -> List[Dict[str, Any]]:
    if threads is not None and executor is not None:
        raise ValueError("give threads or executor, not both")
    if threads is not None and threads < 1:
        raise ValueError(f"threads = {threads}: must be at least 1")
    own = None
    if executor is None:
        workers = threads or os.cpu_count() or 1
        own = executor = cf.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="geardyn")
    else:
        workers = getattr(executor, "_max_workers", None) or os.cpu_count() or 1
    n = len(configs)
    per = chunk if chunk is not None else _native.cases_per_batch(n, workers)
    if per < 1:
        raise ValueError(f"chunk = {chunk}: must be at least 1")
    groups = [list(range(i, min(i + per, n))) for i in range(0, n, per)]
    futures: List[cf.Future] = []
    try:
        futures = [executor.submit(_run_group, [configs[i] for i in g], analysis) for g in groups]
        results: List[Dict[str, Any]] = [{} for _ in range(n)]
        for g, f in zip(groups, futures):
            for i, r in zip(g, f.result()):
                results[i] = r
        return results
    except BaseException:
        # Ctrl-C or a failed task: the cases not started are dropped; those
        # under way end by themselves.
        for f in futures:
            f.cancel()
        raise
    finally:
        if own is not None:
            own.shutdown(wait=False, cancel_futures=True)


def _table(params, levels, results) -> Table:
    n = len(results)
    cols: Dict[str, np.ndarray] = {"case": np.arange(n, dtype=np.int64)}
    for (name, _, values), k in zip(params, range(len(params))):
        cols[name] = np.array([values[case[k]] for case in levels], dtype=np.float64)
    per_channel = {"amp": "amplitude_m", "freq": "frequency_rad_s", "interp_freq": "interpolated_frequency_rad_s"}
    for c, ch in enumerate(_native.PAPER_CHANNELS):
        for kind, key in per_channel.items():
            unit = "m" if kind == "amp" else "rad_s"
            cols[f"{kind}_{ch}_{unit}"] = np.array(
                [r[key][c] if "error" not in r else np.nan for r in results], dtype=np.float64
            )
    for key in ("dte_rms_m", "dte_amplitude_m", "max_mesh_force_n", "dynamic_factor", "contact_loss_fraction", "wall_time_s"):
        cols[key] = np.array([r.get(key, np.nan) for r in results], dtype=np.float64)
    for key in ("steps", "kernel_steps", "newton_iterations", "contact_losses"):
        cols[key] = np.array([r.get(key, -1) for r in results], dtype=np.int64)
    cols["error"] = np.array([str(r["error"]) if "error" in r else "" for r in results], dtype=str)
    return Table(cols)


def _analysis(window_s: float, skip_s: float, sample_interval_s: float, window: str) -> Dict[str, Any]:
    return {"window_s": window_s, "skip_s": skip_s, "sample_interval_s": sample_interval_s, "window": window}


def _as_config(config: Any) -> Config:
    if isinstance(config, Config):
        return config
    if isinstance(config, dict):
        return Config.from_dict(config)
    return Config.load(os.fspath(config))


def sweep(
    config: Union[Config, str, "os.PathLike[str]"],
    parameters: Mapping[Keys, Values],
    *,
    threads: Optional[int] = None,
    executor: Optional[cf.Executor] = None,
    window_s: float = 0.125,
    skip_s: float = 0.0,
    sample_interval_s: float = 1e-5,
    window: str = "rectangular",
    chunk: Optional[int] = None,
) -> Table:
    """Runs ``config`` for every combination of ``parameters`` (dotted key ->
    values; a tuple of keys sets them all to each value), the first
    parameter changing fastest, and takes each case's responses as ``geardyn
    sweep`` does (:data:`RESPONSES`): spectra of a ``window_s``-second window
    after ``skip_s`` seconds, sampled every ``sample_interval_s`` seconds (a
    multiple of the configuration's step), with the ``window`` function.

    Cases run on ``threads`` local threads (default: one per core), or as the
    tasks of ``executor``: any ``concurrent.futures.Executor`` (a process
    pool, a Dask ``client.get_executor()``, ...), ``chunk`` cases per task
    (default: up to four, stepped together as one batch, few enough to keep
    every worker busy). The results do not depend on either.

    Every case's configuration is checked before any runs
    (``geardyn.ConfigError``); a case whose run fails gets NaN responses and
    its message in the ``error`` column. Returns a :class:`geardyn.Table`:
    ``case``, one column per parameter, the responses (SI units) and the run
    statistics. Ctrl-C raises ``KeyboardInterrupt`` at once and drops the
    cases not started; those under way end by themselves.
    """
    cfg = _as_config(config)
    params = _parameters(parameters, "sweep parameters")
    levels, configs = _case_configs(cfg, params)
    results = _run(configs, _analysis(window_s, skip_s, sample_interval_s, window), threads, executor, chunk)
    return _table(params, levels, results)


def doe(
    config: Union[Config, str, "os.PathLike[str]"],
    factors: Mapping[Keys, Values],
    *,
    threads: Optional[int] = None,
    executor: Optional[cf.Executor] = None,
    window_s: float = 0.125,
    skip_s: float = 0.0,
    sample_interval_s: float = 1e-5,
    window: str = "rectangular",
    chunk: Optional[int] = None,
) -> DoeTable:
    """A full factorial design of experiments, as ``geardyn doe`` runs it:
    the cases of :func:`sweep` over ``factors`` (dotted key, or tuple of keys,
    -> levels), with the effects of the factors on every response
    (:attr:`geardyn.DoeTable.effects`: main effects and two-factor
    interactions when every factor has two levels, the mean response per
    level otherwise). The arguments are those of :func:`sweep`."""
    cfg = _as_config(config)
    params = _parameters(factors, "doe factors")
    levels, configs = _case_configs(cfg, params)
    results = _run(configs, _analysis(window_s, skip_s, sample_interval_s, window), threads, executor, chunk)
    table = DoeTable(_table(params, levels, results), None)
    if all("error" not in r for r in results):
        names = [name for name, _, _ in params]
        level_values = [list(map(float, v)) for _, _, v in params]
        effects: Dict[str, Dict[str, Any]] = {}
        for resp in RESPONSES:
            if not resp.startswith("amp_") and resp not in (
                "dte_rms_m",
                "dte_amplitude_m",
                "max_mesh_force_n",
                "dynamic_factor",
                "contact_loss_fraction",
            ):
                continue
            e = _native.effects(level_values, list(map(float, table[resp])))
            if "main" in e:
                effects[resp] = {
                    "main": dict(zip(names, e["main"])),
                    "interactions": {(names[i], names[j]): v for i, j, v in e["interactions"]},
                }
            else:
                effects[resp] = {"level_means": dict(zip(names, e["level_means"]))}
        table.effects = effects
    return table
