"""A pinion-speed sweep of the paper's simulation 1: the dynamic transmission
error and the dynamic factor against the speed, with the speeds at which the
mesh frequency meets a linear natural frequency marked.

    python examples/python/speed_sweep.py --out out/speed_sweep
    python examples/python/speed_sweep.py --count 9 --from 300 --to 1500 --out out/speed_sweep

Writes sweep.csv and sweep.npz (SI units) and, where matplotlib is
installed, sweep.png. Needs the geardyn package: pip install ./crates/geardyn-py
"""

import argparse
import os
import pathlib

import numpy as np

import geardyn

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "examples" / "paper" / "sim1.toml"))
    ap.add_argument("--from", dest="lo", type=float, default=200.0, help="lowest pinion speed (rad/s)")
    ap.add_argument("--to", dest="hi", type=float, default=1600.0, help="highest pinion speed (rad/s)")
    ap.add_argument("--count", type=int, default=29, help="number of speeds")
    ap.add_argument("--dt", type=float, default=1e-7, help="time step (s)")
    ap.add_argument("--window", type=float, default=0.05, help="analysed window (s), after as long a start-up")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--out", default="out/speed_sweep", help="output folder")
    args = ap.parse_args()

    cfg = geardyn.Config.load(args.config).with_values({"integrator.dt_s": args.dt})
    speeds = np.linspace(args.lo, args.hi, args.count)
    table = geardyn.sweep(
        cfg,
        {"operating.pinion_speed_rad_s": speeds},
        threads=args.threads,
        window_s=args.window,
        skip_s=args.window,
    )
    os.makedirs(args.out, exist_ok=True)
    table.save(os.path.join(args.out, "sweep.csv"))
    table.save(os.path.join(args.out, "sweep.npz"))
    # Speeds where the mesh frequency z_p * Omega_p meets a natural frequency.
    w = geardyn.simulate(cfg.with_values({"integrator.duration_s": 10 * args.dt})).natural_frequencies_rad_s
    z = cfg.get("pinion.teeth")
    marks = [] if w is None else [x / z for x in w[1:] if args.lo <= x / z <= args.hi]
    for s, a, k in zip(speeds, table["dte_amplitude_m"], table["dynamic_factor"]):
        print(f"{s:8.1f} rad/s  DTE amplitude {a * 1e6:8.4f} um  dynamic factor {k:6.3f}")
    print("mesh resonances at", ", ".join(f"{m:.1f}" for m in marks) or "none", "rad/s")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot")
        return
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(speeds, table["dte_amplitude_m"] * 1e6, "o-", label="DTE amplitude (um)")
    ax.set_xlabel("pinion speed (rad/s)")
    ax.set_ylabel("DTE amplitude (um)")
    ax2 = ax.twinx()
    ax2.plot(speeds, table["dynamic_factor"], "s--", color="tab:red", label="dynamic factor")
    ax2.set_ylabel("dynamic factor (-)")
    for m in marks:
        ax.axvline(m, color="grey", lw=0.8, ls=":")
    ax.set_title("Speed sweep of the paper's simulation 1")
    fig.legend(loc="upper left", bbox_to_anchor=(0.1, 0.88))
    fig.tight_layout()
    png = os.path.join(args.out, "sweep.png")
    fig.savefig(png, dpi=120)
    print(f"wrote {args.out}/sweep.csv, sweep.npz, sweep.png")


if __name__ == "__main__":
    main()
