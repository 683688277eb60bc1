"""Shared fixtures of the geardyn Python tests."""

from __future__ import annotations

import os
import pathlib
import shutil

import pytest

import geardyn

#: The repository's root (crates/geardyn-py/tests/../../..).
ROOT = pathlib.Path(__file__).resolve().parents[3]
SIM1 = ROOT / "examples" / "paper" / "sim1.toml"


def cli_binary():
    """The geardyn CLI to compare with: $GEARDYN_CLI, else the release build
    of this checkout (target/release/geardyn), else one on PATH; None if none."""
    env = os.environ.get("GEARDYN_CLI")
    if env:
        return env
    built = ROOT / "target" / "release" / "geardyn"
    if built.exists():
        return str(built)
    return shutil.which("geardyn")


@pytest.fixture(scope="session")
def sim1() -> geardyn.Config:
    """The paper's simulation 1."""
    return geardyn.Config.load(SIM1)


@pytest.fixture(scope="session")
def short(sim1: geardyn.Config) -> geardyn.Config:
    """Simulation 1 for 10 ms at dt = 1e-7 s, a sample every 1e-5 s: 100,000 steps."""
    return sim1.with_values({"integrator.dt_s": 1e-7, "integrator.duration_s": 0.01})
