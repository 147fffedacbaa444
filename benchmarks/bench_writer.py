"""Where the MCAP writer's time goes on one Khepera run (docs/collect.md "Speed").

Simulates ``--actions`` actions of khepera-triangle-v1 ``pairs`` (seed 1, ``run()``'s action
sequence), keeps the calls ``run()`` makes to :class:`sim_logger.mcap_log.RunLogWriter`
(``boundary`` per step boundary, ``cmd_vels`` and ``action`` per step), then replays them into
a fresh writer (an in-memory file) ``--repeat`` times and prints, per action and per CPU
second of this process, best of the repeats: the simulation (``execute`` + ``scan``, timed
while recording), the whole writer, and its parts: the calls (framing and packing the
records into the chunk buffer), the chunk builder's ``end()`` (message offsets, channel ids
and log times of the chunk's records) and the rest of finishing the chunks in mcap's writer
(zstd, CRC, message indexes, statistics; the summary at ``close``), then zstd and the chunk
CRC alone on the log's chunks, with the alternatives (zstd level 1, ISA-L's CRC). The
writer's share of the simulation's cost is the ratio printed. The
replay has the writer alone on the core; ``bench_sim.py`` measures it inside ``run()``.

    .venv/bin/python benchmarks/bench_writer.py [--actions 5000] [--repeat 5] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import sys
import time
from typing import Any

import numpy as np

from sim_logger import World, make_pattern
from sim_logger.mcap_log import RunLogWriter, robot_static_transforms
from sim_logger.run import run_info

SCENARIO, PATTERN = "khepera-triangle-v1", "pairs"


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
    """CPU seconds of one replay: total, finishing chunks (with close), the chunk builder's end()."""
    out = {"finish": 0.0, "end": 0.0}
    log = RunLogWriter(io.BytesIO(), setup["run_info"], scan_frame=setup["scan_frame"],
                       static_transforms=setup["static_transforms"])  # fmt: skip
    finalize, end = log._finalize_chunk, log._chunk.end

    def timed_end() -> Any:
        c = time.process_time()
        data = end()
        out["end"] += time.process_time() - c
        return data

    def timed_finalize() -> None:
        c = time.process_time()
        finalize()
        out["finish"] += time.process_time() - c

    log._chunk.end = timed_end  # type: ignore[method-assign]
    log._finalize_chunk = timed_finalize
    c0 = time.process_time()
    for name, args in calls:
        getattr(log, name)(*args)
    c = time.process_time()
    log.close()
    out["finish"] += time.process_time() - c
    out["total"] = time.process_time() - c0
    return out


def chunk_costs(calls: list[tuple[str, tuple[Any, ...]]], setup: dict[str, Any], n: int) -> None:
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actions", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--profile", action="store_true", help="then one more replay under cProfile (top 20 by own time)")
    args = ap.parse_args()
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    calls, sim, setup = record(args.actions)
    replay(calls, setup)  # one-time costs (type store, message definitions)
    runs = [replay(calls, setup) for _ in range(args.repeat)]
    best = min(runs, key=lambda r: r["total"])
    n = args.actions
    us = {k: 1e6 * v / n for k, v in best.items()}
    sim_us = 1e6 * sim / n
    print(f"{SCENARIO} {PATTERN}, {n} actions; CPU time per action, writer best of {args.repeat} "
          "(records packed by struct):")
    print(f"  simulation (timed once, while recording) {sim_us:.1f} us; writer {us['total']:.1f} us = calls {us['total'] - us['finish']:.1f} + chunk "
          f"builder end() {us['end']:.1f} + compression, CRC, indexes, summary {us['finish'] - us['end']:.1f}")
    print(f"  writer / simulation: {100 * us['total'] / sim_us:.0f} %")
    chunk_costs(calls, setup, n)
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        replay(calls, setup)
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(20)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
