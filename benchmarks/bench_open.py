"""Opening and reading simulator logs with and without the parse cache (issue 18).

``revtool.logs.parse_cache`` memoizes rosbags' message-definition and QoS parsers, which
``AnyReader`` runs for every channel of every file it opens. This simulates ``--logs``
Khepera runs (``khepera-triangle-v1``, pattern ``pairs``, ``--steps`` actions each), then,
interleaved and best of ``--repeat``, times in this process (CPU seconds) opening every log
and reading every log into a step table, once with the memoized parsers and once with
rosbags' own put back; prints each and the ratio.

    .venv/bin/python benchmarks/bench_open.py [--logs 8] [--steps 20000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from revtool.logs import TopicMap, parse_cache
from revtool.logs.reader import open_log
from revtool.logs.steps import _read_one
from sim_logger import run


def cpu(fn: Callable[[], object]) -> float:
    t = time.process_time()
    fn()
    return time.process_time() - t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--logs", type=int, default=8)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"cores: {os.cpu_count()}, load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as d:
        paths = [Path(d) / f"k{seed}.mcap" for seed in range(1, args.logs + 1)]
        for seed, p in enumerate(paths, 1):
            run("khepera-triangle-v1", "pairs", args.steps, seed, p)
        tm = TopicMap()

        def open_all() -> None:
            for p in paths:
                with open_log(p):
                    pass

        def read_all() -> None:
            for p in paths:
                _read_one(p, tm, None)

        read_all()  # imports, and the cache filled
        best = {k: math.inf for k in ("open cached", "open rosbags", "read cached", "read rosbags")}
        for _ in range(args.repeat):
            best["open cached"] = min(best["open cached"], cpu(open_all))
            best["read cached"] = min(best["read cached"], cpu(read_all))
            with parse_cache.rosbags_own():
                best["open rosbags"] = min(best["open rosbags"], cpu(open_all))
                best["read rosbags"] = min(best["read rosbags"], cpu(read_all))
    print(f"{args.logs} Khepera logs of {args.steps} actions, CPU s, best of {args.repeat}:")
    for what in ("open", "read"):
        own, cached = best[f"{what} rosbags"], best[f"{what} cached"]
        print(f"  {what} every log: rosbags' parsers {own:.3f} s, memoized {cached:.3f} s -> {own / cached:.2f}x")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
