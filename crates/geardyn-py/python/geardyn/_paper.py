"""The founding paper's Table 3, reproduced (``geardyn reproduce paper``)."""

from __future__ import annotations

import os
from typing import Any, Dict, Iterable, Optional

import numpy as np

from . import _native
from ._response import Spectrum
from ._table import Table

__all__ = ["reproduce_paper", "PaperResult", "paper_table_3", "PAPER_CHANNELS", "DEFAULT_TOLERANCE_M", "FAST_DT_S"]

#: Table 3's channels in its column order: the pinion's y and x, the gear's y and x.
PAPER_CHANNELS = tuple(_native.PAPER_CHANNELS)

#: Local error tolerance (m) of the adaptive steps of the default reproduction
#: (the CLI's default; docs/validation/paper.md).
DEFAULT_TOLERANCE_M = 6e-12

#: The fixed step (s) of the fast mode (the CLI's ``--fast``).
FAST_DT_S = 1e-7

#: Table 2's factors: pinion unbalance (kg m), gear unbalance (kg m), support stiffness (N/m).
TABLE_2_FACTORS = {
    "pinion unbalance": [0.0, 1e-4],
    "gear unbalance": [0.0, 1e-4],
    "support stiffness": [1e8, 5e7],
}


def paper_table_3() -> Table:
    """The paper's Table 3 in SI units: per simulation 1 to 8, the amplitude
    (m) and frequency (rad/s) of the highest DFT peak of y_p, x_p, y_g, x_g."""
    t = np.array(_native.PAPER_TABLE_3, dtype=np.float64)
    cols: Dict[str, np.ndarray] = {"sim": np.arange(1, 9, dtype=np.int64)}
    for c, ch in enumerate(PAPER_CHANNELS):
        cols[f"amp_{ch}_m"] = t[:, c] * 1e-6
    for c, ch in enumerate(PAPER_CHANNELS):
        cols[f"freq_{ch}_rad_s"] = t[:, 4 + c]
    return Table(cols)


class PaperResult:
    """The reproduction of the paper's Table 3.

    Attributes:
        table: geardyn's Table 3 (:class:`geardyn.Table`): ``sim``; per
            channel the highest peak's amplitude ``amp_{ch}_m`` (m), bin
            frequency ``freq_{ch}_rad_s`` and interpolated frequency
            ``interp_freq_{ch}_rad_s`` (rad/s), the amplitude in the bin
            nearest the paper's peak ``paper_bin_amp_{ch}_m`` (m) and that
            bin's frequency ``paper_bin_freq_{ch}_rad_s``; the mesh frequency
            (rad/s) and the run statistics.
        paper: the paper's Table 3 (:func:`paper_table_3`), the same column names.
        natural_frequencies_rad_s: (8, 6) linear natural frequencies (rad/s) per simulation.
        rotation_frequencies_rad_s: (8, 2) rotation speeds |Omega| of pinion and gear (rad/s).
        spectra: for the simulations kept (default 4, the paper's Figure 2),
            ``{sim: {channel: Spectrum}}``.
        effects: main effects and interactions of Table 2's factors on each
            amplitude, geardyn's and the paper's:
            ``{"geardyn" | "paper": {amp column: {"main": {...}, "interactions": {...}}}}`` (m).
        options: the settings of the run.
    """

    def __init__(self, cases: Iterable[Dict[str, Any]], options: Dict[str, Any]) -> None:
        cases = list(cases)
        cols: Dict[str, np.ndarray] = {"sim": np.array([c["sim"] for c in cases], dtype=np.int64)}
        pairs = (
            ("amp", "m", "amplitude_m"),
            ("freq", "rad_s", "frequency_rad_s"),
            ("interp_freq", "rad_s", "interpolated_frequency_rad_s"),
            ("paper_bin_amp", "m", "paper_bin_amplitude_m"),
            ("paper_bin_freq", "rad_s", "paper_bin_frequency_rad_s"),
        )
        for kind, unit, key in pairs:
            for k, ch in enumerate(PAPER_CHANNELS):
                cols[f"{kind}_{ch}_{unit}"] = np.array([c[key][k] for c in cases], dtype=np.float64)
        cols["mesh_frequency_rad_s"] = np.array([c["mesh_frequency_rad_s"] for c in cases])
        for key in ("steps", "rejected_steps", "kernel_steps", "newton_iterations", "contact_losses"):
            cols[key] = np.array([c[key] for c in cases], dtype=np.int64)
        cols["wall_time_s"] = np.array([c["wall_time_s"] for c in cases])
        self.table = Table(cols)
        self.paper = paper_table_3()
        self.natural_frequencies_rad_s = np.array([c["natural_frequencies_rad_s"] for c in cases])
        self.rotation_frequencies_rad_s = np.array([c["rotation_frequencies_rad_s"] for c in cases])
        self.spectra: Dict[int, Dict[str, Spectrum]] = {}
        for c in cases:
            if c["spectra"] is not None:
                self.spectra[c["sim"]] = {
                    ch: Spectrum(f, a, res, channel=ch, window=options["window"])
                    for ch, (f, a, res) in zip(PAPER_CHANNELS, c["spectra"])
                }
        self.options = options
        levels = list(TABLE_2_FACTORS.values())
        names = list(TABLE_2_FACTORS)
        self.effects: Dict[str, Dict[str, Any]] = {}
        for who, table in (("geardyn", self.table), ("paper", self.paper)):
            per: Dict[str, Any] = {}
            for ch in PAPER_CHANNELS:
                col = f"amp_{ch}_m"
                e = _native.effects(levels, list(map(float, table[col])))
                per[col] = {
                    "main": dict(zip(names, e["main"])),
                    "interactions": {(names[i], names[j]): v for i, j, v in e["interactions"]},
                }
            self.effects[who] = per

    def markdown(self) -> str:
        """Table 3 as Markdown: each cell geardyn's value, then the paper's
        in parentheses (amplitudes in um, frequencies in rad/s), as the
        first table of the CLI's ``table3.md``."""
        head = [f"amp {ch} um (paper)" for ch in PAPER_CHANNELS] + [f"freq {ch} rad/s (paper)" for ch in PAPER_CHANNELS]
        lines = ["| sim | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
        for i, sim in enumerate(self.table["sim"]):
            j = int(sim) - 1
            cells = [
                f"{self.table[f'amp_{ch}_m'][i] * 1e6:.3f} ({self.paper[f'amp_{ch}_m'][j] * 1e6:.3f})" for ch in PAPER_CHANNELS
            ] + [f"{self.table[f'freq_{ch}_rad_s'][i]:.1f} ({self.paper[f'freq_{ch}_rad_s'][j]:g})" for ch in PAPER_CHANNELS]
            lines.append(f"| {sim} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def __repr__(self) -> str:
        how = "adaptive" if self.options["adaptive_tolerance_m"] is not None else f"dt = {self.options['dt_s']:g} s"
        return f"<geardyn.PaperResult: Table 3, {self.options['law']} mesh law, {how}>"


def reproduce_paper(
    *,
    law: str = "paper",
    fast: bool = False,
    dt_s: Optional[float] = None,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
    window_s: float = 0.125,
    skip_s: float = 0.0,
    window: str = "rectangular",
    initial: str = "static",
    threads: Optional[int] = None,
    keep_spectra: Iterable[int] = (4,),
) -> PaperResult:
    """Runs the paper's eight simulations (Table 2) and takes the highest DFT
    peak of each translation (Table 3), as ``geardyn reproduce paper`` does.

    Args:
        law: the mesh-law form, ``"paper"`` (as the paper writes it) or ``"exact"``.
        fast: fixed steps of 1e-7 s (a few seconds; amplitudes within about
            1e-4 um of the default's).
        dt_s: fixed steps of this size (s), e.g. the paper's 1e-9; default:
            adaptive steps with event location (the same table as dt = 1e-9 s).
        tolerance_m: local error tolerance of the adaptive steps (m).
        window_s: DFT window length (s); 0.125 gives the paper's 8 Hz bins.
        skip_s: start-up time skipped before the window (s).
        window: ``"rectangular"`` (the paper's DFT), ``"hann"`` or ``"flat_top"``.
        initial: ``"static"`` (the static equilibrium under the mean load) or ``"zero"``.
        threads: threads (default: one per core); the results do not depend on it.
        keep_spectra: the simulations whose spectra to keep (Figure 2 is simulation 4's).

    Ctrl-C raises ``KeyboardInterrupt`` at once; the simulations under way end by themselves.
    """
    if threads is not None and threads < 1:
        raise ValueError(f"threads = {threads}: must be at least 1")
    dt = dt_s if dt_s is not None else (FAST_DT_S if fast else 1e-9)
    adaptive = tolerance_m if dt_s is None and not fast else None
    keep = sorted({int(s) for s in keep_spectra})
    cases = _native.reproduce_paper(law, dt, adaptive, window_s, skip_s, window, initial, threads or 0, keep)
    options = {
        "law": law,
        "dt_s": None if adaptive is not None else dt,
        "adaptive_tolerance_m": adaptive,
        "window_s": window_s,
        "skip_s": skip_s,
        "window": window,
        "initial": initial,
        "threads": threads or os.cpu_count(),
    }
    return PaperResult(cases, options)
