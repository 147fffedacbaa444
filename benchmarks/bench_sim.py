"""Simulator throughput: actions per second per core, logging's share, and 2 workers over 1.

    .venv/bin/python benchmarks/bench_sim.py [--quick] [--repeat 5]
    .venv/bin/python benchmarks/bench_sim.py --split    # where a logged run's time goes

For each scenario: the simulator alone (``World.execute`` + ``World.scan`` per action, one
process = one core) and the full ``run()`` including MCAP logging, both per CPU second of
this process (robust to other processes sharing the cores) and per wall second.

The logging share: logged actions per CPU second against simulated actions per CPU second
on Khepera, measured inside each logged run: ``World.execute`` and ``World.scan`` timed where
the run calls them, their share of the run's CPU time (both sides the same actions at the
same moment; everything else, the pattern, the writer, the run's bookkeeping and the timers,
counts against it); median of ``--repeat`` runs; printed, with no bar. Beside it, the same
with a writer that writes nothing (the ceiling of that share), with the cost of one read of the CPU clock. For comparison only, the ratio of separate
loops, interleaved, best of ``--repeat`` each: on this machine, whose speed drifts (the same
logged run took 263-352 us per action within one invocation), it swings by 10-20 points
between runs of the same code, and its simulated loop draws its actions ahead and records
no cmd_vel. Interleaved with the separate loops, the
same ``run()`` with its MCAP writer replaced by one that writes nothing ("unlogged": pattern,
simulation, scans, the run's summary statistics and file handling, no messages): logged /
unlogged is the writer's own cost, unlogged / simulated the most that ratio could read with a
writer that cost nothing; and the same run written with uncompressed chunks (other bytes: the
price of zstd, printed for comparison only). Then the same two logged
runs made one after the other (1 worker) and with ``revtool collect``'s joblib executor
(2 workers), in the same process; the loky pool is warmed up first so process start-up is
not counted. Bars (issue 3): >= 10^4 actions/s/core on khepera-triangle-v1, >= 1.8x with 2
workers. The machine's load changes all of these; ``os.getloadavg()`` is printed.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import math
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import common
import numpy as np
from common import timed_parts

from sim_logger import World, make_pattern, run

RUN_MODULE = importlib.import_module("sim_logger.run")  # the module (``sim_logger.run`` is also the function)

SCENARIOS = [
    ("khepera-triangle-v1", "pairs", 20_000),
    ("scitos-box-v1", "pairs", 10_000),
    ("scitos-room-v1", "continuous", 1_000),
    ("coverage-room-v1", "random", 2_000),
]


def sim_rate(sid: str, pattern: str, n: int, seed: int = 1) -> tuple[float, float]:
    """(actions per wall second, actions per CPU second of this process) of the bare simulator."""
    world = World(sid, seed=seed, record_cmd_vel=False)
    pat = make_pattern(pattern, world.scenario, np.random.default_rng(seed))
    actions = [pat.next_action() for _ in range(n)]
    t, c = time.perf_counter(), time.process_time()
    for a in actions:
        world.execute(a)
        world.scan()
    return n / (time.perf_counter() - t), n / (time.process_time() - c)


def logged_rate(sid: str, pattern: str, n: int, out: Path) -> tuple[float, float]:
    """(actions per wall second, actions per CPU second) of ``run()`` writing the log file."""
    c = time.process_time()
    s = run(sid, pattern, n, 1, out, force=True)
    return n / s.seconds, n / (time.process_time() - c)


class NullWriter:
    """Stands in for ``RunLogWriter`` in :func:`unlogged_rate`: takes every message, writes none."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        pass

    def __enter__(self) -> NullWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def boundary(self, *args: object) -> None:
        pass

    def cmd_vels(self, *args: object) -> None:
        pass

    def action(self, *args: object) -> None:
        pass


@contextlib.contextmanager
def writer_in_place(writer: object) -> Iterator[None]:
    """``run()`` writes with ``writer`` instead of ``RunLogWriter`` within the block."""
    real = RUN_MODULE.RunLogWriter
    RUN_MODULE.RunLogWriter = writer
    try:
        yield
    finally:
        RUN_MODULE.RunLogWriter = real


def rate_with(writer: object, sid: str, pattern: str, n: int, out: Path) -> float:
    """Actions per CPU second of ``run()`` with ``writer`` in place of ``RunLogWriter``."""
    with writer_in_place(writer):
        return logged_rate(sid, pattern, n, out)[1]


def logging_share(n: int, repeat: int, tmp: Path) -> dict[str, float]:
    """Best-of-``repeat`` actions per CPU second on Khepera, interleaved: simulated, unlogged
    (:class:`NullWriter`), logged, and logged with uncompressed chunks (other bytes: not what
    ``run()`` writes, only the price of zstd)."""
    sid, pattern = "khepera-triangle-v1", "pairs"
    run(sid, pattern, 50, 1, tmp / "warm.mcap", force=True)  # one-time costs (type store, definitions)
    uncompressed = functools.partial(RUN_MODULE.RunLogWriter, compression="none")
    rates = common.interleaved({"sim": lambda: sim_rate(sid, pattern, n)[1],
                                "null": lambda: rate_with(NullWriter, sid, pattern, n, tmp / "null.mcap"),
                                "log": lambda: logged_rate(sid, pattern, n, tmp / "share.mcap")[1],
                                "none": lambda: rate_with(uncompressed, sid, pattern, n, tmp / "none.mcap")}, repeat)
    return {k: max(v.results) for k, v in rates.items()}  # each call measures its own rate


def timed_runs(n: int, repeat: int, path: Path, parts: list[tuple[Any, str, str]], clock: Any = time.process_time
               ) -> Iterator[tuple[float, dict[str, float]]]:
    """(``clock`` s of the run, of each part) of ``repeat`` logged Khepera runs of ``n`` actions."""
    with timed_parts(parts, clock) as spent:
        for _ in range(repeat):
            spent.clear()
            c = clock()
            run("khepera-triangle-v1", "pairs", n, 1, path, force=True)
            yield clock() - c, dict(spent)


SIMULATION = [(World, "execute", "simulation"), (World, "scan", "simulation")]


def in_run_share(n: int, repeat: int, tmp: Path) -> list[tuple[float, float]]:
    """(CPU s per action of the logged run, the share of it spent in ``World.execute`` +
    ``World.scan``) for ``repeat`` logged Khepera runs: the simulation timed inside the very
    run that logs it (the same actions, the same physics, the same moment of this noisy
    machine), the CPU clock read around each call. Everything else — the pattern, the
    writer, the run's bookkeeping and the timers themselves — counts as not simulation."""
    return [(total / n, spent["simulation"] / total) for total, spent in timed_runs(n, repeat, tmp / "inrun.mcap", SIMULATION)]


def in_run_share_unlogged(n: int, repeat: int, tmp: Path) -> list[tuple[float, float]]:
    """:func:`in_run_share` with :class:`NullWriter` in place of the MCAP writer: the most the
    in-run share can read with a writer that cost nothing (the pattern, the scan statistics,
    the loop and the timers stay)."""
    with writer_in_place(NullWriter):
        return in_run_share(n, repeat, tmp)


def clock_read_us(clock: Any = time.process_time, k: int = 20_000) -> float:
    """Microseconds one read of ``clock`` costs (the CPU clock is a system call on this VM)."""
    best = math.inf
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(k):
            clock()
        best = min(best, time.perf_counter() - t)
    return 1e6 * best / k


def in_run_split(n: int, repeat: int, tmp: Path) -> None:
    """``--split``: where a logged Khepera run's time goes, each part timed where ``run()``
    calls it (the simulation, the writer's calls, the pattern; "the rest": the loop itself,
    the scan statistics, file handling and the timers around the parts). Wall time
    (``time.perf_counter``, a tenth of a microsecond a read): on this VM a read of the CPU
    clock costs about 2 us, which the 16 reads per action would add to the parts they time;
    on an idle machine wall time is the CPU time of this process."""
    import sim_logger.mcap_log as log_mod
    import sim_logger.patterns as pattern_mod

    parts = [*SIMULATION, (log_mod.RunLogWriter, "boundary", "writer: boundary"),
             (log_mod.RunLogWriter, "cmd_vels", "writer: cmd_vels"), (log_mod.RunLogWriter, "action", "writer: action"),
             (log_mod.RunLogWriter, "close", "writer: close"), (pattern_mod.Pairs, "next_action", "pattern")]  # fmt: skip
    for total, spent in timed_runs(n, repeat, tmp / "split.mcap", parts, clock=time.perf_counter):
        rest = total - sum(spent.values())
        print(f"  {1e6 * total / n:.0f} us per action: "
              + ", ".join(f"{k} {1e6 * v / n:.1f}" for k, v in sorted(spent.items(), key=lambda kv: -kv[1]))
              + f", the rest {1e6 * rest / n:.1f}")


def _job(sid: str, pattern: str, n: int, seed: int, path: str) -> float:
    """CPU seconds of one logged run (in whichever process runs it)."""
    c = time.process_time()
    run(sid, pattern, n, seed, path, force=True)
    return time.process_time() - c


def scaling(sid: str, pattern: str, n: int, tmp: Path) -> tuple[float, float, float, float]:
    """(wall 1 worker, wall 2 workers, CPU s per run 1 worker, CPU s per run 2 workers)."""
    from joblib import Parallel, delayed

    par = Parallel(n_jobs=2)
    par(delayed(_job)(sid, pattern, 50, s, str(tmp / f"warm{s}.mcap")) for s in (0, 1))  # warm the pool
    t = time.perf_counter()
    cpu1 = [_job(sid, pattern, n, s, str(tmp / f"seq{s}.mcap")) for s in (0, 1)]
    t1 = time.perf_counter() - t
    t = time.perf_counter()
    cpu2 = par(delayed(_job)(sid, pattern, n, s, str(tmp / f"par{s}.mcap")) for s in (0, 1))
    t2 = time.perf_counter() - t
    return t1, t2, sum(cpu1) / 2, sum(cpu2) / 2


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=5, repeat_help="interleaved repetitions of the logging-share measurement (default 5)")
    ap.add_argument("--split", action="store_true", help="only where a logged Khepera run's CPU goes, part by part (no bar)")
    bench = common.start(__file__, ap, argv)  # --quick: a tenth of the actions (below)
    args = bench.args
    scale = 0.1 if args.quick else 1.0
    if args.split:
        with bench.folder() as tmp:
            run("khepera-triangle-v1", "pairs", 50, 1, tmp / "warm.mcap", force=True)
            n = max(500, int(5000 * scale))
            print(f"khepera-triangle-v1, {n} actions:")
            in_run_split(n, args.repeat, tmp)
        return bench.finish()
    print("sim = World.execute + scan; per wall second and per CPU second of the process (= per core,")
    print("robust to other processes sharing the cores); logged = run() writing the MCAP log (wall).")
    print(f"{'scenario':22s} {'pattern':11s} {'actions':>8s} {'sim act/s':>10s} {'sim act/s/cpu':>14s} "
          f"{'logged act/s':>13s} {'logged act/s/cpu':>17s}")
    ok = True
    with bench.folder() as tmp:
        rates = {}
        for sid, pattern, n in SCENARIOS:
            n = max(200, int(n * scale))
            r, rc = sim_rate(sid, pattern, n)
            lr, lrc = logged_rate(sid, pattern, max(200, n // 4), tmp / f"{sid}.mcap")
            rates[sid] = (r, rc)
            bench.record(f"{sid} actions per CPU s", {"simulated": rc, "logged": lrc})
            print(f"{sid:22s} {pattern:11s} {n:8d} {r:10.0f} {rc:14.0f} {lr:13.0f} {lrc:17.0f}")
        r, rc = rates["khepera-triangle-v1"]
        bar = bench.bar("khepera-triangle-v1 actions per CPU s", rc, rc >= 1e4, ">= 10^4")
        ok &= bar
        print(f"bar: khepera-triangle-v1 >= 10^4 actions/s/core: {rc:.0f} per CPU second ({r:.0f} per wall second) "
              f"-> {'PASS' if bar else 'FAIL'}")
        n = max(500, int(5_000 * scale))
        share_rates = logging_share(n, args.repeat, tmp)
        sim_c, null_c, log_c = share_rates["sim"], share_rates["null"], share_rates["log"]
        share = bench.ratio("separate loops: logged / simulated", log_c, sim_c)
        bench.ratio("logged / unlogged", log_c, null_c)
        bench.ratio("unlogged / simulated", null_c, sim_c)
        print(f"khepera-triangle-v1, {n} actions, best of {args.repeat} interleaved: simulated {sim_c:.0f}/CPU s, "
              f"unlogged run() {null_c:.0f}/CPU s, logged {log_c:.0f}/CPU s")
        print(f"  per action: simulation {1e6 / sim_c:.0f} us, the rest of run() {1e6 / null_c - 1e6 / sim_c:.0f} us, "
              f"the MCAP writer {1e6 / log_c - 1e6 / null_c:.0f} us; logged / unlogged {100 * log_c / null_c:.0f} %, "
              f"unlogged / simulated {100 * null_c / sim_c:.0f} % (the bar's ceiling with a writer that cost nothing)")
        print(f"  uncompressed chunks (other bytes, not an option: the logs must stay as they are): {share_rates['none']:.0f}/CPU s, "
              f"{100 * share_rates['none'] / sim_c:.0f} % of simulated")
        print(f"  separate loops: logged / simulated {100 * share:.0f} % (not the bar: these loops drift with this machine's "
              "speed, and the simulated one records no cmd_vel and draws its actions ahead)")
        inrun = in_run_share(n, args.repeat, tmp)
        median = bench.record("in-run simulated share, median", sorted(x[1] for x in inrun)[len(inrun) // 2])
        print(f"logged share of simulated actions per CPU second, the simulation timed inside each logged run "
              f"({args.repeat} runs of {n} actions: the same actions at the same moment): run "
              f"{', '.join(f'{1e6 * x[0]:.0f}' for x in inrun)} us per action, simulated share "
              f"{', '.join(f'{100 * x[1]:.1f}' for x in inrun)} %, median {100 * median:.1f} % (no bar)")
        null = in_run_share_unlogged(n, args.repeat, tmp)
        print(f"  the same with a writer that writes nothing (the ceiling): run {', '.join(f'{1e6 * x[0]:.0f}' for x in null)} "
              f"us per action, simulated share {', '.join(f'{100 * x[1]:.1f}' for x in null)} %; one read of the CPU clock "
              f"costs {clock_read_us():.2f} us here (4 reads per action, about half of them inside the simulation's time)")
        n = max(500, int(8_000 * scale))
        t1, t2, c1, c2 = scaling("khepera-triangle-v1", "pairs", n, tmp)
        speedup = bench.ratio("2 workers / 1", t1, t2)
        bar = bench.bar("speed-up of 2 workers over 1", speedup, speedup >= 1.8, ">= 1.8x")
        ok &= bar
        print(f"2 runs x {n} logged khepera actions: 1 worker {t1:.2f} s, 2 workers {t2:.2f} s (wall)")
        print(f"CPU seconds per run: 1 worker {c1:.2f}, 2 workers {c2:.2f} -> work efficiency {c1 / c2:.2f} "
              f"(speed-up on 2 free cores <= {2 * c1 / c2:.2f}x)")
        print(f"bar: speed-up of 2 workers over 1 >= 1.8x: {speedup:.2f}x -> {'PASS' if bar else 'FAIL'}"
              + ("" if bar else " (needs 2 free cores: see the load average)"))
    return bench.finish(ok)


if __name__ == "__main__":
    sys.exit(main())
