"""Reading many logs: ``read_steps(paths, workers=2)`` vs ``workers=1`` on 8 logs (issue 18).

Simulates 8 Khepera runs (``khepera-triangle-v1``, pattern ``pairs``, ``--steps`` actions,
seeds 1..8: every topic the simulator writes, ~330 KB per 1000 steps), then times reading all
8 into one step table with one worker (this process, one file after the other) and with 2
worker processes (joblib/loky, one file per process, the tables joined in input order),
interleaved, best of ``--repeat`` each, and prints the speed-up and the tables' equality.
The first 2-worker call starts the process pool; its time is printed apart ("cold", what
one ``revtool learn -j 2`` pays) and the best of the later calls ("warm", pool running) is
the one the bar takes. On the Khepera logs it also times the same reads with no pool (two
forked processes, each reading every other file and sending nothing back): the most 2
workers can give on this machine, whatever the pool does. ``--beams-421`` also reads 8
synthetic 421-beam logs (the Scitos room laser), where sending the bigger tables back from
the workers costs more.

``--parse-cache`` (issue 18) times instead, in this process, opening every one of the 8 logs
and reading every log into a step table, once with ``revtool.logs.parse_cache``'s memoized
parsers (rosbags' message-definition and QoS parsers, which ``AnyReader`` runs for every
channel of every file it opens) and once with rosbags' own put back
(``parse_cache.rosbags_own()``), interleaved, CPU seconds, best of ``--repeat``, and prints
each and the ratio.

Bar (issue 18): >= 1.7x with 2 workers over 1, on 2 cores that nothing else uses: the load
average (1 min) before and after is printed, the bar only means something near 0.

    .venv/bin/python benchmarks/bench_read_many.py [--steps 20000] [--repeat 3] [--beams-421 4000]
    .venv/bin/python benchmarks/bench_read_many.py --timeline      # each file's read, in the workers and alone
    .venv/bin/python benchmarks/bench_read_many.py --parse-cache   # opening / reading with and without the parse cache
    .venv/bin/python benchmarks/bench_read_many.py --quick         # 500 actions per log, best of 1
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import common
import numpy as np

from revtool.logs import TopicMap, open_log, parse_cache, read_steps
from sim_logger import run
from sim_logger.mcap_log import RunLogWriter

BAR = 1.7


def simulate(tmp: Path, steps: int) -> list[Path]:
    from joblib import Parallel, delayed

    paths = [tmp / f"khepera-{steps}-s{seed}.mcap" for seed in range(1, 9)]  # kept in --out, and used again
    todo = [(seed, p) for seed, p in enumerate(paths, 1) if not p.exists()]
    Parallel(n_jobs=2)(delayed(run)("khepera-triangle-v1", "pairs", steps, seed, p) for seed, p in todo)
    return paths


def synthetic(tmp: Path, n: int, beams: int = 421) -> list[Path]:
    """8 revtool logs of ``n`` scans of ``beams`` beams and one action per step."""
    actions = [{"name": "F", "vec": [0.15, 0.0]}, {"name": "B", "vec": [-0.15, 0.0]}]
    info = {"scenario": "bench-v1", "actions": actions, "reverse": {"F": "B", "B": "F"}, "state": {"topic": "/scan"}}
    paths = []
    for k in range(8):
        scans = np.random.default_rng(k).uniform(0.1, 8.0, (n, beams)).astype(np.float32)
        path = tmp / f"room{k}.mcap"
        with RunLogWriter(path, info) as log:
            for i in range(n):
                log.scan(i * 200_000_000, scans[i], -math.radians(105), math.radians(0.5), 0.05, 10.0)
                if i:
                    log.action((i - 1) * 200_000_000, i * 200_000_000, step=i - 1, action="FB"[i % 2], action_id=i % 2)
        paths.append(path)
    return paths


def compare(label: str, paths: list[Path], repeat: int, no_pool: bool = False) -> float:
    _, cold, _ = common.timed(lambda: read_steps(paths, workers=2))
    t = common.interleaved({"1": lambda: read_steps(paths, workers=1), "2": lambda: read_steps(paths, workers=2)}, repeat)
    one, two = t["1"].best_wall, t["2"].best_wall
    t1, t2 = t["1"].result, t["2"].result
    same = all(np.array_equal(getattr(t1, f), getattr(t2, f)) for f in ("state_before", "state_after", "action_id", "t", "episode"))
    same &= [s.sha256 for s in t1.sources] == [s.sha256 for s in t2.sources]  # type: ignore[attr-defined]
    size = sum(p.stat().st_size for p in paths) / 1e6
    print(f"{label}: 8 logs, {size:.0f} MB, {len(t1)} steps (same table: {same})")  # type: ignore[arg-type]
    print(f"  1 worker {one:.2f} s; 2 workers {two:.2f} s warm, {cold:.2f} s cold (pool start-up included)")
    print(f"  speed-up 2 workers / 1: {one / two:.2f}x warm, {one / cold:.2f}x cold")
    if no_pool:
        ceiling(paths, repeat, one)
    return one / two


def read_half(paths: list[Path], start: object, done: object) -> None:
    """In a forked child: read ``paths`` one after the other once ``start`` is set."""
    tm = TopicMap()
    read_steps(paths[0], tm)  # this process's imports and parse caches, as in a warm pool
    start.wait()  # type: ignore[attr-defined]
    for p in paths:
        read_steps(p, tm)
    done.put(time.perf_counter())  # type: ignore[attr-defined]


def ceiling(paths: list[Path], repeat: int, one: float) -> float:
    """What 2 processes can do on this machine with no pool at all: two forked processes,
    started together, each reading every other file and sending nothing back; best of
    ``repeat``. Its ratio to 1 worker is the most any 2-worker pool could reach here."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    best = math.inf
    for _ in range(repeat):
        start, done = ctx.Event(), ctx.Queue()
        procs = [ctx.Process(target=read_half, args=(paths[k::2], start, done)) for k in range(2)]
        for proc in procs:
            proc.start()
        time.sleep(1.0)  # both children past their warm-up read
        t0 = time.perf_counter()
        start.set()
        ends = [done.get() for _ in procs]
        for proc in procs:
            proc.join()
        best = min(best, max(ends) - t0)
    print(f"  no pool (2 forked processes, 4 files each, nothing sent back): {best:.2f} s, {one / best:.2f}x over 1 worker")
    return one / best


def timed_read(path: Path, tm: TopicMap) -> tuple[float, float, int, object]:
    """One file's read (``read_steps`` of that file: what each of its workers does), with its
    wall-clock start and end and its process id."""
    start = time.time()
    table = read_steps(path, tm)
    return start, time.time(), os.getpid(), table


def timeline(paths: list[Path], repeat: int) -> None:
    """``--timeline``: each file's read in the 2 worker processes (start and end, seconds from
    the call, per worker), the gaps between a worker's reads, and the same files read one
    after the other in this process: what the speed-up is made of."""
    from revtool.core.parallel import parallel_map

    tm = TopicMap()
    parallel_map(timed_read, paths, tm, workers=2)  # start the pool
    for _ in range(repeat):
        t0 = time.time()
        got = parallel_map(timed_read, paths, tm, workers=2)
        wall = time.time() - t0
        by_pid: dict[int, list[tuple[float, float]]] = {}
        for start, end, pid, _ in got:
            by_pid.setdefault(pid, []).append((start - t0, end - t0))
        reads = [e - s for spans in by_pid.values() for s, e in spans]
        gaps = [b[0] - a[1] for spans in by_pid.values() for a, b in zip(sorted(spans), sorted(spans)[1:], strict=False)]
        t = time.perf_counter()
        one = []
        for p in paths:
            s = time.perf_counter()
            read_steps(p)
            one.append(time.perf_counter() - s)
        wall1 = time.perf_counter() - t
        print(f"  2 workers {wall:.2f} s: a read {min(reads):.2f}-{max(reads):.2f} s in a worker, gaps between a worker's "
              f"reads {1000 * min(gaps):.0f}-{1000 * max(gaps):.0f} ms; 1 worker {wall1:.2f} s: a read "
              f"{min(one):.2f}-{max(one):.2f} s")


def parse_cache_gain(bench: common.Bench, paths: list[Path], repeat: int, steps: int) -> None:
    """``--parse-cache``: opening and reading every log with the memoized parsers and with
    rosbags' own, interleaved, CPU seconds of this process, best of ``repeat``."""
    tm = TopicMap()

    def open_all() -> None:
        for p in paths:
            with open_log(p):
                pass

    def read_all() -> None:
        for p in paths:
            read_steps(p, tm)

    read_all()  # imports, and the cache filled
    t = common.interleaved({"open cached": open_all, "read cached": read_all, "open rosbags": open_all,
                            "read rosbags": read_all}, repeat,
                           contexts={"open rosbags": parse_cache.rosbags_own, "read rosbags": parse_cache.rosbags_own})  # fmt: skip
    print(f"{len(paths)} Khepera logs of {steps} actions, CPU s, best of {repeat}:")
    for what in ("open", "read"):
        own, cached = t[f"{what} rosbags"].best_cpu, t[f"{what} cached"].best_cpu
        print(f"  {what} every log: rosbags' parsers {own:.3f} s, memoized {cached:.3f} s -> "
              f"{bench.ratio(f'{what}: rosbags / memoized', own, cached):.2f}x")


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=3, repeat_help="best of N interleaved timings (default 3)")
    ap.add_argument("--steps", type=int, default=20_000, help="actions per simulated Khepera log")
    ap.add_argument("--beams-421", type=int, default=0, metavar="N", help="also 8 synthetic logs of N 421-beam scans")
    ap.add_argument("--timeline", action="store_true", help="only each file's read time in the workers and in one process (no bar)")
    ap.add_argument("--parse-cache", action="store_true",
                    help="only opening / reading the logs with the memoized parsers vs rosbags' own (no bar)")
    bench = common.start(__file__, ap, argv, quick={"steps": 500, "repeat": 1})
    args = bench.args
    with bench.folder() as tmp:
        paths, t_sim, _ = common.timed(lambda: simulate(tmp, args.steps))
        print(f"simulated 8 x {args.steps} Khepera actions in {t_sim:.1f} s")
        if args.timeline:
            timeline(paths, args.repeat)
            return bench.finish()
        if args.parse_cache:
            parse_cache_gain(bench, paths, args.repeat, args.steps)
            return bench.finish()
        speedup = bench.record("speedup 2 workers / 1 (warm)", compare("khepera-triangle-v1", paths, args.repeat, no_pool=True))
        if args.beams_421:
            bench.record("421 beams: speedup 2 workers / 1 (warm)",
                         compare(f"421 beams x {args.beams_421} scans (synthetic)", synthetic(tmp, args.beams_421), args.repeat))
    ok = bench.bar("2 workers / 1 (warm)", speedup, speedup >= BAR, f">= {BAR}x")
    print(f"bar: 2 workers >= {BAR}x over 1 (warm): {speedup:.2f}x -> {'PASS' if ok else 'FAIL'}")
    return bench.finish(ok)


if __name__ == "__main__":
    sys.exit(main())
