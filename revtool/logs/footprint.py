"""How much memory a set of logs' step table takes, from the logs' indexes, before reading them.

:func:`estimate` opens each log (its summary or index: the message counts per topic, and the
first state message for the state width), reading no other payload:

- **steps**: a revtool log's ActionStep count (NaN and zero-duration steps, dropped while
  reading, only make the table smaller); a robot bag's steps are known only after
  segmentation, so a bag adds no steps to the estimate (it counts through its scans, below);
- **channels**: the first state message's width (LaserScan beams, PointCloud2 bins), or the
  ``--channels`` selection of it;
- **the table**: ``steps × channels × 8 B`` for each of ``state_before`` and
  ``state_after`` (float64), plus :data:`PER_STEP_BYTES` per step for the small arrays
  (action ids and vectors, collision flags, times, episodes, rewards, the simulator's poses);
- **a file's read**: every state message of the file is decoded into one float64 array
  before the steps' states are taken from it: ``scans × channels × 8 B``, times
  :data:`READ_FACTOR` for the states taken from it while it is held.

:func:`check_fits` compares that with the free memory
(:func:`revtool.core.scratch.available_memory`) and, memory-mapped, with the scratch
folder's free disk space: the in-memory path needs :data:`IN_MEMORY_FACTOR` × the table
(reading joins the files' tables into one: both are held for a moment) and the largest
file's read; the memory-mapped path (``--memory-map``) needs the small arrays and the
read of the files of one batch in memory, the states on disk. A log the estimate cannot
open is left out (reading it reports what is wrong with it).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from revtool.core.errors import RevtoolError, UsageError
from revtool.core.scratch import available_disk, available_memory, mib
from revtool.logs.messages import (
    ACTION_TOPIC,
    T_ACTION,
    _first_message,
    norm_topic,
    read_run_info,
    state_topic,
    topic_types,
)
from revtool.logs.reader import open_log
from revtool.logs.topicmap import TopicMap, parse_channels

#: Bytes per step of the arrays that stay in memory memory-mapped (all but the states).
PER_STEP_BYTES = 160
#: A file's read holds its decoded scans and the states taken from them (before, after).
READ_FACTOR = 3
#: The in-memory path holds the files' tables and the joined one for a moment.
IN_MEMORY_FACTOR = 2
#: Logs whose files take less than free memory / this are not estimated (in memory): a step
#: table is a few times its log (float64 states before and after, float32 ranges in the log),
#: compression rarely adds more than a few times again.
FILE_RATIO = 64


@dataclass(frozen=True)
class LogSize:
    """One log's counts: steps (0: a robot bag, known after segmentation), state messages, channels."""

    path: str
    steps: int
    scans: int
    channels: int

    @property
    def read_bytes(self) -> int:
        return READ_FACTOR * self.scans * self.channels * 8


@dataclass(frozen=True)
class Footprint:
    """The estimate for a set of logs (module docstring); ``skipped``: logs it could not open."""

    logs: tuple[LogSize, ...]
    skipped: tuple[str, ...] = ()

    @property
    def steps(self) -> int:
        return sum(x.steps for x in self.logs)

    @property
    def channels(self) -> int:
        return max((x.channels for x in self.logs), default=0)

    @property
    def state_bytes(self) -> int:
        """Both state arrays of the table."""
        return sum(2 * x.steps * x.channels * 8 for x in self.logs)

    @property
    def small_bytes(self) -> int:
        return self.steps * PER_STEP_BYTES

    @property
    def table_bytes(self) -> int:
        return self.state_bytes + self.small_bytes

    def read_bytes(self, files: int = 1) -> int:
        """The reads of the ``files`` largest logs."""
        return sum(sorted((x.read_bytes for x in self.logs), reverse=True)[:files])

    def in_memory_bytes(self) -> int:
        one = len(self.logs) == 1
        return self.table_bytes + (self.read_bytes() if one else (IN_MEMORY_FACTOR - 1) * self.state_bytes)

    def mapped_bytes(self, batch: int = 1) -> int:
        return self.small_bytes + self.read_bytes(batch)


def _log_size(path: Path, tm: TopicMap) -> LogSize | None:
    with open_log(path, tm.ros_distro) as (reader, fmt):
        types = topic_types(reader)
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount)
        run = read_run_info(reader, path, types)
        given = (run or {}).get("state")
        state: dict[str, Any] = given if isinstance(given, dict) else {}
        found = state_topic(types, tm.scan_topic or state.get("topic"), path)
        if found is None:
            return None
        topic, kind = found
        action = next((t for t, ty in types.items() if norm_topic(t) == ACTION_TOPIC and ty == T_ACTION), None)
        steps = counts.get(action, 0) if run is not None and action is not None and not tm.segments else 0
        first = _first_message(reader, path, topic, types[topic])
        if first is None or kind.state is None:
            return LogSize(str(path), steps, 0, 0)
        raw, msgtype = first
        try:
            decoded = kind.fast([raw], fmt == "rosbag1")
        except Exception:  # the reference decoder
            decoded = kind.objects([reader.deserialize(raw, msgtype)])
        rows: dict[str, Any] = kind.state.rows(decoded, state)
        width = int(rows["ranges"].shape[1])
        if tm.channels and width:
            inc = float(rows["angle_increment"][0]) or 1.0
            width = len(parse_channels(tm.channels, width, float(rows["angle_min"][0]), inc)[0])
        return LogSize(str(path), steps, counts.get(topic, 0), width)


def estimate(paths: Sequence[Path | str], topic_map: TopicMap | None = None) -> Footprint:
    """The :class:`Footprint` of ``paths`` (module docstring); a log that cannot be opened here is skipped.

    >>> import tempfile, pathlib, sim_logger
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "k.mcap"
    >>> _ = sim_logger.run("khepera-triangle-v1", "pairs", 20, 1, log)
    >>> fp = estimate([log])
    >>> fp.steps, fp.channels, fp.state_bytes  # 20 steps x 8 channels x 8 B, before and after
    (20, 8, 2560)
    """
    tm = topic_map or TopicMap()
    sizes, skipped = [], []
    for p in paths:
        try:
            size = _log_size(Path(p), tm)
        except RevtoolError:  # damaged, missing, ambiguous: reading it says what is wrong
            size = None
        if size is None:
            skipped.append(str(p))
        else:
            sizes.append(size)
    return Footprint(tuple(sizes), tuple(skipped))


def check_fits(fp: Footprint, *, memory_map: bool, scratch: Path | None = None, batch: int = 1,
               option: str = "--memory-map") -> dict[str, Any]:
    """Refuse, before any work, a step table that cannot fit: in memory (:class:`UsageError`
    naming ``option``, when memory-mapped it would fit) or even memory-mapped
    (:class:`RevtoolError`: RAM for the small arrays and one batch's reads, or ``scratch``'s
    disk for the states). Returns the figures.

    >>> import os; os.environ["REVTOOL_MEMORY_AVAILABLE_MB"] = "24000"
    >>> fleet = Footprint(tuple(LogSize(f"r{i}.mcap", 10**5, 10**5, 421) for i in range(100)))
    >>> check_fits(fleet, memory_map=False)
    Traceback (most recent call last):
    ...
    revtool.core.errors.UsageError: the step table of these logs needs about 127.0 GiB in memory (10000000 steps x 421 channels; 100 logs), more than the 23.4 GiB free (REVTOOL_MEMORY_AVAILABLE_MB): give --memory-map to keep its states in a scratch file beside the output (about 2.4 GiB in memory, 62.7 GiB on disk)
    >>> check_fits(fleet, memory_map=True)["memory_needed"] < 24000 << 20
    True
    >>> del os.environ["REVTOOL_MEMORY_AVAILABLE_MB"]
    """
    free, source = available_memory()
    figures: dict[str, Any] = {"steps": fp.steps, "channels": fp.channels, "table_bytes": fp.table_bytes,
                               "memory_free": free, "memory_source": source}
    what = f"{fp.steps} steps x {fp.channels} channels; {_logs(fp)}"
    mapped = fp.mapped_bytes(batch)
    if not memory_map:
        need = fp.in_memory_bytes()
        figures["memory_needed"] = need
        if free is None or need <= free:
            return figures
        if mapped <= free:
            raise UsageError(f"the step table of these logs needs about {mib(need)} in memory ({what}), more than the "
                             f"{mib(free)} free ({source}): give {option} to keep its states in a scratch file beside "
                             f"the output (about {mib(mapped)} in memory, {mib(fp.state_bytes)} on disk)")
    figures["memory_needed"] = mapped
    if free is not None and mapped > free:
        raise RevtoolError(f"these logs need about {mib(mapped)} of memory even with {option} ({mib(fp.small_bytes)} for "
                           f"the per-step arrays, {mib(fp.read_bytes(batch))} to read the largest "
                           f"log{'s' if batch > 1 else ''} of a batch; {what}), more than the {mib(free)} free "
                           f"({source}): read fewer or smaller logs at once{' (or fewer workers)' if batch > 1 else ''}")
    if scratch is not None:
        disk, dsource = available_disk(scratch)
        figures.update(disk_needed=fp.state_bytes, disk_free=disk, disk_source=dsource)
        if fp.state_bytes > disk:
            raise RevtoolError(f"{option}: the states of these logs need about {mib(fp.state_bytes)} of disk in "
                               f"{scratch} ({what}), more than the {mib(disk)} free there ({dsource}): "
                               "write the output onto a file system with more room")
    return figures


def _on_disk(path: Path) -> int:
    try:
        if path.is_dir():
            return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
        return path.stat().st_size
    except OSError:
        return 0


def check_logs(paths: Sequence[Path | str], topic_map: TopicMap | None = None, *, memory_map: bool,
               scratch: Path | None = None, workers: int = 1, executor: str = "local",
               option: str = "--memory-map") -> dict[str, Any] | None:
    """:func:`estimate` then :func:`check_fits` (``batch``: the files read at once with ``workers``,
    as :func:`revtool.logs.read_steps` reads them), before any work. In memory, logs whose files
    take less than the free memory / :data:`FILE_RATIO` are not estimated (None: nothing checked;
    also where the free memory is unknown)."""
    free, _ = available_memory()
    if free is None and not memory_map:
        return None
    if not memory_map and free is not None and FILE_RATIO * sum(_on_disk(Path(p)) for p in paths) <= free:
        return None
    from revtool.logs.steps import read_batch

    batch = read_batch(len(paths), workers, executor)
    return check_fits(estimate(paths, topic_map), memory_map=memory_map, scratch=scratch, batch=batch, option=option)


@contextlib.contextmanager
def out_of_core(paths: Sequence[Path | str], topic_map: TopicMap | None = None, *, memory_map: bool,
                near: Path | str, workers: int = 1, executor: str = "local",
                option: str = "--memory-map") -> Iterator[Path | None]:
    """What ``learn`` / ``evaluate`` do before reading: :func:`check_logs`; then, with
    ``memory_map``, a scratch folder (:func:`revtool.core.scratch.scratch_folder`) in ``near``
    (or its nearest existing ancestor) for ``read_steps(..., scratch=...)``, removed when the
    block ends however it ends; without, None."""
    from revtool.core.outputs import SYSTEM_FOLDERS, nearest_existing
    from revtool.core.scratch import scratch_folder

    where = nearest_existing(Path(os.path.abspath(near)))
    if str(where) in SYSTEM_FOLDERS or where.parts[1:2] in (("dev",), ("proc",), ("sys",)):
        where = Path.cwd()  # an output written through (-o /dev/null): never a scratch folder there
    check_logs(paths, topic_map, memory_map=memory_map, scratch=where if memory_map else None, workers=workers,
               executor=executor, option=option)
    if not memory_map:
        yield None
        return
    with scratch_folder(where) as folder:
        yield folder


def _logs(fp: Footprint) -> str:
    names = [x.path for x in fp.logs]
    return names[0] if len(names) == 1 else f"{len(names)} logs"


__all__ = ["FILE_RATIO", "IN_MEMORY_FACTOR", "PER_STEP_BYTES", "READ_FACTOR", "Footprint", "LogSize", "check_fits", "check_logs",
           "estimate", "out_of_core"]
