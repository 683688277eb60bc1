"""Runs from Python: channels, units, statistics, spectra, files, and the
results of the CLI bit for bit."""

from __future__ import annotations

import math
import subprocess
import threading
import time

import numpy as np
import pytest

import geardyn
from conftest import cli_binary


@pytest.fixture(scope="module")
def response(short):
    return geardyn.simulate(short)


def test_channels_and_shapes(response):
    assert geardyn.CHANNELS[0] == "t_s" and len(geardyn.CHANNELS) == 20
    assert response.channels == geardyn.CHANNELS
    # 100,000 steps of 1e-7 s, a sample every 100 steps and one at t = 0.
    assert response.stats["steps"] == 100_000
    assert response.n_samples == 1001 == response.stats["records"]
    for name in geardyn.CHANNELS:
        a = response[name]
        assert a.dtype == np.float64 and a.shape == (1001,), name
        assert np.all(np.isfinite(a)), name
    assert response.sample_interval_s == pytest.approx(1e-5, rel=1e-12)
    np.testing.assert_allclose(np.diff(response["t_s"]), 1e-5, rtol=1e-9)
    assert response["t_s"][-1] == pytest.approx(0.01, rel=1e-12)
    with pytest.raises(KeyError, match="no such channel"):
        response["dte"]


def test_units_of_the_channels(response, short):
    """Each channel in its SI unit: the paper's pair, 300 N m on a base radius of 49 mm."""
    rb = response.derived["base_radii_m"][0]
    assert rb == pytest.approx(0.0493, rel=1e-2)
    nominal = 300.0 / rb
    force = response["mesh_force_n"][200:]
    assert 0.5 * nominal < force.mean() < 1.5 * nominal
    # Micrometres of transmission error, drive-flank contact throughout.
    assert 1e-6 < np.abs(response["dte_m"]).max() < 1e-4
    assert set(np.unique(response["contact"])) == {1.0}
    s = geardyn.stiffness(short)
    k = response["k_mesh_n_per_m"]
    assert s.k_min_n_per_m * 0.99 < k.min() and k.max() < s.k_max_n_per_m * 1.01
    assert response["centre_distance_m"] == pytest.approx(0.190, rel=1e-3)
    assert response["pressure_angle_rad"] == pytest.approx(math.radians(20.0), rel=1e-2)
    # The half backlash (50 um at the nominal centre distance) moves with the centre distance.
    assert np.all((response["half_backlash_m"] > 30e-6) & (response["half_backlash_m"] < 100e-6))
    # Velocities are perturbations about the nominal rotation (628 rad/s): a few rad/s at most.
    assert 0 < np.abs(response["wphi_p_rad_s"]).max() < 0.01 * 628.32
    assert response.derived["mesh_frequency_rad_s"] == pytest.approx(628.32 * 21)


def test_statistics_and_natural_frequencies(response):
    st = response.stats
    assert st["kernel_steps"] == st["steps"] == 100_000
    assert st["newton_iterations"] >= st["steps"] and st["wall_time_s"] > 0
    w = response.natural_frequencies_rad_s
    assert w.shape == (6,)
    # One rigid-body rotation (near zero), five modes between 1e3 and 1e5 rad/s.
    assert abs(w[0]) < 1.0
    assert np.all((w[1:] > 1e3) & (w[1:] < 1e5)) and np.all(np.diff(w) > 0)
    u0 = response.derived["static_equilibrium"]
    assert len(u0) == 6 and u0[1] < 0  # the pinion sags under gravity and the mesh force


def test_spectrum_peaks_at_the_mesh_frequency(response):
    spec = response.spectrum("y_p_m", skip_s=0.002)
    n = response.n_samples - 200
    assert len(spec.amplitudes) == n // 2 + 1
    assert spec.resolution_rad_s == pytest.approx(2 * math.pi / (n * 1e-5))
    mesh = response.derived["mesh_frequency_rad_s"]
    peak = spec.highest_peak(band=(0.5 * mesh, 1.5 * mesh))
    assert abs(peak.frequency_rad_s - mesh) <= spec.resolution_rad_s
    assert 1e-9 < peak.amplitude < 1e-5
    for w in geardyn.WINDOWS:
        assert response.spectrum("dte_m", window=w, duration_s=0.005).window == w
    with pytest.raises(ValueError, match="window"):
        response.spectrum("dte_m", window="blackman")


def test_spectrum_of_a_sinusoid():
    dt, n = 1e-4, 1000
    w = 2 * math.pi / (n * dt) * 37
    x = 3.0 + 1.5 * np.sin(w * dt * np.arange(n) + 0.4)
    s = geardyn.spectrum_of(x, dt)
    p = s.highest_peak()
    assert p.bin == 37 and p.amplitude == pytest.approx(1.5, abs=1e-12)
    assert s.amplitude_at(w)[1] == pytest.approx(1.5, abs=1e-12)
    assert s.amplitudes[0] < 1e-12  # the mean is removed
    with pytest.raises(geardyn.ConfigError):
        geardyn.spectrum_of(x[:3], dt)


def test_save_npz(response, tmp_path):
    p = tmp_path / "r.npz"
    response.save(p)
    with np.load(p) as z:
        assert tuple(z.files) == geardyn.CHANNELS
        for name in geardyn.CHANNELS:
            np.testing.assert_array_equal(z[name], response[name])
    with pytest.raises(ValueError, match="allowed suffixes"):
        response.save(tmp_path / "r.mat")


def test_the_gil_is_released_during_a_run(sim1):
    cfg = sim1.with_values({"integrator.dt_s": 1e-8, "integrator.duration_s": 0.005})
    done = threading.Event()
    out = {}

    def run():
        out["r"] = geardyn.simulate(cfg)
        done.set()

    t = threading.Thread(target=run)
    t.start()
    ticks = 0
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    assert out["r"].stats["steps"] == 500_000
    # The main thread ran Python all along: ~1 tick per ms of the run.
    assert ticks >= 0.3 * out["r"].stats["wall_time_s"] * 1000


def test_same_arrays_as_the_cli_bit_for_bit(short, tmp_path):
    cli = cli_binary()
    if cli is None:
        pytest.skip("no geardyn CLI binary (cargo build --release -p geardyn-cli)")
    # Unbalance and the exact law too, so that more of the model is exercised.
    for cfg in (short, short.with_values({"unbalance.pinion.moment_kg_m": 1e-4, "mesh.law": "exact"})):
        path = tmp_path / "case.toml"
        path.write_text(cfg.to_toml())
        out = tmp_path / "out"
        subprocess.run([cli, "simulate", str(path), "--out", str(out), "--quiet"], check=True, capture_output=True)
        r = geardyn.simulate(geardyn.Config.load(path))
        with np.load(out / "response.npz") as z:
            assert tuple(z.files) == geardyn.CHANNELS
            for name in geardyn.CHANNELS:
                a, b = z[name], r[name]
                assert a.dtype == b.dtype == np.float64 and a.shape == b.shape, name
                # Bit for bit: the same 64-bit patterns.
                np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64), err_msg=name)
