"""Reading throughput: StepTable construction vs rosbags' raw AnyReader iteration (docs/benchmarks.md).

Writes a revtool log of 10^5 LaserScan messages of 421 beams (the Scitos G5 large-room
laser) plus one /revtool/action per step (156 MB MCAP), then, in the same run, times

  raw    iterating ``AnyReader.messages()`` over every message (no decoding at all), and
  table  ``revtool.logs.read_steps`` (the MCAP fast path: chunks, decoding, states, table),

interleaved, best of ``--repeat`` each, in ``--runs`` consecutive runs, and prints the ratio
raw / table in wall time and in CPU time of this process (all its threads: the cost on one
core, what "single-threaded" means here). The fast path decodes on one thread. The SHA-256
of the file is not part of reading: the table's sources compute it when provenance first
asks (``SourceFile.sha256``, e.g. ``learn`` writing a model file); its CPU cost alone is
measured, and the ratio with it added (what ``learn`` pays to read and record a log) is
printed beside the bar's ratio. The same log converted with rosbags to a ROS 1 bag
and a ROS 2 .db3 bag (``--other-messages`` scans, read by rosbags' deserialization path)
gives the ratios of those formats. Every table is checked against the arrays written.

Bar (issue 18): MCAP table >= 1.5x raw iteration, single-threaded (the CPU ratio), in each
of three consecutive runs.

    .venv/bin/python benchmarks/bench_read.py [--messages 100000] [--beams 421] [--repeat 3] [--runs 3]
    .venv/bin/python benchmarks/bench_read.py --stages      # where one read's CPU goes (cProfile)
    .venv/bin/python benchmarks/bench_read.py --alloc       # the state array: np.empty vs StateArray
    .venv/bin/python benchmarks/bench_read.py --quick       # 2000 scans, 500 in the copies, 1 run
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

import common
import numpy as np
from rosbags.convert.converter import convert
from rosbags.highlevel import AnyReader

from revtool.core.digests import sha256_file
from revtool.logs import read_steps
from revtool.logs.messages import StateArray, alloc_states
from sim_logger.mcap_log import RunLogWriter

BAR = 1.5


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


def raw_iteration(path: Path) -> None:
    with AnyReader([path]) as reader:
        for _ in reader.messages():
            pass


def chunks(path: Path) -> None:
    """Decompress every chunk and check its CRC: the work no reader of the file avoids."""
    import zlib

    import zstandard
    from mcap.reader import make_reader

    files = sorted(path.rglob("*.mcap")) if path.is_dir() else [path]
    for f in files:
        if f.suffix != ".mcap":
            continue
        with f.open("rb") as fh:
            data = fh.read()
            fh.seek(0)
            summary = make_reader(fh).get_summary()
        for ci in summary.chunk_indexes if summary else []:
            head = ci.chunk_start_offset + 9 + 8 + 8 + 8
            crc = int.from_bytes(data[head : head + 4], "little")
            start = head + 4 + 4 + len(ci.compression) + 8
            raw = data[start : start + ci.compressed_size]
            if ci.compression == "zstd":
                raw = zstandard.ZstdDecompressor().decompress(raw, max_output_size=ci.uncompressed_size)
            assert not crc or zlib.crc32(raw) == crc


def sha256(path: Path) -> None:
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        hashlib.sha256(f.read_bytes()).hexdigest()


def states(scans: np.ndarray) -> None:
    """The table's float64 state array filled from the decoded float32 ranges (its pages
    faulted in): what any reader that returns these states pays, whatever the file."""
    out = alloc_states(*scans.shape)
    out[...] = scans


def allocations(path: Path, repeat: int, scans: np.ndarray, batch: int = 540) -> None:
    """``--alloc``: the state array filled batch by batch (``batch`` rows: one chunk's scans
    here) when ``np.empty`` allocated it (transparent huge pages, faulted in as written) and
    when a ``StateArray`` did (the reader's: each batch's pages faulted in by one call first),
    each right after a raw iteration, as in the interleaved runs; CPU seconds (user + kernel)."""
    def fill(prepare: object, out: np.ndarray) -> None:
        for k in range(0, len(scans), batch):
            prepare(k, min(batch, len(scans) - k))  # type: ignore[operator]
            out[k : k + batch] = scans[k : k + batch]

    got: dict[str, list[float]] = {"np.empty": [], "StateArray": []}
    for _ in range(repeat):
        for name in got:
            raw_iteration(path)
            a = os.times()
            if name == "np.empty":
                fill(lambda k, m: None, np.empty(scans.shape, np.float64))
            else:
                st = StateArray(*scans.shape)
                fill(st.prepare, st.array)
            b = os.times()
            got[name].append(b.user - a.user + b.system - a.system)
    for name, v in got.items():
        print(f"state array {scans.shape[0]} x {scans.shape[1]} float64 by {name}, filled {batch} rows at a time right after "
              f"a raw iteration: {', '.join(f'{x:.2f}' for x in v)} s CPU (best {min(v):.2f})")


def check(path: Path, scans: np.ndarray) -> None:
    tab = read_steps(path)
    assert len(tab) == len(scans) - 1, (path, len(tab))
    np.testing.assert_array_equal(tab.state_before, scans[:-1].astype(np.float64))
    np.testing.assert_array_equal(tab.state_after, scans[1:].astype(np.float64))
    assert tab.sources[0].sha256 == sha256_file(path), path  # computed on first use, the file's


def compare(path: Path, repeat: int, scans: np.ndarray) -> dict[str, float]:
    """Interleaved raw / table / SHA-256 / chunk / state-array timings, best of ``repeat`` each."""
    t = common.interleaved({"raw": lambda: raw_iteration(path), "table": lambda: read_steps(path), "sha": lambda: sha256(path),
                            "chunks": lambda: chunks(path), "states": lambda: states(scans)}, repeat)  # fmt: skip
    return {"raw_wall": t["raw"].best_wall, "raw_cpu": t["raw"].best_cpu, "table_wall": t["table"].best_wall,
            "table_cpu": t["table"].best_cpu, "sha_cpu": t["sha"].best_cpu, "chunks_cpu": t["chunks"].best_cpu,
            "states_cpu": t["states"].best_cpu}  # fmt: skip


def report(label: str, n_msgs: int, b: dict[str, float]) -> tuple[float, float]:
    wall, cpu = b["raw_wall"] / b["table_wall"], b["raw_cpu"] / b["table_cpu"]
    print(f"{label}: raw AnyReader {b['raw_wall']:.2f} s wall / {b['raw_cpu']:.2f} s CPU ({n_msgs / b['raw_wall']:,.0f} msg/s); "
          f"StepTable {b['table_wall']:.2f} s wall / {b['table_cpu']:.2f} s CPU")
    print(f"  ratio raw / table: wall {wall:.2f}, CPU {cpu:.2f}; CPU with the sources' SHA-256 added "
          f"(read + provenance, as learn pays) {b['raw_cpu'] / (b['table_cpu'] + b['sha_cpu']):.2f}")  # fmt: skip
    if b["chunks_cpu"] > 0.001:
        floor = b["chunks_cpu"] + b["states_cpu"]
        print(f"  alone: SHA-256 of the file {b['sha_cpu']:.2f} s CPU; decompressing + CRC-checking the chunks "
              f"{b['chunks_cpu']:.2f} s CPU and the float64 state array {b['states_cpu']:.2f} s CPU, so the CPU ratio "
              f"can be at most raw / (these two) = {b['raw_cpu'] / floor:.2f}; the table's own decoding and checks "
              f"{max(b['table_cpu'] - floor, 0.0):.2f} s CPU")
    return wall, cpu


def stages(path: Path, repeat: int, top: int = 8) -> None:
    """Where the CPU of ``read_steps(path)`` goes (``--stages``), one read after another (first
    alone, then each right after a raw iteration, as in the interleaved runs): the read's user
    and kernel time, then, from a second read of the same moment under cProfile (which slows
    Python code more than the C it calls), the revtool functions with the most time of their
    own, and that time's share of the profiled read's total, by module."""
    import cProfile
    import pstats

    for i in range(repeat + 1):
        when = "alone"
        if i:
            _, _, raw_cpu = common.timed(lambda: raw_iteration(path))
            when = f"right after a raw iteration of {raw_cpu:.2f} s CPU"
        a = os.times()
        read_steps(path)
        b = os.times()
        prof = cProfile.Profile()
        prof.enable()
        read_steps(path)
        prof.disable()
        stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
        total = sum(tt for _, _, tt, _, _ in stats.values())
        own = sorted(((tt, f"{Path(file).stem}.{name}") for (file, _, name), (_, _, tt, _, _) in stats.items()
                      if f"{os.sep}revtool{os.sep}" in file), reverse=True)  # fmt: skip
        modules: dict[str, float] = {}
        for (file, _, _), (_, _, tt, _, _) in stats.items():
            key = Path(file).stem if f"{os.sep}revtool{os.sep}" in file else "outside revtool (numpy, zstd, rosbags, ...)"
            modules[key] = modules.get(key, 0.0) + tt
        print(f"one read ({when}): user {b.user - a.user:.2f} s, kernel {b.system - a.system:.2f} s; profiled {total:.2f} s, "
              "own time: " + ", ".join(f"{name} {tt:.2f}" for tt, name in own[:top]))
        shares = sorted(modules.items(), key=lambda kv: -kv[1])[:top]
        print("  by module: " + ", ".join(f"{k} {100 * v / total:.0f} %" for k, v in shares))


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=3, repeat_help="best of this many interleaved timings per run (default 3)")
    ap.add_argument("--messages", type=int, default=100_000)
    ap.add_argument("--beams", type=int, default=421)
    ap.add_argument("--runs", type=int, default=3, help="consecutive runs, each must pass")
    ap.add_argument("--other-messages", type=int, default=20_000, help="scans in the ROS 1 / .db3 copies (0: skip them)")
    ap.add_argument("--stages", action="store_true", help="only where the CPU of one table read goes (no bar)")
    ap.add_argument("--alloc", action="store_true", help="only the state array's fill: np.empty vs StateArray (no bar)")
    bench = common.start(__file__, ap, argv, quick={"messages": 2000, "other_messages": 500, "runs": 1, "repeat": 1})
    args = bench.args
    ok = True
    with bench.folder() as tmp:
        path = tmp / "bench.mcap"
        scans, t_write, _ = common.timed(lambda: write(path, args.messages, args.beams))
        print(f"wrote {args.messages} LaserScan x {args.beams} beams + {args.messages - 1} ActionStep: "
              f"{path.stat().st_size / 1e6:.0f} MB in {t_write:.1f} s")  # fmt: skip
        check(path, scans)
        if args.stages:
            stages(path, args.repeat)
            return bench.finish()
        if args.alloc:
            allocations(path, args.repeat, scans)
            return bench.finish()
        n_msgs = 2 * args.messages
        for run in range(args.runs):
            _, cpu = report(f"run {run + 1} MCAP (fast path)", n_msgs, compare(path, args.repeat, scans))
            passed = bench.bar(f"run {run + 1}: CPU ratio raw / table", cpu, cpu >= BAR, f">= {BAR}")
            ok &= passed
            print(f"  bar: CPU ratio >= {BAR}: {'PASS' if passed else 'FAIL'}")
        if args.other_messages:
            small = tmp / "small.mcap"
            scans = write(small, args.other_messages, args.beams)
            for name, dst, storage in (("ROS 1 .bag", tmp / "small.bag", "mcap"), (".db3", tmp / "small_db3", "sqlite3")):
                if dst.is_dir():  # from an earlier run into the same --out folder: convert writes new files only
                    shutil.rmtree(dst)
                dst.unlink(missing_ok=True)
                convert([small], dst, storage, 9, None, "file", None, None, [], [], [], [])
                check(dst, scans)
                _, cpu = report(f"{name} ({args.other_messages} scans, rosbags path)", 2 * args.other_messages,
                                compare(dst, args.repeat, scans))
                bench.record(f"{name}: CPU ratio raw / table", cpu)
            _, cpu = report(f"MCAP ({args.other_messages} scans, the same log, fast path)", 2 * args.other_messages,
                            compare(small, args.repeat, scans))  # fmt: skip
            bench.record("MCAP small: CPU ratio raw / table", cpu)
    return bench.finish(ok)


if __name__ == "__main__":
    sys.exit(main())
