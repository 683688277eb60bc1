"""The cost of a run through Python against the same run through the Rust
library: 10^6 steps of the paper's simulation 1 at dt = 1e-7 s.

    python examples/python/bench_overhead.py [--repeats 7]

"Rust" is `geardyn::integrate::simulate_collect` into a `Vec<Record>`, called
from the same native module with the GIL released (geardyn._native.simulate_plain);
"Rust, dropped" the same integration into a sink that keeps no record (the
integration's own cost);
"Python" is `geardyn.simulate`, which runs the same integration on a worker
thread into one column per channel, polls for Ctrl-C, and returns numpy arrays.
Both are timed as wall time around the whole call (model building included),
median of the repeats, alternating so that the machine's load affects both alike.
A measurement, not a test: the ratio depends on the machine and its load.
"""

import argparse
import pathlib
import statistics
import time

import geardyn
from geardyn import _native

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--config", default=str(ROOT / "examples" / "paper" / "sim1.toml"))
    args = ap.parse_args()
    base = geardyn.Config.load(args.config).with_values({"integrator.dt_s": 1e-7, "integrator.duration_s": 0.1})
    print(
        f"{'output every':>14} {'records':>9} {'Rust (s)':>9} {'Rust, dropped (s)':>17} {'Python (s)':>10}"
        f" {'Python/Rust':>11} {'Python/dropped':>14}"
    )
    for every in (10, 1):
        cfg = base.with_values({"integrator.output_interval_s": every * 1e-7})
        _native.simulate_plain(cfg)  # warm up: tables, caches
        rust, dropped, py = [], [], []
        records = 0
        for _ in range(args.repeats):
            t = time.perf_counter()
            _, records = _native.simulate_plain(cfg)
            rust.append(time.perf_counter() - t)
            t = time.perf_counter()
            _native.simulate_plain(cfg, keep=False)
            dropped.append(time.perf_counter() - t)
            t = time.perf_counter()
            r = geardyn.simulate(cfg)
            py.append(time.perf_counter() - t)
            assert r.stats is not None and r.stats["steps"] == 1_000_000 and r.n_samples == records
        a, d, b = statistics.median(rust), statistics.median(dropped), statistics.median(py)
        print(f"{every:>8} steps {records:>9} {a:>9.4f} {d:>17.4f} {b:>10.4f} {b / a:>11.3f} {b / d:>14.3f}")


if __name__ == "__main__":
    main()
