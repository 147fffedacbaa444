"""Reading throughput: StepTable construction vs rosbags' raw AnyReader iteration (SPEC §11).

Writes a revtool log of 10^5 LaserScan messages of 421 beams (the Scitos G5 large-room
laser) plus one /revtool/action per step, then, in the same run, times

  raw    iterating ``AnyReader.messages()`` over every message (no decoding at all), and
  table  ``revtool.logs.read_steps`` (iteration + decoding + states + the step table),

and prints the throughput ratio raw_time / table_time (1.0 = as fast as raw iteration;
bar >= 0.7). Interleaved runs, best of ``--repeat`` each. Also checks the table against the arrays written.

    .venv/bin/python benchmarks/bench_read.py [--messages 100000] [--beams 421] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from revtool.logs import read_steps
from sim_logger.mcap_log import RunLogWriter


def write(path: Path, n: int, beams: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    actions = [{"name": "F", "vec": [0.15, 0.0]}, {"name": "B", "vec": [-0.15, 0.0]}]
    info = {"scenario": "bench-v1", "actions": actions, "reverse": {"F": "B", "B": "F"},
            "state": {"topic": "/scan", "scale": 1.0, "channels": [f"r{i}" for i in range(beams)]}}  # fmt: skip
    scans = rng.uniform(0.1, 8.0, (n, beams)).astype(np.float32)
    step = 200_000_000
    inc = math.radians(0.5)
    with RunLogWriter(path, info) as log:
        for i in range(n):
            log.scan(i * step, scans[i], -math.radians(105), inc, 0.05, 10.0)
            if i:
                k = i % 2
                log.action((i - 1) * step, i * step, step=i - 1, action="FB"[k], action_id=k, action_vec=actions[k]["vec"])
    return scans


def raw_iteration(path: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    count = 0
    with AnyReader([path]) as reader:
        for _ in reader.messages():
            count += 1
    return time.perf_counter() - t0, count


def table(path: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    tab = read_steps(path)
    return time.perf_counter() - t0, len(tab)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=100_000)
    ap.add_argument("--beams", type=int, default=421)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        t0 = time.perf_counter()
        scans = write(path, args.messages, args.beams)
        print(f"wrote {args.messages} LaserScan x {args.beams} beams + {args.messages - 1} ActionStep: "
              f"{path.stat().st_size / 1e6:.0f} MB in {time.perf_counter() - t0:.1f} s")  # fmt: skip
        tab = read_steps(path)
        assert len(tab) == args.messages - 1
        np.testing.assert_array_equal(tab.state_before, scans[:-1].astype(np.float64))
        np.testing.assert_array_equal(tab.state_after, scans[1:].astype(np.float64))
        # Interleaved, best of --repeat each: the machine may be shared and noisy.
        raws, tbls = [], []
        for _ in range(args.repeat):
            raws.append(raw_iteration(path)[0])
            tbls.append(table(path)[0])
        raw, tbl = min(raws), min(tbls)
        n_msgs = 2 * args.messages
        print(f"raw AnyReader iteration: {raw:.2f} s ({n_msgs / raw:,.0f} msg/s)")
        print(f"StepTable construction:  {tbl:.2f} s ({n_msgs / tbl:,.0f} msg/s)")
        ratio = raw / tbl
        print(f"throughput ratio (table / raw): {ratio:.2f}  (bar >= 0.7: {'PASS' if ratio >= 0.7 else 'FAIL'})")
    return 0 if ratio >= 0.7 else 1


if __name__ == "__main__":
    sys.exit(main())
