"""How soon revtool's signal handler is in place, against the whole start-up (docs/reliability.md).

A SIGINT before revtool's handler is installed is Python's own business (a KeyboardInterrupt
traceback from the interpreter's start-up); after it, every signal gives the one
``error: interrupted`` line. This starts ``revtool inspect MISSING.mcap`` N times (it loads
the command's modules, then fails at once on the missing file), watches
``/proc/PID/status`` (SigCgt: revtool catches SIGTERM, the interpreter never does) and
prints, in the same run: the time until the handler is in, the time of the whole command,
and ``python -c pass`` for reference (medians, wall time: run it on an idle machine).

    python benchmarks/bench_signal_window.py [N]
"""

from __future__ import annotations

import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

REVTOOL = str(Path(sys.executable).with_name("revtool"))


def _catches_sigterm(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    line = next((x for x in status.splitlines() if x.startswith("SigCgt:")), "SigCgt: 0")
    return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))


def _one(argv: list[str], watch: bool) -> tuple[float, float]:
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    handler = float("nan")
    while watch and proc.poll() is None:
        if _catches_sigterm(proc.pid):
            handler = time.perf_counter() - t0
            break
        time.sleep(0.0005)
    proc.wait()
    return handler, time.perf_counter() - t0


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 15
    base = [_one([sys.executable, "-c", "pass"], watch=False)[1] for _ in range(n)]
    runs = [_one([REVTOOL, "inspect", "/nonexistent/revtool-bench.mcap"], watch=True) for _ in range(n)]
    handler = statistics.median(h for h, _ in runs)
    total = statistics.median(t for _, t in runs)
    python = statistics.median(base)
    print(f"python -c pass:                  {python * 1000:7.1f} ms (median of {n})")
    print(f"revtool inspect, handler in:     {handler * 1000:7.1f} ms  ({handler / python:.2f} x python -c pass)")
    print(f"revtool inspect, whole run:      {total * 1000:7.1f} ms  ({total / python:.2f} x python -c pass)")
    print(f"share of the start-up before the handler: {handler / total:.0%}")


if __name__ == "__main__":
    main()
