"""The examples in examples/python/ run: the scripts, and the notebook (with nbclient)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT

EXAMPLES = ROOT / "examples" / "python"


def run(*args, cwd):
    p = subprocess.run([sys.executable, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_table3_script(tmp_path):
    out = run(EXAMPLES / "table3.py", "--fast", "--csv", tmp_path / "t3.csv", cwd=tmp_path)
    assert "| 8 | " in out and "Main effects" in out
    lines = (tmp_path / "t3.csv").read_text().splitlines()
    assert lines[0].startswith("sim,amp_y_p_m,") and len(lines) == 9


def test_speed_sweep_script(tmp_path):
    out = run(EXAMPLES / "speed_sweep.py", "--count", "3", "--from", "500", "--to", "700", "--window", "0.01", "--out", tmp_path / "sw", cwd=tmp_path)
    assert "mesh resonances at" in out
    with np.load(tmp_path / "sw" / "sweep.npz") as z:
        np.testing.assert_array_equal(z["operating.pinion_speed_rad_s"], [500.0, 600.0, 700.0])
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    assert (tmp_path / "sw" / "sweep.png").stat().st_size > 10_000


def test_bench_script_runs(tmp_path):
    out = run(EXAMPLES / "bench_overhead.py", "--repeats", "1", cwd=tmp_path)
    assert "Python/Rust" in out and len(out.splitlines()) == 3


def test_notebook_executes(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("matplotlib")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(EXAMPLES / "paper.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    assert (tmp_path / "figure2.png").stat().st_size > 10_000
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "highest peaks (rad/s, um):" in text
