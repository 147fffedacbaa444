"""Coverage benchmark wall time: 5 runs per governor on the physics simulator.

Issue 8: `revtool coverage --governor all --runs 5` must finish in minutes on
2 cores. This script runs the same thing through the library (no files written unless
--out is given), prints the wall time with ``--workers`` processes and, with --serial, the
speed-up over one process measured in the same run (same results checked equal).

    .venv/bin/python benchmarks/bench_coverage.py                 # 2 workers, all governors
    .venv/bin/python benchmarks/bench_coverage.py --serial        # also 1 worker, ratio
    .venv/bin/python benchmarks/bench_coverage.py --governors no-safety,obstacle-avoidance
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from revtool.coverage.benchmark import (
    BenchmarkConfig,
    expand_governors,
    markdown_table,
    run_benchmark,
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--governors", default="all")
    ap.add_argument("--cycle-table", type=Path, default=None)
    ap.add_argument("--serial", action="store_true", help="also run with 1 worker and print the ratio")
    ap.add_argument("--out", type=Path, default=None, help="folder for the MCAP logs (must not exist)")
    args = ap.parse_args()
    try:
        governors = expand_governors([args.governors])
    except Exception as err:  # a bad name: one line
        print(f"error: {err}", file=sys.stderr)
        return 1
    cfg = BenchmarkConfig(governors=governors, runs=args.runs, seed=args.seed, workers=args.workers, cycle_table=args.cycle_table)
    log_dir = None
    if args.out is not None:
        args.out.mkdir(parents=True)
        log_dir = args.out
    t0 = time.perf_counter()
    res = run_benchmark(cfg, log_dir=log_dir)
    wall = time.perf_counter() - t0
    n = len(governors) * args.runs
    print(markdown_table(res))
    print(f"cores available: {os.cpu_count()}; governors: {', '.join(governors)}; {n} runs")
    print(f"wall time, {args.workers} worker(s): {wall:.1f} s = {wall / 60:.2f} min ({wall / n:.2f} s per run incl. start-up)")
    if args.serial and args.workers > 1:
        t1 = time.perf_counter()
        ser = run_benchmark(BenchmarkConfig(**{**cfg.__dict__, "workers": 1}))
        wall1 = time.perf_counter() - t1
        same = ser.metrics() == res.metrics()
        print(f"wall time, 1 worker: {wall1:.1f} s; speed-up {wall1 / wall:.2f}x with {args.workers} workers; identical results: {same}")
        if not same:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
