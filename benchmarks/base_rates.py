"""Collision base rate of a scenario per movement pattern and run length (issue 14).

The safety metrics need collisions: a run without any leaves recall and balanced accuracy
undefined. This simulates ``--seeds`` runs (seeds 1..N, ``sim_logger.run``, nothing
written to disk) of each ``pattern:steps`` and prints the collisions per step of every
seed; it is how compare_methods' per-scenario runs (``RUNS``) were chosen.

    .venv/bin/python benchmarks/base_rates.py [--scenario scitos-room-v1] [--seeds 5]
        [--runs pairs:600,pairs:3000,pairs:10000,pairs:30000,random:600,random:2000,random:5000,continuous:600,continuous:2000]
"""

from __future__ import annotations

import argparse
import io
import time

import numpy as np

DEFAULT_RUNS = ("pairs:600,pairs:3000,pairs:10000,pairs:30000,random:600,random:2000,random:5000,"
                "continuous:600,continuous:2000")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scitos-room-v1")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--runs", default=DEFAULT_RUNS, help="pattern:steps, comma-separated")
    args = ap.parse_args(argv)
    from sim_logger.run import run

    print(f"{args.scenario}: collisions per step, seeds 1-{args.seeds}")
    for item in args.runs.split(","):
        pattern, steps = item.split(":")
        t0 = time.process_time()
        rates = [run(args.scenario, pattern, int(steps), seed, io.BytesIO()).collision_rate
                 for seed in range(1, args.seeds + 1)]
        print(f"  {pattern:10s} {int(steps):6d} steps: mean {np.mean(rates):.4f}, min {min(rates):.4f}, max {max(rates):.4f}"
              f"  per seed {[round(r, 4) for r in rates]}  ({time.process_time() - t0:.0f} s CPU)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
