"""Options and helpers shared by every command (docs/design.md, 'CLI conventions'), defined once.

Each command module is a thin skin: parse options, call one library function, render
the result (a rich summary on stderr/stdout, or ``--json`` on stdout). Library code
never imports from here; it reports progress through an ``on_progress(done, total)``
callback and fails with :class:`revtool.core.errors.RevtoolError`.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import typer
from rich.console import Console, ConsoleDimensions
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

PIPE_WIDTH = 10_000
"""The width of a console whose stream is not a terminal: lines are never wrapped there."""


class PipeConsole(Console):
    """A rich console that wraps lines and fits tables to the terminal only on a terminal.

    Piped or redirected output (``revtool inspect x.mcap | less``, ``> out.txt``) gets each
    line whole: rich would otherwise wrap at 80 columns (or at the width of whatever other
    stream is a terminal).
    """

    @property
    def size(self) -> ConsoleDimensions:
        dims = super().size
        if self.is_terminal or self._width is not None:
            return dims
        return ConsoleDimensions(PIPE_WIDTH, dims.height)

    @size.setter
    def size(self, new_size: tuple[int, int]) -> None:
        Console.size.fset(self, new_size)  # type: ignore[attr-defined]


err_console = PipeConsole(stderr=True, highlight=False)
out_console = PipeConsole(highlight=False)

ProgressCallback = Callable[[int, int], None]


WORKERS_MEANING = "Run up to N jobs at once, each in its own worker process (joblib); 1 runs everything in this process"
"""What ``-j/--workers N`` means in every command; each command's help adds what its jobs are."""


def workers_option(jobs: str, *, min_value: int = 1, meaning: str = WORKERS_MEANING) -> Any:
    """The ``--workers/-j`` option: :data:`WORKERS_MEANING`, then what a job is (``jobs``)."""
    return typer.Option("--workers", "-j", min=min_value, metavar="N", help=f"{meaning}. Jobs: {jobs}.")


# Fixed-choice options are typed with Literal: typer lists the values in --help and its parser
# refuses others (exit 2, one error line). The values are written here and in the command
# modules, not imported from the library modules that define them (that would slow --help);
# tests/test_cli_conventions.py checks each against its library constant.
Executor = Literal["local", "dask"]  # revtool.core.parallel.EXECUTORS
RosDistro = Literal["noetic", "foxy", "galactic", "humble", "iron", "jazzy", "kilted", "lyrical"]  # revtool.logs.topicmap.ROS_DISTROS
ModelDistance = Literal["euclidean", "sqeuclidean", "manhattan", "scaled"]  # revtool.core.distances.MODEL_DISTANCES

class OneOf:
    """The parser of a registry-backed option: ``typer.Option(..., parser=OneOf(registry))``.

    A value the registry (scenarios, methods, governors, agents, ...) does not hold is a usage
    error with the same message and exit code as a fixed choice (a Literal option): typer
    prints ``Invalid value for '--x': Value error, 'v' is not one of 'a', 'b'.`` and revtool
    exits 2, before the command starts. ``registry`` is called only when a value is parsed,
    so ``--help`` imports nothing. ``extra``: names the registry does not list (``all``);
    ``lists``: the value is a comma-separated list (an empty list is refused);
    ``files``: the option also takes a file (what kind, for the message): a value ending in
    ``.toml`` or naming an existing path is passed on for the command to open.

    >>> OneOf(lambda: ("a", "b"), extra=("all",), lists=True)("a, all")
    'a,all'
    >>> OneOf(lambda: ("a", "b"))("c")
    Traceback (most recent call last):
    ValueError: 'c' is not one of 'a', 'b'.
    """

    def __init__(self, registry: Callable[[], Iterable[str]], *, extra: Sequence[str] = (), lists: bool = False,
                 files: str | None = None) -> None:
        self.registry = registry
        self.extra = tuple(extra)
        self.lists = lists
        self.files = files

    def choices(self) -> tuple[str, ...]:
        """The valid values: the registry's, then ``extra``."""
        return (*self.registry(), *self.extra)

    def __call__(self, value: str) -> str:
        text = str(value)
        if self.files is not None and (text.endswith(".toml") or os.path.lexists(text)):
            return text
        parts = [p.strip() for p in text.split(",")] if self.lists else [text.strip()]
        named = [p for p in parts if p]
        valid = self.choices()
        for bad in [p for p in named if p not in valid] or ([] if named else [text]):
            tail = f", or {self.files}" if self.files else ""
            raise ValueError(f"{bad!r} is not one of {', '.join(map(repr, valid))}{tail}.")
        return ",".join(named)


def _scenario_ids() -> list[str]:
    from sim_logger.scenario import list_scenarios

    return list_scenarios()


def _recipe_names() -> list[str]:
    from revtool.app.collect import available_recipes

    return available_recipes()


SCENARIO = OneOf(_scenario_ids, files="a scenario .toml file")
"""``--scenario`` of collect and cycles: a built-in scenario id or a scenario file."""
RECIPE = OneOf(_recipe_names, files="a recipe .toml file")
"""``collect --recipe``: a recipe name (datasets/recipes) or a recipe file."""


def split_names(values: Sequence[str] | None, default: tuple[str, ...]) -> tuple[str, ...]:
    """The names of a repeatable, comma-separated :class:`OneOf` option, in order, without repeats."""
    out: list[str] = []
    for v in values or []:
        out += [p.strip() for p in str(v).split(",") if p.strip() and p.strip() not in out]
    return tuple(out) or default


QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars or chatter on stderr.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print a machine-readable JSON summary on stdout.")]
ForceOpt = Annotated[bool, typer.Option("--force", help="Replace existing outputs: files named, or a folder this command wrote earlier (never an input, the working directory or a foreign file).")]
LogsArg = Annotated[list[Path], typer.Argument(help="Log files or bag directories (.mcap, ROS 2 bag dir, ROS 1 .bag).", show_default=False)]
AllowUnsignedOpt = Annotated[bool, typer.Option("--allow-unsigned", help="Also read a model file or export of a format without a checksum (model format 1.0.0, export version 1), with a warning: a modified file cannot be detected.")]
TopicMapOpt = Annotated[
    Path | None,
    typer.Option("--topic-map", help="TOML topic map for real bags (scan/odom/cmd_vel topics, channels, scale).", show_default=False),
]
ScanTopicOpt = Annotated[str | None, typer.Option("--scan-topic", help="LaserScan topic holding the state.", show_default=False)]
OdomTopicOpt = Annotated[
    str | None, typer.Option("--odom-topic", help="Odometry topic steps are segmented from (real bags).", show_default=False)
]
CmdVelTopicOpt = Annotated[
    str | None, typer.Option("--cmd-vel-topic", help="Twist topic steps are segmented from (real bags).", show_default=False)
]
ChannelsOpt = Annotated[
    str | None,
    typer.Option("--channels", help="State channels: beam indices '0,90,180' or ranges '0:421:10', or angles in degrees 'deg:-90,0,90'.", show_default=False),
]
RosDistroOpt = Annotated[
    RosDistro, typer.Option("--ros-distro", help="Typestore for bags without embedded message definitions.")
]
ScaleOpt = Annotated[
    float | None,
    typer.Option("--scale", help="States = ranges in metres x SCALE (the paper: 1000, mm); default: the log's own scale.", show_default=False),
]

WorkersOpt = Annotated[int, workers_option("one log file each (results in the order the logs are given)")]
ExecutorOpt = Annotated[
    Executor,
    typer.Option("--executor", help="local (worker processes on this machine) or dask (a dask.distributed cluster: relative paths are taken from this directory; the workers open the logs by their absolute paths where they see the same files there, and are sent the logs they cannot see; a line on stderr says which)."),
]
SchedulerOpt = Annotated[str | None, typer.Option("--scheduler", help="dask scheduler address for --executor dask, e.g. tcp://host:8786.", show_default=False)]
MemoryMapOpt = Annotated[bool, typer.Option("--memory-map", help="Keep the step table's states in a scratch folder beside the output (.revtool-scratch-PID-*, removed at the end), memory-mapped, instead of in memory: for logs whose step table does not fit in RAM; the same result. Without it, logs too large for the free memory are refused before any work.")]


def topic_map_from_options(
    topic_map: Path | None,
    scan_topic: str | None,
    odom_topic: str | None,
    cmd_vel_topic: str | None,
    channels: str | None,
    ros_distro: str | None,
    scale: float | None = None,
) -> Any:
    """A :class:`revtool.logs.TopicMap` from a TOML file (if any) with the flags applied on top."""
    from revtool.logs import TopicMap

    base = TopicMap.from_toml(topic_map) if topic_map is not None else TopicMap()
    return base.merged(
        scan_topic=scan_topic, odom_topic=odom_topic, cmd_vel_topic=cmd_vel_topic, channels=channels, scale=scale,
        ros_distro=ros_distro if ros_distro != "humble" or topic_map is None else None,
    )  # fmt: skip


def emit_json(summary: dict[str, Any]) -> None:
    """Print ``summary`` as JSON on stdout (NaN becomes null, numpy types become Python)."""
    from revtool.core.jsonable import dumps

    sys.stdout.write(dumps(summary))
    sys.stdout.flush()


def info(message: str, *, quiet: bool) -> None:
    """A human line on stderr, unless ``--quiet``."""
    if not quiet:
        err_console.print(message)


@contextlib.contextmanager
def progress_bar(description: str, *, quiet: bool, total: int | None = None,
                 quiet_notes: bool | None = None) -> Iterator[ProgressCallback]:
    """Yield an ``on_progress(done, total)`` callback drawing a rich bar on stderr.

    Each tick also stops the command if a stop signal was swallowed on the way (inside a C
    callback: :func:`revtool.core.interrupts.check_stop`), bar or no bar. While it is open,
    the notes of :func:`revtool.core.parallel.parallel_map` (how the workers of ``--executor
    dask`` got the logs: from the shared file system, or sent) are lines on stderr, unless
    ``quiet_notes`` (default: ``quiet``; a command whose bar ``--json`` hides passes its ``--quiet``).
    """
    from revtool.core.parallel import notes_to

    hush = quiet if quiet_notes is None else quiet_notes
    with notes_to(lambda line: info(line, quiet=hush)):
        with _progress_bar(description, quiet=quiet, total=total) as tick:
            yield tick


@contextlib.contextmanager
def _progress_bar(description: str, *, quiet: bool, total: int | None) -> Iterator[ProgressCallback]:
    from revtool.core.interrupts import check_stop, pause_point

    def ticked(update: ProgressCallback) -> ProgressCallback:
        def tick(done: int, tot: int) -> None:
            pause_point("progress")
            check_stop()
            update(done, tot)

        return tick

    if quiet or (not err_console.is_terminal and not _force_progress()):
        yield ticked(lambda done, tot: None)
        return
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=err_console, transient=True) as bar:
        task = bar.add_task(description, total=total)

        def update(done: int, tot: int) -> None:
            bar.update(task, completed=done, total=tot)

        yield ticked(update)


def _force_progress() -> bool:
    import os

    return os.environ.get("REVTOOL_PROGRESS") == "1"


__all__ = [
    "PIPE_WIDTH",
    "RECIPE",
    "SCENARIO",
    "WORKERS_MEANING",
    "AllowUnsignedOpt",
    "ChannelsOpt",
    "CmdVelTopicOpt",
    "Executor",
    "ExecutorOpt",
    "ForceOpt",
    "JsonOpt",
    "LogsArg",
    "ModelDistance",
    "OdomTopicOpt",
    "OneOf",
    "PipeConsole",
    "ProgressCallback",
    "QuietOpt",
    "RosDistro",
    "RosDistroOpt",
    "ScaleOpt",
    "ScanTopicOpt",
    "SchedulerOpt",
    "TopicMapOpt",
    "WorkersOpt",
    "emit_json",
    "err_console",
    "info",
    "out_console",
    "progress_bar",
    "split_names",
    "topic_map_from_options",
    "workers_option",
]
