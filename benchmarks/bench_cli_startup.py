"""Start-up time of the CLI (issue 18: ``revtool --help`` <= 0.4 s wall).

Times, in the same run and interleaved (so a change of machine load hits both alike),
``revtool --help`` and ``revtool <cmd> --help`` for every command against the interpreter's
own start-up ``python -c pass``, each as a fresh process; prints the median wall time of each,
the ratio to ``python -c pass``, and the median CPU time (user + sys of the child), which a
busy second core disturbs less than wall time.

``--signal-window`` (docs/reliability.md): how soon revtool's signal handler is in place,
against the whole start-up. A SIGINT before revtool's handler is installed is Python's own
business (a KeyboardInterrupt traceback from the interpreter's start-up); after it, every
signal gives the one ``error: interrupted`` line. This starts ``revtool inspect MISSING.mcap``
``--repeat`` times (it loads the command's modules, then fails at once on the missing file),
watches ``/proc/PID/status`` (SigCgt: revtool catches SIGTERM, the interpreter never does)
and prints, in the same run: the time until the handler is in, the time of the whole
command, and ``python -c pass`` for reference (medians, wall time: run it on an idle machine).

    .venv/bin/python benchmarks/bench_cli_startup.py [--repeat 15] [--commands]
    .venv/bin/python benchmarks/bench_cli_startup.py --signal-window [--repeat 15]
"""

from __future__ import annotations

import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import common

BAR_S = 0.4


def _catches_sigterm(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    line = next((x for x in status.splitlines() if x.startswith("SigCgt:")), "SigCgt: 0")
    return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))


def _watched(argv: list[str]) -> tuple[float, float]:
    """(seconds until the process catches SIGTERM, seconds of the whole process) of one fresh process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    handler = float("nan")
    while proc.poll() is None:
        if _catches_sigterm(proc.pid):
            handler = time.perf_counter() - t0
            break
        time.sleep(0.0005)
    proc.wait()
    return handler, time.perf_counter() - t0


def signal_window(bench: common.Bench) -> int:
    n = bench.repeat
    revtool = str(Path(sys.executable).with_name("revtool"))
    base = [common.process_times([sys.executable, "-c", "pass"], check=False)[0] for _ in range(n)]
    runs = [_watched([revtool, "inspect", "/nonexistent/revtool-bench.mcap"]) for _ in range(n)]
    handler = statistics.median(h for h, _ in runs)
    total = statistics.median(t for _, t in runs)
    python = statistics.median(base)
    print(f"python -c pass:                  {python * 1000:7.1f} ms (median of {n})")
    print(f"revtool inspect, handler in:     {handler * 1000:7.1f} ms  ({bench.ratio('handler_vs_python', handler, python):.2f} x python -c pass)")
    print(f"revtool inspect, whole run:      {total * 1000:7.1f} ms  ({bench.ratio('whole_vs_python', total, python):.2f} x python -c pass)")
    print(f"share of the start-up before the handler: {bench.ratio('handler_share', handler, total):.0%}")
    return bench.finish()


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=15, repeat_help="runs of each command line (median reported; default 15)")
    ap.add_argument("--commands", action="store_true", help="also time 'revtool <cmd> --help' for every command")
    ap.add_argument("--signal-window", action="store_true", help="only how soon revtool's signal handler is in (no bar)")
    bench = common.start(__file__, ap, argv, quick={"repeat": 3})
    args = bench.args
    if args.signal_window:
        return signal_window(bench)

    from revtool.cli import COMMANDS

    entry = [sys.executable, "-c", "from revtool.cli import main; main()"]
    lines = {"python -c pass": [sys.executable, "-c", "pass"], "revtool --help": [*entry, "--help"]}
    if args.commands:
        lines.update({f"revtool {c} --help": [*entry, c, "--help"] for c in COMMANDS})
    for argv_ in lines.values():  # warm the page cache and the .pyc files
        common.process_times(argv_)
    times = common.interleaved({name: lambda a=a: subprocess.run(a, check=True, stdout=subprocess.DEVNULL,
                                                                 stderr=subprocess.DEVNULL)
                                for name, a in lines.items()}, args.repeat, cpu="children")  # fmt: skip
    base_wall, base_cpu = times["python -c pass"].median_wall, times["python -c pass"].median_cpu
    print(f"{args.repeat} runs each, interleaved, median")
    print(f"{'command line':<34}{'wall s':>9}{'ratio':>8}{'cpu s':>9}{'ratio':>8}")
    for name, ts in times.items():
        wall, cpu = ts.median_wall, ts.median_cpu
        bench.record(name, {"wall_s": wall, "cpu_s": cpu, "wall_ratio": wall / base_wall, "cpu_ratio": cpu / base_cpu})
        print(f"{name:<34}{wall:9.3f}{wall / base_wall:8.2f}{cpu:9.3f}{cpu / base_cpu:8.2f}")
    help_wall = times["revtool --help"].median_wall
    ok = bench.bar("revtool --help wall s", help_wall, help_wall <= BAR_S, f"<= {BAR_S} s")
    print(f"revtool --help: {help_wall:.3f} s wall, {'meets' if ok else 'misses'} the {BAR_S} s bar "
          f"({help_wall / base_wall:.1f}x python -c pass)")
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
