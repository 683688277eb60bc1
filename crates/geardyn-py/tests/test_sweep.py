"""Sweeps and designs of experiments: threads, executors, effects, failures."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import pickle

import numpy as np
import pytest

import geardyn

#: A short analysis: 10 ms windows after 10 ms, sampled every 1e-5 s (1000 samples) at dt = 1e-7 s.
WINDOW = {"window_s": 0.01, "skip_s": 0.01, "sample_interval_s": 1e-5}


@pytest.fixture(scope="module")
def base(sim1):
    return sim1.with_values({"integrator.dt_s": 1e-7})


SPEEDS = [500.0, 628.32, 700.0, 800.0, 900.0]


def same(a: geardyn.Table, b: geardyn.Table) -> None:
    assert a.columns == b.columns
    for k in a.columns:
        if k == "wall_time_s":
            continue
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture(scope="module")
def one_thread(base):
    return geardyn.sweep(base, {"operating.pinion_speed_rad_s": SPEEDS}, threads=1, **WINDOW)


def test_sweep_table(one_thread):
    t = one_thread
    assert t.n_rows == len(SPEEDS)
    assert list(t["case"]) == list(range(len(SPEEDS)))
    np.testing.assert_array_equal(t["operating.pinion_speed_rad_s"], SPEEDS)
    assert set(geardyn.RESPONSES) <= set(t.columns)
    assert all(e == "" for e in t["error"])
    # The last of 1000 samples 1e-5 s apart after 10 ms: at 19.99 ms, step 199,900.
    assert np.all(t["steps"] == 199_900)
    # The highest peaks are at the mesh frequency or its second harmonic, to a bin of 2 pi / 10 ms.
    mesh, bin_ = 21 * np.array(SPEEDS), 2 * np.pi / 0.01
    for ch in geardyn.PAPER_CHANNELS:
        f = t[f"freq_{ch}_rad_s"]
        assert np.all(np.minimum(np.abs(f - mesh), np.abs(f - 2 * mesh)) <= bin_), (ch, f)
    assert np.all((t["amp_y_p_m"] > 1e-8) & (t["amp_y_p_m"] < 1e-4))
    assert np.all(t["dynamic_factor"] > 0.5) and np.all(t["contact_loss_fraction"] == 0.0)
    assert t.row(1)["operating.pinion_speed_rad_s"] == 628.32


def test_a_case_equals_a_single_run(base, one_thread):
    """A sweep case and a one-case group (run alone, not in a batch) give the same numbers."""
    alone = geardyn._native.run_group([base.with_values({"operating.pinion_speed_rad_s": SPEEDS[2]})], **WINDOW)[0]
    for c, ch in enumerate(geardyn.PAPER_CHANNELS):
        assert one_thread[f"amp_{ch}_m"][2] == alone["amplitude_m"][c]
        assert one_thread[f"freq_{ch}_rad_s"][2] == alone["frequency_rad_s"][c]
    assert one_thread["dte_rms_m"][2] == alone["dte_rms_m"]


def test_threads_and_executors_give_identical_results(base, one_thread):
    params = {"operating.pinion_speed_rad_s": SPEEDS}
    same(one_thread, geardyn.sweep(base, params, threads=2, **WINDOW))
    same(one_thread, geardyn.sweep(base, params, threads=2, chunk=1, **WINDOW))
    with cf.ThreadPoolExecutor(max_workers=3) as ex:
        same(one_thread, geardyn.sweep(base, params, executor=ex, **WINDOW))
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as ex:
        same(one_thread, geardyn.sweep(base, params, executor=ex, **WINDOW))


def test_dask_distributed(base, one_thread):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            t = geardyn.sweep(base, {"operating.pinion_speed_rad_s": SPEEDS}, executor=client.get_executor(), **WINDOW)
    same(one_thread, t)


def test_tuple_keys_set_every_key(base):
    keys = ("supports.pinion.ky_n_per_m", "supports.gear.ky_n_per_m")
    t = geardyn.sweep(base, {keys: [1e8, 5e7]}, threads=1, **WINDOW)
    assert "supports.pinion.ky_n_per_m+supports.gear.ky_n_per_m" in t.columns
    both = geardyn.sweep(base.with_values({keys[0]: 5e7, keys[1]: 5e7}), {"mesh.damping_ratio": [0.07]}, threads=1, **WINDOW)
    assert t["amp_y_p_m"][1] == both["amp_y_p_m"][0]


def test_a_bad_case_is_refused_before_any_run(base):
    with pytest.raises(geardyn.ConfigError) as info:
        geardyn.sweep(base, {"mesh.damping_ratio": [0.07, -1.0]}, **WINDOW)
    assert info.value.key == "mesh.damping_ratio"
    with pytest.raises(geardyn.ConfigError) as info:
        geardyn.sweep(base, {"mesh.dampng_ratio": [0.07]}, **WINDOW)
    assert info.value.suggestion == "mesh.damping_ratio"
    with pytest.raises(ValueError, match="threads or executor"):
        with cf.ThreadPoolExecutor(1) as ex:
            geardyn.sweep(base, {"mesh.damping_ratio": [0.07]}, threads=2, executor=ex)


def test_a_failing_case_is_recorded(base):
    # A start 0.5 mm off at 30 m/s runs away; the other case runs.
    cfg = base.with_values(
        {"integrator.initial": "given", "integrator.initial_u": [0.0] * 6, "integrator.initial_v": [0.0] * 6}
    )
    t = geardyn.sweep(cfg, {"mesh.damping_ratio": [0.07]}, threads=1, **WINDOW)
    assert t["error"][0] == ""
    bad = cfg.with_values({"integrator.initial_u": [0.0, 5e-4, 0.0, 0.0, 0.0, 0.0], "integrator.initial_v": [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]})
    t = geardyn.sweep(bad, {"unbalance.pinion.moment_kg_m": [0.0, 1e-4]}, threads=2, **WINDOW)
    assert all(e.startswith("run failed at t = ") and "runaway" in e for e in t["error"])
    assert np.all(np.isnan(t["amp_y_p_m"])) and np.all(t["steps"] == -1)


def test_doe_effects(base):
    factors = {"unbalance.pinion.moment_kg_m": [0.0, 1e-4], "supports.pinion.kx_n_per_m": [1e8, 5e7]}
    t = geardyn.doe(base, factors, threads=2, **WINDOW)
    assert isinstance(t, geardyn.DoeTable) and t.n_rows == 4
    # Standard order: the first factor changes fastest.
    np.testing.assert_array_equal(t["unbalance.pinion.moment_kg_m"], [0.0, 1e-4, 0.0, 1e-4])
    np.testing.assert_array_equal(t["supports.pinion.kx_n_per_m"], [1e8, 1e8, 5e7, 5e7])
    y = t["amp_x_p_m"]
    e = t.effects["amp_x_p_m"]
    # Main effect: mean at the high level minus mean at the low level.
    assert e["main"]["unbalance.pinion.moment_kg_m"] == pytest.approx((y[1] + y[3] - y[0] - y[2]) / 2, rel=1e-12)
    assert e["main"]["supports.pinion.kx_n_per_m"] == pytest.approx((y[2] + y[3] - y[0] - y[1]) / 2, rel=1e-12)
    ab = e["interactions"][("unbalance.pinion.moment_kg_m", "supports.pinion.kx_n_per_m")]
    assert ab == pytest.approx((y[0] - y[1] - y[2] + y[3]) / 2, rel=1e-12)
    again = pickle.loads(pickle.dumps(t))
    assert again.effects == t.effects
    three = geardyn.doe(base, {"mesh.damping_ratio": [0.05, 0.07, 0.1]}, threads=2, **WINDOW)
    means = three.effects["amp_y_p_m"]["level_means"]["mesh.damping_ratio"]
    np.testing.assert_allclose(means, three["amp_y_p_m"], rtol=1e-15)


def test_tables_save_and_to_pandas(one_thread, tmp_path):
    one_thread.save(tmp_path / "t.npz")
    with np.load(tmp_path / "t.npz") as z:
        assert tuple(z.files) == one_thread.columns
        np.testing.assert_array_equal(z["amp_y_p_m"], one_thread["amp_y_p_m"])
    one_thread.save(tmp_path / "t.csv")
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0].split(",") == list(one_thread.columns) and len(lines) == 1 + len(SPEEDS)
    h5py = pytest.importorskip("h5py")
    one_thread.save(tmp_path / "t.h5")
    with h5py.File(tmp_path / "t.h5", "r") as f:
        assert sorted(f.keys()) == sorted(one_thread.columns)
        for k in one_thread.columns:
            if k == "error":
                assert [s.decode() for s in f[k][()]] == list(one_thread[k])
            else:
                np.testing.assert_array_equal(f[k][()], one_thread[k], err_msg=k)
    pd = pytest.importorskip("pandas")
    df = one_thread.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == list(one_thread.columns)
    assert df["amp_y_p_m"].tolist() == one_thread["amp_y_p_m"].tolist()
