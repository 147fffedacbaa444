"""Where the MCAP writer's time goes on one Khepera run (docs/collect.md "Speed").

Simulates ``--actions`` actions of khepera-triangle-v1 ``pairs`` (seed 1, ``run()``'s action
sequence), keeps the calls ``run()`` makes to :class:`sim_logger.mcap_log.RunLogWriter`
(``boundary`` per step boundary, ``cmd_vels`` and ``action`` per step), then replays them into
a fresh writer (an in-memory file) ``--repeat`` times and prints, per action and per CPU
second of this process, best of the repeats: the simulation (``execute`` + ``scan``, timed
while recording), the whole writer, and its parts: the calls (framing and packing the
records into the chunk buffer: measured by a second replay, interleaved with the first, of
the same calls in pieces of about a quarter of a chunk, each into a writer of its own whose
chunk only ends at ``close``, not timed; each piece is replayed once untimed first, so that
the writer's first-use costs, its topics' schemas and channels, stay out) and the rest,
finishing the chunks (the
chunk builder's message offsets, channel ids and log times; zstd, CRC, message indexes,
statistics in mcap's writer; the summary at ``close``); then zstd and the chunk CRC alone on
the log's chunks, with the alternatives (zstd level 1, ISA-L's CRC). The writer's share of the
simulation's cost is the ratio printed. The replay has the writer alone on the core;
``bench_sim.py`` measures it inside ``run()``.

    .venv/bin/python benchmarks/bench_writer.py [--actions 5000] [--repeat 5] [--profile]
    .venv/bin/python benchmarks/bench_writer.py --quick      # 500 actions, best of 2
"""

from __future__ import annotations

import cProfile
import io
import pstats
import sys
import time
from collections.abc import Sequence
from typing import Any

import common
import numpy as np

from sim_logger import World, make_pattern
from sim_logger.mcap_log import RunLogWriter, robot_static_transforms
from sim_logger.run import run_info

SCENARIO, PATTERN = "khepera-triangle-v1", "pairs"
ONE_CHUNK = 1 << 40  # a chunk size no replay reaches: the chunk only ends at close()
PIECE_BYTES = 1 << 18  # the records of one piece of calls_alone(): a quarter of a default chunk (1 MiB)


def record(n: int) -> tuple[list[tuple[str, tuple[Any, ...]]], float, dict[str, Any]]:
    """(run()'s writer calls for ``n`` actions, CPU seconds of the simulation, the writer's arguments)."""
    world = World(SCENARIO, seed=1)
    sc = world.scenario
    se = sc.sensors
    pat = make_pattern(PATTERN, sc, np.random.Generator(np.random.PCG64(np.random.SeedSequence(1).spawn(1)[0])), own_rng=True)
    geometry = (se.angle_min, se.angle_increment, se.range_min, se.range_max)
    setup = {"run_info": run_info(sc, PATTERN, n, 1), "scan_frame": se.frame_id,
             "static_transforms": robot_static_transforms(world.pose, se.frame_id, se.origin)}  # fmt: skip
    calls: list[tuple[str, tuple[Any, ...]]] = []
    sim = 0.0
    c = time.process_time()
    ranges = world.scan()
    sim += time.process_time() - c
    calls.append(("boundary", (0, ranges, *geometry, world.odom_pose, world.pose, world.object_position)))
    for i in range(n):
        c = time.process_time()
        r = world.execute(pat.next_action(world))
        ranges = world.scan()
        sim += time.process_time() - c
        calls.append(("cmd_vels", (r.cmd_vel,)))
        calls.append(("action", (r.t_start_ns, r.t_end_ns, 0, i, r.action, r.action_id, r.command, r.achieved_delta,
                                 r.odom_delta, r.collision, r.stalled, r.completed, r.reward)))
        calls.append(("boundary", (r.t_end_ns, ranges, *geometry, world.odom_pose, r.pose_after, r.object_after)))
    return calls, sim, setup


def replay(calls: list[tuple[str, tuple[Any, ...]]], setup: dict[str, Any]) -> dict[str, float]:
    """CPU seconds of one replay into an in-memory log: the calls, ``close()``, both."""
    log = RunLogWriter(io.BytesIO(), setup["run_info"], scan_frame=setup["scan_frame"],
                       static_transforms=setup["static_transforms"])  # fmt: skip
    c0 = time.process_time()
    for name, args in calls:
        getattr(log, name)(*args)
    c = time.process_time()
    log.close()
    end = time.process_time()
    return {"calls": c - c0, "close": end - c, "total": end - c0}


def pieces(calls: list[tuple[str, tuple[Any, ...]]], setup: dict[str, Any], n: int) -> list[list[tuple[str, tuple[Any, ...]]]]:
    """The calls cut, at step boundaries, into pieces of about ``PIECE_BYTES`` of records (the
    size of the uncompressed log per action tells how many actions that is)."""
    buf = io.BytesIO()
    with RunLogWriter(buf, setup["run_info"], scan_frame=setup["scan_frame"], static_transforms=setup["static_transforms"],
                      compression="none") as log:  # fmt: skip
        for name, args in calls:
            getattr(log, name)(*args)
    per = max(1, int(PIECE_BYTES / (len(buf.getvalue()) / n)))
    out: list[list[tuple[str, tuple[Any, ...]]]] = [[]]
    actions = 0
    for call in calls:
        out[-1].append(call)
        if call[0] == "boundary" and actions and actions % per == 0:
            out.append([])
        actions += call[0] == "action"
    return [p for p in out if p]


def calls_alone(parts: list[list[tuple[str, tuple[Any, ...]]]], setup: dict[str, Any]) -> float:
    """CPU seconds of the calls alone: each piece replayed twice into a writer of its own whose
    one chunk ends at ``close()``, the second replay timed (the first pays the writer's
    first-use costs); the chunk buffer never grows (both replays fit in it)."""
    total = 0.0
    for part in parts:
        log = RunLogWriter(io.BytesIO(), setup["run_info"], scan_frame=setup["scan_frame"],
                           static_transforms=setup["static_transforms"], chunk_size=ONE_CHUNK)  # fmt: skip
        for name, args in part:
            getattr(log, name)(*args)
        c = time.process_time()
        for name, args in part:
            getattr(log, name)(*args)
        total += time.process_time() - c
        log.close()
    return total


def chunk_costs(calls: list[tuple[str, tuple[Any, ...]]], setup: dict[str, Any], n: int) -> dict[str, float]:
    """What finishing the chunks costs, part by part, per action: the replay's log read back,
    every chunk decompressed, then zstd at level 3 (what mcap's writer uses: these bytes) and
    level 1 (other bytes), and the chunk CRC with zlib (mcap's writer) and ISA-L, CPU, best of 5."""
    import zlib

    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    buf = io.BytesIO()
    with RunLogWriter(buf, setup["run_info"], scan_frame=setup["scan_frame"], static_transforms=setup["static_transforms"]) as log:
        for name, args in calls:
            getattr(log, name)(*args)
    buf.seek(0)
    chunks = [r for r in StreamReader(buf, emit_chunks=True).records if isinstance(r, Chunk)]
    data = [zstandard.ZstdDecompressor().decompress(c.data, max_output_size=c.uncompressed_size) for c in chunks]

    def best(fn: Any) -> float:
        out = float("inf")
        for _ in range(5):
            c = time.process_time()
            for d in data:
                fn(d)
            out = min(out, time.process_time() - c)
        return 1e6 * out / n

    parts = {"zstd level 3": best(zstandard.ZstdCompressor(level=3).compress),
             "zstd level 1": best(zstandard.ZstdCompressor(level=1).compress), "CRC-32 zlib": best(zlib.crc32)}
    try:
        from isal import isal_zlib

        parts["CRC-32 ISA-L"] = best(isal_zlib.crc32)
    except ImportError:  # pragma: no cover - isal is a dependency
        pass
    size = sum(len(d) for d in data) / len(data) / 1e6
    print(f"  finishing the chunks ({len(data)} chunks of {size:.2f} MB uncompressed), per action: "
          + ", ".join(f"{k} {v:.2f} us" for k, v in parts.items()))
    return parts


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=5, repeat_help="replays of each kind, interleaved (best of N; default 5)")
    ap.add_argument("--actions", type=int, default=5000)
    ap.add_argument("--profile", action="store_true", help="then one more replay under cProfile (top 20 by own time)")
    bench = common.start(__file__, ap, argv, quick={"actions": 500, "repeat": 2})
    args = bench.args
    calls, sim, setup = record(args.actions)
    replay(calls, setup)  # one-time costs (type store, message definitions)
    n = args.actions
    split = pieces(calls, setup, n)
    runs = common.interleaved({"writer": lambda: replay(calls, setup), "calls": lambda: calls_alone(split, setup)},
                              args.repeat)  # fmt: skip
    best = min(runs["writer"].results, key=lambda r: r["total"])
    writer, calls_us = 1e6 * best["total"] / n, 1e6 * min(runs["calls"].results) / n
    sim_us = 1e6 * sim / n
    print(f"{SCENARIO} {PATTERN}, {n} actions; CPU time per action, writer best of {args.repeat} "
          "(records packed by struct):")
    print(f"  simulation (timed once, while recording) {sim_us:.1f} us; writer {writer:.1f} us = calls {calls_us:.1f} "
          f"({len(split)} pieces, no chunk ending) + finishing the chunks (offsets, compression, CRC, indexes, summary) {writer - calls_us:.1f}")
    print(f"  writer / simulation: {100 * bench.ratio('writer / simulation', writer, sim_us):.0f} %")
    bench.record("per action us", {"simulation": sim_us, "writer": writer, "calls": calls_us, "finishing": writer - calls_us})
    parts = chunk_costs(calls, setup, n)
    rest = writer - calls_us - parts["zstd level 3"] - parts["CRC-32 zlib"]
    print(f"  finishing without zstd level 3 and the zlib CRC (the chunk builder's offsets, message indexes, statistics, "
          f"summary): {rest:.2f} us")
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        replay(calls, setup)
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(20)
    return bench.finish()


if __name__ == "__main__":
    sys.exit(main())
