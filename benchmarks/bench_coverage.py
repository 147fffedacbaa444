"""Coverage benchmark wall time: 5 runs per governor on the physics simulator.

Issue 8: `revtool coverage --governor all --runs 5` must finish in minutes on
2 cores. This script runs the same thing through the library (the MCAP logs are written
into --out when it is given, else nowhere), prints the wall time with ``--workers``
processes (best of ``--repeat``) and, with --serial, the speed-up over one process measured
in the same run (same results checked equal).

    .venv/bin/python benchmarks/bench_coverage.py                 # 2 workers, all governors
    .venv/bin/python benchmarks/bench_coverage.py --serial        # also 1 worker, ratio
    .venv/bin/python benchmarks/bench_coverage.py --governors no-safety,obstacle-avoidance
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import common

from revtool.coverage.benchmark import (
    BenchmarkConfig,
    expand_governors,
    markdown_table,
    run_benchmark,
)


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--governors", default="all")
    ap.add_argument("--cycle-table", type=Path, default=None)
    ap.add_argument("--serial", action="store_true", help="also run with 1 worker and print the ratio")
    bench = common.start(__file__, ap, argv, quick={"runs": 1, "governors": "no-safety,obstacle-avoidance"})
    args = bench.args
    try:
        governors = expand_governors([args.governors])
    except Exception as err:  # a bad name: one line
        print(f"error: {err}", file=sys.stderr)
        return 1
    cfg = BenchmarkConfig(governors=governors, runs=args.runs, seed=args.seed, workers=args.workers, cycle_table=args.cycle_table)
    log_dir = None
    if bench.out is not None:
        bench.out.mkdir(parents=True, exist_ok=True)
        log_dir = bench.out
    times = common.repeat(lambda: run_benchmark(cfg, log_dir=log_dir), args.repeat)
    res, wall = times.result, times.best_wall
    n = len(governors) * args.runs
    print(markdown_table(res))
    print(f"governors: {', '.join(governors)}; {n} runs")
    print(f"wall time, {args.workers} worker(s): {wall:.1f} s = {wall / 60:.2f} min ({wall / n:.2f} s per run incl. start-up)"
          + (f", best of {args.repeat}" if args.repeat > 1 else ""))
    bench.record("wall_s", wall)
    if args.serial and args.workers > 1:
        ser = common.repeat(lambda: run_benchmark(replace(cfg, workers=1)), args.repeat)
        wall1 = ser.best_wall
        same = ser.result.metrics() == res.metrics()
        print(f"wall time, 1 worker: {wall1:.1f} s; speed-up {bench.ratio('speedup', wall1, wall):.2f}x with {args.workers} workers; "
              f"identical results: {same}")
        if not same:
            return bench.finish(False)
    return bench.finish()


if __name__ == "__main__":
    sys.exit(main())
