"""What every benchmark script shares (imported as ``common``: the scripts' folder is first
on ``sys.path`` when one of them runs).

- **Arguments**: :func:`parser` gives every script the standard ones — ``--quick`` (the
  script's smallest settings: a smoke run, no timing conclusions), ``--repeat N`` (best of /
  median of N, where the script repeats a measurement), ``--out DIR`` (the output folder:
  the logs and files the script writes stay there; without it a temporary folder is used
  and removed) and ``--json`` (also write the results as JSON, ``OUT/<script>.json``, or
  ``benchmarks/out/<script>.json`` without ``--out``) — and the script adds its own on top.
- **The run**: :func:`start` parses them, applies ``--quick`` to the options left at their
  defaults and prints the machine line (cores, load average, Python and numpy versions,
  date); the :class:`Bench` it returns gives the output folder (:meth:`Bench.folder`),
  records results (:meth:`Bench.record`, :meth:`Bench.ratio`, :meth:`Bench.bar`) and, at
  the end, prints the load average after and writes the JSON (:meth:`Bench.finish`).
- **Timers**: :func:`timed` (wall and CPU seconds of one call: this process's CPU, all its
  threads, or its children's for a subprocess), :func:`repeat` (the same call N times),
  :func:`interleaved` (A/B/... one after the other in each round, so that a change of the
  machine's load hits every side alike) — each returning :class:`Times` (best of, median
  of) — :func:`process_times` (a fresh process: wall and child CPU) and
  :func:`timed_parts` (methods timed where a run calls them).

A ratio is only printed against a reference measured in the same run, on this machine.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import datetime
import json
import math
import os
import platform
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BENCHMARKS = Path(__file__).resolve().parent
ROOT = BENCHMARKS.parent
DEFAULT_OUT = BENCHMARKS / "out"  # where --json goes without --out (git-ignored)
PAGE_RESULTS = BENCHMARKS / "results"  # docs/benchmarks.md's sources (make_benchmarks_page.py): never written here

# -- the machine ---------------------------------------------------------------------------


def load_average() -> tuple[float, float, float] | None:
    """The 1-, 5- and 15-minute load averages (None where the OS has none)."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        return None
    return round(one, 2), round(five, 2), round(fifteen, 2)


def usable_cores() -> int:
    """Cores this process may run on (its affinity mask; else the machine's count)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def machine() -> dict[str, Any]:
    """What the numbers were measured on: cores, load average, Python, numpy, date (UTC)."""
    import numpy as np

    return {"cores": os.cpu_count(), "usable_cores": usable_cores(), "load_average": load_average(),
            "python": platform.python_version(), "numpy": np.__version__,
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")}  # fmt: skip


def fmt_load(load: Sequence[float] | None) -> str:
    return "n/a" if load is None else " ".join(f"{x:.2f}" for x in load)


def machine_line(info: Mapping[str, Any] | None = None) -> str:
    """``machine: 2 cores (2 usable), load average 0.52 0.40 0.31, Python 3.11.9, numpy 2.4.0, 2025-12-17 01:00 UTC``."""
    m = machine() if info is None else info
    return (f"machine: {m['cores']} cores ({m['usable_cores']} usable), load average {fmt_load(m['load_average'])}, "
            f"Python {m['python']}, numpy {m['numpy']}, {m['date']}")  # fmt: skip


# -- arguments and the run -----------------------------------------------------------------


def parser(doc: str | None, *, repeat: int | None = 1, repeat_help: str | None = None, out_default: Path | None = None,
           description: str | None = None) -> argparse.ArgumentParser:
    """An argument parser with the standard arguments; the script adds its own to it.

    ``doc`` is the script's docstring (its first paragraph is the description, the rest the
    epilog of ``--help``); ``repeat`` the default of ``--repeat`` (None: the script repeats
    nothing and has no ``--repeat``); ``out_default`` the output folder when ``--out`` is not
    given (None: a temporary folder)."""
    text = doc or ""
    head, _, rest = text.strip().partition("\n\n")
    ap = argparse.ArgumentParser(description=description or head.replace("\n", " "), epilog=rest or None,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    std = ap.add_argument_group("standard benchmark arguments (benchmarks/common.py)")
    std.add_argument("--quick", action="store_true", help="the smallest settings: checks the script runs (no timing conclusions)")
    if repeat is not None:
        std.add_argument("--repeat", type=int, default=repeat, metavar="N",
                         help=repeat_help or f"repetitions of each timed measurement (best of / median of N; default {repeat})")
    where = "a temporary folder, removed at the end" if out_default is None else str(out_default)
    std.add_argument("--out", type=Path, default=out_default, metavar="DIR",
                     help=f"output folder: the files the script writes are kept there (default: {where})")
    std.add_argument("--json", action="store_true",
                     help="also write the results as JSON into OUT/<script>.json (benchmarks/out/<script>.json without --out)")
    return ap


QuickSettings = Mapping[str, Any] | Callable[[argparse.Namespace], Mapping[str, Any]]


def start(script: str, ap: argparse.ArgumentParser, argv: Sequence[str] | None = None, *,
          quick: QuickSettings | None = None, show_machine: bool = True) -> Bench:
    """Parse ``argv`` (the command line when None), apply ``quick`` (option -> value, or a
    function of the parsed arguments giving them) with ``--quick`` to every option still at
    its default, print the machine line; ``script`` is the script's ``__file__``."""
    words = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(words)
    if args.quick and quick is not None:
        settings = quick(args) if callable(quick) else quick
        for key, value in settings.items():
            if getattr(args, key) == ap.get_default(key):
                setattr(args, key, value)
    bench = Bench(Path(script).stem, args, argv=words)
    if show_machine:
        print(machine_line(bench.machine), flush=True)
    return bench


@dataclass
class Bench:
    """One run of a benchmark script: its arguments, output folder and results."""

    name: str
    args: argparse.Namespace
    argv: list[str] = field(default_factory=list)
    machine: dict[str, Any] = field(default_factory=machine)
    results: dict[str, Any] = field(default_factory=dict)

    @property
    def out(self) -> Path | None:
        """The output folder (``--out``), or None."""
        out = getattr(self.args, "out", None)
        return None if out is None else Path(out)

    @property
    def repeat(self) -> int:
        return int(getattr(self.args, "repeat", 1))

    @contextlib.contextmanager
    def folder(self, prefix: str | None = None) -> Iterator[Path]:
        """The output folder (created if missing) when ``--out`` is given, else a temporary
        folder removed when the block ends."""
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            yield self.out
            return
        with tempfile.TemporaryDirectory(prefix=prefix or f"revtool-{self.name}-") as tmp:
            yield Path(tmp)

    def record(self, key: str, value: Any) -> Any:
        """Keep ``value`` under ``key`` in the results (the JSON); returns it."""
        self.results[key] = value
        return value

    def ratio(self, key: str, numerator: float, denominator: float, **extra: Any) -> float:
        """``numerator / denominator`` (both measured in this run), kept with both sides."""
        r = numerator / denominator if denominator else math.inf
        self.results[key] = {"ratio": r, "numerator": numerator, "denominator": denominator, **extra}
        return r

    def bar(self, key: str, value: float, passed: bool, bar: str) -> bool:
        """A bar's verdict (``bar``: its text, e.g. ``">= 1.5"``), kept in the results."""
        self.results.setdefault("bars", {})[key] = {"value": value, "bar": bar, "passed": bool(passed)}
        return bool(passed)

    def json_path(self) -> Path:
        return (self.out or DEFAULT_OUT) / f"{self.name}.json"

    @property
    def command(self) -> str:
        """The command line of this run, as the scripts' docstrings write it."""
        return shlex.join([".venv/bin/python", f"benchmarks/{self.name}.py", *self.argv])

    def finish(self, ok: bool = True, *, show_load: bool = True) -> int:
        """Print the load average after the run, write the JSON (``--json``); the exit status."""
        after = load_average()
        if show_load:
            print(f"load average after: {fmt_load(after)}")
        if getattr(self.args, "json", False):
            self.write_json(ok, after)
        return 0 if ok else 1

    def write_json(self, ok: bool, after: Sequence[float] | None) -> None:
        """``{"script", "command", "machine", "load_average_after", "args", "results", "ok"}`` into
        :meth:`json_path`; a file there that is not such a record is left alone, and nothing is
        written into benchmarks/results/ (make_benchmarks_page.py's files, in their own format)."""
        path = self.json_path()
        if path.parent.resolve() == PAGE_RESULTS:
            print(f"not writing {path}: {PAGE_RESULTS} holds make_benchmarks_page.py's result files (their own format)",
                  file=sys.stderr)
            return
        if path.exists():
            try:
                old = json.loads(path.read_text(encoding="utf-8"))
            except ValueError:
                old = None
            if not (isinstance(old, dict) and old.get("script") == f"benchmarks/{self.name}.py" and "results" in old):
                print(f"not writing {path}: a file there is not this script's results record", file=sys.stderr)
                return
        path.parent.mkdir(parents=True, exist_ok=True)
        args = {k: str(v) if isinstance(v, Path) else v for k, v in vars(self.args).items()}
        data = {"script": f"benchmarks/{self.name}.py", "command": self.command, "machine": self.machine,
                "load_average_after": after, "args": args, "results": self.results, "ok": bool(ok)}
        path.write_text(json.dumps(data, indent=1, default=_jsonable) + "\n", encoding="utf-8")
        print(f"wrote {path}")


def _jsonable(o: Any) -> Any:
    if hasattr(o, "tolist"):  # numpy scalars and arrays
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, set | frozenset | tuple):
        return list(o)
    return str(o)


# -- timers --------------------------------------------------------------------------------


@dataclass
class Times:
    """Wall and CPU seconds of repeated calls, and what each call returned."""

    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    results: list[Any] = field(default_factory=list)

    def add(self, result: Any, wall: float, cpu: float) -> None:
        self.results.append(result)
        self.wall.append(wall)
        self.cpu.append(cpu)

    @property
    def result(self) -> Any:
        """What the last call returned."""
        return self.results[-1] if self.results else None

    @property
    def best_wall(self) -> float:
        return min(self.wall, default=math.nan)

    @property
    def best_cpu(self) -> float:
        return min(self.cpu, default=math.nan)

    @property
    def median_wall(self) -> float:
        return statistics.median(self.wall) if self.wall else math.nan

    @property
    def median_cpu(self) -> float:
        return statistics.median(self.cpu) if self.cpu else math.nan


def proc_status(fields: Sequence[str]) -> dict[str, int]:
    """The memory ``fields`` of this process's /proc/self/status (e.g. VmHWM, VmRSS, RssAnon), in
    bytes; those it does not list (or all, off Linux) are absent."""
    out: dict[str, int] = {}
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                key, _, rest = line.partition(":")
                if key in fields:
                    out[key] = int(rest.split()[0]) * 1024
    except OSError:
        pass
    return out


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(fn: Callable[[], Any], *, cpu: str = "self") -> tuple[Any, float, float]:
    """(what ``fn()`` returned, wall seconds, CPU seconds) of one call. ``cpu="self"``: this
    process's CPU time (every thread: the cost on one core); ``"children"``: the CPU time of
    the child processes that ended during the call (user + system)."""
    clock = time.process_time if cpu == "self" else _children_cpu
    t, c = time.perf_counter(), clock()
    out = fn()
    return out, time.perf_counter() - t, clock() - c


def repeat(fn: Callable[[], Any], n: int, *, cpu: str = "self") -> Times:
    """``fn`` called ``n`` times, one after the other."""
    times = Times()
    for _ in range(n):
        times.add(*timed(fn, cpu=cpu))
    return times


def interleaved(fns: Mapping[str, Callable[[], Any]], rounds: int, *, cpu: str = "self",
                contexts: Mapping[str, Callable[[], contextlib.AbstractContextManager[Any]]] | None = None
                ) -> dict[str, Times]:
    """Each of ``fns`` once per round, in order, ``rounds`` rounds: an A/B comparison where a
    change of the machine's load hits every side alike. ``contexts[name]()`` (optional) is
    entered around that side's call, outside its timing (e.g. another implementation put in
    place for B)."""
    out = {name: Times() for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            ctx = contexts.get(name) if contexts else None
            with ctx() if ctx is not None else contextlib.nullcontext():
                out[name].add(*timed(fn, cpu=cpu))
    return out


def process_times(argv: Sequence[str], **kwargs: Any) -> tuple[float, float]:
    """(wall seconds, child CPU seconds) of one fresh process running ``argv`` (its output discarded)."""
    kwargs = {"check": True, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, **kwargs}
    _, wall, cpu = timed(lambda: subprocess.run(list(argv), **kwargs), cpu="children")
    return wall, cpu


@contextlib.contextmanager
def timed_parts(parts: list[tuple[Any, str, str]], clock: Any = time.process_time) -> Iterator[collections.Counter[str]]:
    """Within the block, each ``(owner, attribute, key)`` method adds the seconds of ``clock``
    (CPU time by default) its calls take to ``spent[key]`` (the Counter yielded): the parts of
    a run timed where it calls them. The originals are put back when the block ends."""
    spent: collections.Counter[str] = collections.Counter()
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in parts]
    for (owner, name, fn), (_, _, key) in zip(originals, parts, strict=True):

        def timed_call(*a: Any, _fn: Any = fn, _key: str = key, **k: Any) -> Any:
            c = clock()
            try:
                return _fn(*a, **k)
            finally:
                spent[_key] += clock() - c

        setattr(owner, name, timed_call)
    try:
        yield spent
    finally:
        for owner, name, fn in originals:
            setattr(owner, name, fn)
