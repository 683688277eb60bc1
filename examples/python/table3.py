"""The founding paper's Table 3 from Python: geardyn's value, then the paper's.

    python examples/python/table3.py            # adaptive steps (about a minute on 2 cores)
    python examples/python/table3.py --fast     # dt = 1e-7 s (seconds)
    python examples/python/table3.py --fast --csv table3.csv

Needs the geardyn package: pip install ./crates/geardyn-py
"""

import argparse

import geardyn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="fixed steps of 1e-7 s")
    ap.add_argument("--law", choices=["paper", "exact"], default="paper", help="mesh-law form")
    ap.add_argument("--threads", type=int, default=None, help="threads (default: one per core)")
    ap.add_argument("--csv", help="also write geardyn's table (SI units) to this CSV file")
    args = ap.parse_args()

    result = geardyn.reproduce_paper(fast=args.fast, law=args.law, threads=args.threads)
    print(result)
    print(result.markdown())
    print("Main effects on the amplitudes (um), geardyn (paper):")
    for col, e in result.effects["geardyn"].items():
        paper = result.effects["paper"][col]["main"]
        cells = ", ".join(f"{f} {v * 1e6:+.4f} ({paper[f] * 1e6:+.4f})" for f, v in e["main"].items())
        print(f"  {col}: {cells}")
    steps = int(result.table["steps"].sum())
    print(f"{steps} steps in all")
    if args.csv:
        result.table.save(args.csv)
        print(f"wrote {args.csv}")


if __name__ == "__main__":
    main()
