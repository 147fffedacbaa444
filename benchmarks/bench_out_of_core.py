"""Logs larger than memory: peak memory of ``revtool learn`` in memory vs ``--memory-map`` (issue 31 item 2).

Simulates ``--logs`` Scitos runs (``scitos-room-v1``, pattern ``pairs``, ``--steps`` actions
each, 421 beams: the states dominate the table), then runs ``revtool learn LOGS -o MODEL``
twice, each in a fresh process: once as it is (the step table in memory) and once with
``--memory-map`` (the states in a scratch file beside the model, memory-mapped). In each
process a thread samples ``/proc/self/status`` every 5 ms; printed per run: wall seconds,
the peak RSS (``VmHWM``: every resident page, the mapped state file's included), the peak
anonymous memory (``RssAnon``: what the process holds that the kernel cannot drop; the
mapped file's pages are page cache, given back under memory pressure) and the peak of the
mapped file's resident pages (``RssFile``). The model files must be byte-identical. The
step table's size is :func:`revtool.logs.footprint.estimate`'s (the states, float64, before
and after, plus the per-step arrays); the ratios are against it and between the two runs.

    .venv/bin/python benchmarks/bench_out_of_core.py [--logs 8] [--steps 5000]
    .venv/bin/python benchmarks/bench_out_of_core.py --quick     # 2 logs of 500 steps
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import common

MIB = 1 << 20
FIELDS = ("VmHWM", "RssAnon", "RssFile")


def status() -> dict[str, int]:
    """The fields of /proc/self/status in :data:`FIELDS`, in bytes."""
    return common.proc_status(FIELDS)


def child(args: list[str]) -> None:
    """In the measured process: ``revtool ARGS`` with a sampler thread; prints one JSON line."""
    from revtool.cli import main

    peak = {k: 0 for k in FIELDS}
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            for k, v in status().items():
                peak[k] = max(peak[k], v)
            time.sleep(0.005)

    thread = threading.Thread(target=sample, daemon=True)
    start = status()  # the interpreter with revtool's CLI imported, before the command
    t = time.perf_counter()
    thread.start()
    code = main(args)
    wall = time.perf_counter() - t
    stop.set()
    thread.join()
    for k, v in status().items():
        peak[k] = max(peak[k], v)
    print(json.dumps({"code": code, "wall": wall, **peak, "start_anon": start["RssAnon"]}))


def simulate(folder: Path, logs: int, steps: int) -> list[Path]:
    from joblib import Parallel, delayed

    from sim_logger import run

    paths = [folder / f"scitos-{steps}-s{seed}.mcap" for seed in range(1, logs + 1)]
    todo = [(seed, p) for seed, p in enumerate(paths, 1) if not p.exists()]
    Parallel(n_jobs=2)(delayed(run)("scitos-room-v1", "pairs", steps, seed, p) for seed, p in todo)
    return paths


def measure(paths: list[Path], model: Path, extra: list[str]) -> dict[str, float]:
    cmd = [sys.executable, __file__, "--child", "learn", *map(str, paths), "-o", str(model), "-q", "--force", *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr}")
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    if result["code"] != 0:
        raise SystemExit(f"learn exited {result['code']}: {done.stderr}")
    return result


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(sys.argv[2:])
        return 0
    ap = common.parser(__doc__, repeat=None)
    ap.add_argument("--logs", type=int, default=8, help="simulated logs (default 8)")
    ap.add_argument("--steps", type=int, default=5000, help="actions per log (default 5000)")
    bench = common.start(__file__, ap, quick={"logs": 2, "steps": 500})
    args = bench.args
    from revtool.logs.footprint import estimate

    with bench.folder() as folder:
        paths = simulate(folder, args.logs, args.steps)
        fp = estimate(paths)
        table = fp.table_bytes
        size = sum(p.stat().st_size for p in paths)
        print(f"{len(paths)} logs, {size / MIB:.0f} MiB; step table {table / MIB:.0f} MiB "
              f"({fp.steps} steps x {fp.channels} channels; states {fp.state_bytes / MIB:.0f} MiB)")
        runs = {}
        for name, extra in (("in memory", []), ("--memory-map", ["--memory-map"])):
            model = folder / f"{'mapped' if extra else 'plain'}.rmodel"
            r = runs[name] = measure(paths, model, extra)
            print(f"  {name:13s} {r['wall']:6.1f} s; peak RSS {r['VmHWM'] / MIB:6.0f} MiB ({r['VmHWM'] / table:.2f}x the table), "
                  f"anonymous {r['RssAnon'] / MIB:6.0f} MiB ({r['RssAnon'] / table:.2f}x), mapped file {r['RssFile'] / MIB:5.0f} MiB")
        same = (folder / "plain.rmodel").read_bytes() == (folder / "mapped.rmodel").read_bytes()
        scratch = sorted(p.name for p in folder.iterdir() if p.name.startswith(".revtool-scratch-"))
        print(f"  same model file: {same}; scratch folders left: {len(scratch)}")
        for name, r in runs.items():
            grew = r["RssAnon"] - r["start_anon"]
            print(f"  {name:13s} anonymous memory above the process's start ({r['start_anon'] / MIB:.0f} MiB): "
                  f"{grew / MIB:.0f} MiB ({grew / table:.2f}x the table)")
        a, b = runs["in memory"], runs["--memory-map"]
        grew_a, grew_b = a["RssAnon"] - a["start_anon"], b["RssAnon"] - b["start_anon"]
        print(f"  --memory-map / in memory: peak RSS {b['VmHWM'] / a['VmHWM']:.2f}x, anonymous {b['RssAnon'] / a['RssAnon']:.2f}x "
              f"({grew_b / grew_a:.2f}x above the start), time {b['wall'] / a['wall']:.2f}x")
        bench.record("table_bytes", table)
        bench.record("steps", fp.steps)
        bench.record("channels", fp.channels)
        bench.record("runs", runs)
        bench.record("same_model", same)
        bench.ratio("anonymous_ratio", b["RssAnon"], a["RssAnon"])
        bench.ratio("peak_rss_ratio", b["VmHWM"], a["VmHWM"])
        bench.ratio("anonymous_growth_ratio", grew_b, grew_a)
    return bench.finish(same and not scratch)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    sys.exit(main())
