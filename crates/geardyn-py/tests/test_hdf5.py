"""HDF5 result files: what h5py reads from them equals the NPZ bit for bit,
with units, the time as a dimension scale, the configuration and the run's
summary as attributes."""

from __future__ import annotations

import json

import numpy as np
import pytest

import geardyn

h5py = pytest.importorskip("h5py")

UNITS = {
    "t_s": "s",
    "x_p_m": "m",
    "phi_p_rad": "rad",
    "vx_p_m_s": "m/s",
    "wphi_p_rad_s": "rad/s",
    "dte_m": "m",
    "mesh_force_n": "N",
    "k_mesh_n_per_m": "N/m",
    "contact": "1",
    "pressure_angle_rad": "rad",
    "half_backlash_m": "m",
}


@pytest.fixture(scope="module")
def response(short):
    return geardyn.simulate(short.with_values({"unbalance.pinion.moment_kg_m": 1e-4}))


def test_h5_equals_the_npz_bit_for_bit(response, tmp_path):
    response.save(tmp_path / "r.npz")
    response.save(tmp_path / "r.h5")
    with np.load(tmp_path / "r.npz") as z, h5py.File(tmp_path / "r.h5", "r") as f:
        assert sorted(f.keys()) == sorted(z.files) == sorted(geardyn.CHANNELS)
        for name in geardyn.CHANNELS:
            a, b = z[name], f[name][()]
            assert b.dtype == np.float64 and b.shape == a.shape == (response.n_samples,), name
            np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64), err_msg=name)
    # The contact state has all three codes' worth of values only where the
    # run separates; it is stored as the numbers it is.
    assert set(np.unique(response["contact"])) <= {-1.0, 0.0, 1.0}


def test_units_and_the_time_scale(response, tmp_path):
    response.save(tmp_path / "r.h5")
    with h5py.File(tmp_path / "r.h5", "r") as f:
        for name, unit in UNITS.items():
            assert f[name].attrs["units"].decode() == unit, name
        for name in geardyn.CHANNELS:
            assert "units" in f[name].attrs, name
        t = f["t_s"]
        assert t.is_scale and t.attrs["CLASS"] == b"DIMENSION_SCALE"
        for name in geardyn.CHANNELS[1:]:
            dim = f[name].dims[0]
            assert len(dim) == 1 and dim[0] == t, name
            assert not f[name].is_scale


def test_config_and_run_attributes(response, tmp_path):
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 or later
    response.save(tmp_path / "r.h5")
    with h5py.File(tmp_path / "r.h5", "r") as f:
        text = f.attrs["config_toml"].decode()
        run = json.loads(f.attrs["run_json"].decode())
    assert tomllib.loads(text) == tomllib.loads(response.config.to_toml())
    assert geardyn.Config.from_toml(text).to_dict() == response.config.to_dict()
    assert tomllib.loads(text)["unbalance"]["pinion"]["moment_kg_m"] == 1e-4
    assert run["status"] == "ok" and run["rows"] == response.n_samples
    assert run["stats"]["steps"] == response.stats["steps"] == 100_000
    assert run["channels"] == list(geardyn.CHANNELS)
    np.testing.assert_array_equal(run["natural_frequencies_rad_s"], response.natural_frequencies_rad_s)


def test_a_table_with_int_and_text_columns(tmp_path):
    t = geardyn.Table(
        {
            "case": np.arange(3, dtype=np.int64),
            "operating.pinion_speed_rad_s": np.array([500.0, 600.0, 700.0]),
            "amp_y_p_m": np.array([1e-6, np.nan, 3e-6]),
            "steps": np.array([10, -1, 12], dtype=np.int64),
            "error": np.array(["", "diverged at t = 0.1 s, é", ""]),
        }
    )
    t.save(tmp_path / "t.h5")
    t.save(tmp_path / "t.npz")
    with np.load(tmp_path / "t.npz") as z, h5py.File(tmp_path / "t.h5", "r") as f:
        for name in ("case", "operating.pinion_speed_rad_s", "amp_y_p_m", "steps"):
            assert f[name].dtype == z[name].dtype, name
            np.testing.assert_array_equal(f[name][()].view(np.uint64), z[name].view(np.uint64), err_msg=name)
        assert [s.decode() for s in f["error"][()]] == list(t["error"])
        assert f["operating.pinion_speed_rad_s"].attrs["units"] == b"rad/s"
        assert f["amp_y_p_m"].attrs["units"] == b"m"
        assert f["steps"].attrs["units"] == b"1"
        assert f["case"].is_scale and f["amp_y_p_m"].dims[0][0] == f["case"]


def test_errors(response, tmp_path):
    with pytest.raises(OSError, match="no/such"):
        response.save(tmp_path / "no" / "such" / "r.h5")
    with pytest.raises(ValueError, match="same length"):
        geardyn.Table({"a_m": np.zeros(2), "b_m": np.zeros(3)}).save(tmp_path / "t.h5")
    with pytest.raises(ValueError, match="1-D"):
        geardyn.Table({"a_m": np.zeros((2, 2))}).save(tmp_path / "t.h5")
    assert not (tmp_path / "t.h5").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == []
