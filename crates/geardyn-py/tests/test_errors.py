"""Failed runs, panics and Ctrl-C."""

from __future__ import annotations

import os
import pickle
import signal
import threading
import time

import numpy as np
import pytest

import geardyn


def diverging(short):
    """A start 0.5 mm off and 30 m/s away: past the 1 mm runaway limit within tens of steps."""
    return short.with_values(
        {
            "integrator.initial": "given",
            "integrator.initial_u": [0.0, 5e-4, 0.0, 0.0, 0.0, 0.0],
            "integrator.initial_v": [0.0, 30.0, 0.0, 0.0, 0.0, 0.0],
            "integrator.output_interval_s": 1e-7,
        }
    )


def test_a_diverging_run_raises_simulation_error(short):
    with pytest.raises(geardyn.SimulationError) as info:
        geardyn.simulate(diverging(short))
    e = info.value
    assert isinstance(e, RuntimeError) and e.kind == "runaway"
    assert e.step > 1 and e.time_s == pytest.approx(e.step * 1e-7, rel=1e-9)
    assert len(e.state) == 6 and max(abs(x) for x in e.state) > 1e-4
    head = "run failed at t = "
    assert str(e).startswith(head) and f" s (step {e.step}): runaway: " in str(e)
    assert float(str(e)[len(head) :].split(" s ")[0]) == pytest.approx(e.time_s, rel=1e-9)
    # The samples before the failure, one per step.
    r = e.response
    assert r.stats is None and r.n_samples == e.step
    assert r["t_s"][-1] == pytest.approx((e.step - 1) * 1e-7, rel=1e-9)
    assert r["y_p_m"][0] == 5e-4 and np.all(np.isfinite(r["y_p_m"]))
    again = pickle.loads(pickle.dumps(e))
    assert (again.kind, again.time_s, again.step, again.state, str(again)) == (e.kind, e.time_s, e.step, e.state, str(e))


def test_torques_that_do_not_balance(short):
    # No static equilibrium to start from: an input error, named by its key.
    with pytest.raises(geardyn.ConfigError) as info:
        geardyn.simulate(short.with_values({"operating.load_torque_n_m": 10.0}))
    assert info.value.key == "operating.load_torque_n_m"
    assert "no static equilibrium" in str(info.value)


def test_a_panic_becomes_internal_error():
    with pytest.raises(geardyn.InternalError, match="internal error in geardyn.*boom"):
        geardyn._native.panic_for_test("boom")
    # The interpreter goes on.
    assert geardyn.simulate is not None


@pytest.mark.skipif(os.name != "posix", reason="SIGINT from a thread")
def test_ctrl_c_raises_keyboard_interrupt_promptly(sim1):
    # 0.125 s at dt = 1e-9 s: 1.25e8 steps, far longer than the test waits.
    cfg = sim1
    sent = {}

    def interrupt():
        time.sleep(0.5)
        sent["t"] = time.perf_counter()
        os.kill(os.getpid(), signal.SIGINT)

    # Python's own Ctrl-C handler, also where SIGINT was ignored when the
    # interpreter started (a job in the background of a shell).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Thread(target=interrupt, daemon=True).start()
        start = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            geardyn.simulate(cfg)
    finally:
        signal.signal(signal.SIGINT, previous)
    latency = time.perf_counter() - sent["t"]
    print(f"KeyboardInterrupt {latency * 1e3:.1f} ms after SIGINT")
    assert sent["t"] - start > 0.4
    # Polled every 20 ms; the margin is for a loaded machine's scheduler.
    assert latency < 0.1, latency
    # The package still works afterwards.
    r = geardyn.simulate(sim1.with_values({"integrator.dt_s": 1e-7, "integrator.duration_s": 1e-3}))
    assert r.stats["steps"] == 10_000
