"""From a log to a :class:`revtool.core.steptable.StepTable` (docs/design.md, 'Data contract').

Two sources of steps:

- **revtool logs** (a ``/revtool/run`` topic and ``/revtool/action`` steps, written by
  sim_logger): one step per ActionStep; ``state_before`` = the scan whose log time equals
  the step's ``start``, ``state_after`` = the scan at the step's end (header stamp), both
  multiplied by the run info's ``state.scale``; action set and reverse pairs from the run
  info; collision ground truth known.
- **real bags** (or a revtool log read with an explicit ``odom_topic``/``cmd_vel_topic``):
  steps segmented from odometry or velocity commands (:mod:`revtool.logs.segment`),
  states = the scans nearest in log time to each step's start and end; collision unknown;
  actions optionally snapped to a given action set.

Range treatment (REP 117), applied to the selected channels and counted in
``table.meta``: ``+inf`` (no return) → that scan's ``range_max`` (``replaced_pos_inf``);
``-inf`` (too close) → ``range_min`` (``replaced_neg_inf``); NaN (invalid) and finite
negative ranges (no distance can be negative; ``negative_ranges`` counts them) → the steps
whose states contain one are dropped (``dropped_nan_steps``). Finite readings beyond
``range_max`` are kept as recorded (``above_range_max`` counts them).
A LaserScan whose beam count differs from the topic's first message is an error naming
the message index.

Consistency (revtool logs): a step that starts after it ends, steps that overlap or whose
``step`` index repeats or goes back, an ``action_id`` outside the run's action set, and an
ActionStep ``action`` label unknown to the action set or contradicting ``action_id`` are
errors naming the step; a step that takes no time (start = end: the same scan before and
after) is dropped and counted (``dropped_zero_duration_steps``), and a log of only such
steps is an error. The run info's ``state.scale`` is checked like ``--scale``
(:func:`revtool.logs.topicmap.check_scale`; 0 is an error). The summary and index of every
log are verified first (:mod:`revtool.logs.verify`; its warnings go to
``table.meta["log_warnings"]``). The same log given twice (one path twice, or two names with
one SHA-256) is refused: its steps would count twice.
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.errors import InconsistentLogError, LogError, LogWarning, RevtoolError, StepTableError, UsageError
from revtool.core.steptable import ActionSet, FileDigest, SourceFile, StepTable, concat
from revtool.logs.messages import (
    ACTION_TOPIC,
    GROUND_TRUTH_TOPIC,
    OBJECT_TOPIC,
    RUN_TOPIC,
    T_ACTION,
    T_ODOM,
    T_POINT,
    T_STRING,
    TREATMENTS,
    ProgressFn,
    ScanPrep,
    collect_topics,
    drop_nan_steps,
    find_topic,
    no_state_topic,
    norm_topic,
    read_run_info,
    run_scale,
    set_states,
    stamp_warning,
    state_topic,
    topic_types,
)
from revtool.logs.reader import open_log
from revtool.logs.segmented import read_segmented
from revtool.logs.statestore import StateStore
from revtool.logs.topicmap import TopicMap
from revtool.logs.verify import check_log

#: ``read_steps(..., scratch=...)`` with workers: files read per worker before their states go to
#: disk; on a Dask cluster the tables come back one task at a time (at most :data:`DASK_BATCH`
#: logs, :data:`revtool.core.parallel.BATCH_FILES`), each put on disk as it arrives.
BATCH_PER_WORKER = 4
DASK_BATCH = 16


def read_batch(n_files: int, workers: int, executor: str) -> int:
    """How many files ``read_steps(..., scratch=...)`` reads before their states go to disk.

    >>> read_batch(100, 1, "local"), read_batch(100, 2, "local"), read_batch(100, 1, "dask")
    (1, 8, 16)
    """
    if executor == "dask":
        return min(n_files, DASK_BATCH)
    return 1 if workers <= 1 else min(n_files, workers * BATCH_PER_WORKER)

# -- one file ----------------------------------------------------------------------------


def _read_one(path: Path, tm: TopicMap, on_progress: ProgressFn | None) -> StepTable:
    # The source's SHA-256 is computed when provenance first asks for it (FileDigest):
    # its size and modification time are recorded now, before the read.
    digest = FileDigest(path) if path.exists() else ""
    table, fmt = _read_tables(path, tm, on_progress)
    from dataclasses import replace

    return replace(table, sources=(SourceFile(str(path), digest, fmt),))


def _read_one_hashed(path: Path, tm: TopicMap, on_progress: ProgressFn | None) -> StepTable:
    """:func:`_read_one` with the sources' SHA-256 computed where the file was read."""
    table = _read_one(path, tm, on_progress)
    for src in table.sources:
        _ = src.sha256
    return table


def _read_tables(path: Path, tm: TopicMap, on_progress: ProgressFn | None) -> tuple[StepTable, str]:
    with open_log(path, tm.ros_distro) as (reader, fmt):
        check = check_log(path, fmt, reader)  # an inconsistent summary or index is an error here
        types = topic_types(reader)
        if not tm.segments:
            check_revtool_topics(types, path)
        run = read_run_info(reader, path, types)
        has_actions = any(norm_topic(t) == ACTION_TOPIC and ty == T_ACTION for t, ty in types.items())
        if run is not None and has_actions and not tm.segments:
            table = _read_revtool(reader, path, types, run, tm, on_progress)
        else:
            table = read_segmented(reader, path, types, run, tm, on_progress)
    found = [*check.warnings, *table.meta.get("log_warnings", ())]
    if found:
        from dataclasses import replace

        table = replace(table, meta={**table.meta, "log_warnings": found})
    return table, fmt


def check_revtool_topics(types: dict[str, str], path: Path) -> None:
    """revtool's own topic names with another type: the log would silently be read as a robot
    bag (its steps segmented from /cmd_vel) instead of from its ActionSteps. An error, unless
    the topic map asks for segmentation (``--odom-topic`` / ``--cmd-vel-topic``)."""
    for name, want in ((RUN_TOPIC, T_STRING), (ACTION_TOPIC, T_ACTION)):
        for topic, ty in types.items():
            if norm_topic(topic) == name and ty != want:
                raise InconsistentLogError(
                    f"{path}: {topic} is a {ty}, not a {want}: revtool's {'run info' if name == RUN_TOPIC else 'steps'} "
                    "topic holds something else, so the log's steps cannot be read from it (to read the log as a robot "
                    "bag, segmenting its steps from the motion, give --odom-topic or --cmd-vel-topic)"
                )


def _read_revtool(reader: Any, path: Path, types: dict[str, str], run: dict[str, Any], tm: TopicMap, on_progress: ProgressFn | None) -> StepTable:
    try:
        state = run.get("state") or {}
        scan_name = tm.scan_topic or state.get("topic", "/scan")
        scale = tm.scale if tm.scale is not None else run_scale(state, path)
        aset = ActionSet.from_dict({"actions": run["actions"], "reverse": run.get("reverse", {})})
    except (KeyError, TypeError, AttributeError, ValueError) as err:
        raise LogError(f"{path}: {RUN_TOPIC}: run info lacks or mangles a field ({type(err).__name__}: {err})") from err
    except StepTableError as err:
        raise LogError(f"{path}: {RUN_TOPIC}: {err}") from err
    found = state_topic(types, scan_name, path)
    if found is None:
        raise no_state_topic(types, path)
    scan, state_kind = found
    action_topic = next(t for t in types if norm_topic(t) == ACTION_TOPIC)
    prep = ScanPrep(path, scan, tm.channels)
    # Simulator ground truth at the step boundaries, for world-model learning (revtool.rmm):
    # the robot pose (/ground_truth) and, in the coverage room, the object (/revtool/object).
    extra = {t: k for t in types for want, k, typ in ((GROUND_TRUTH_TOPIC, "odom", T_ODOM), (OBJECT_TOPIC, "point", T_POINT))
             if norm_topic(t) == want and types[t] == typ}  # fmt: skip
    data = collect_topics(reader, path, {scan: state_kind.name, action_topic: "action", **extra}, on_progress, prep,
                          state if isinstance(state, dict) else None)
    sc, ac = data[scan], data[action_topic]
    if "action_id" not in ac or len(ac["action_id"]) == 0:
        raise StepTableError(f"{path}: {action_topic} has no steps")
    if "ranges" not in sc:
        raise StepTableError(f"{path}: {scan} has no messages")
    names = prep.names
    run_names = state.get("channels") if isinstance(state, dict) else None
    if isinstance(run_names, list) and len(run_names) == prep.beams:
        names = tuple(str(run_names[i]) for i in prep.index)  # type: ignore[union-attr]
    t_scan = sc["t"]
    order = np.argsort(t_scan, kind="stable")
    ts = t_scan[order]

    def at(times: np.ndarray, what: str) -> np.ndarray:
        k = np.clip(np.searchsorted(ts, times), 0, len(ts) - 1)
        miss = ts[k] != times
        if miss.any():
            i = int(np.flatnonzero(miss)[0])
            raise StepTableError(f"{path}: step {i} (of {len(times)}): no {scan} message at its {what} time {int(times[i])} ns")
        return order[k]

    _check_steps(ac, aset, path)
    ib, ia = at(ac["start"], "start"), at(ac["end"], "end")
    aid = ac["action_id"]
    kw: dict[str, Any] = {
        "action_id": aid, "action_vec": ac["action_vec"],
        "collision": ac["collision"], "collision_known": np.ones(len(aid), bool), "t": ac["start"],
        "episode": ac["episode"], "reward": ac["reward"], "completed": ac["completed"],
    }  # fmt: skip
    set_states(sc, ib, ia, scale, kw)
    # A step that takes no time has the same scan before and after: it says nothing about
    # its action. Dropped and counted like a NaN step (a new episode starts after it).
    instant = ac["end"] == ac["start"]
    zero = int(np.count_nonzero(instant))
    nan_only = int(np.count_nonzero(kw["nan_step"] & ~instant))
    kw["nan_step"] = kw["nan_step"] | instant
    if zero == len(aid):
        raise InconsistentLogError(f"{path}: all {len(aid)} steps take no time (start = end, e.g. every step at one timestamp): "
                             "the log is inconsistent")
    for topic, kind in extra.items():
        name, cols = ("pose", ("x", "y", "yaw")) if kind == "odom" else ("object", ("x", "y"))
        for when, times in (("before", ac["start"]), ("after", ac["end"])):
            fields = _at_times(data[topic], times)
            if fields is not None:
                kw[f"{name}_{when}"] = np.column_stack([fields[c] for c in cols])
    drop_nan_steps(kw)
    n_stamps, stamp_line = stamp_warning(sc, scan)
    meta: dict[str, Any] = {
        "source": "revtool", "step_source": action_topic, "scan_topic": scan, "run_info": run, "steps_read": len(aid),
        "stamp_mismatch_scans": n_stamps, **({"log_warnings": [stamp_line]} if stamp_line else {}),
        "dropped_nan_steps": nan_only, "dropped_zero_duration_steps": zero, **prep.meta(),
        "collision_source": "simulator", "collision_labels": f"simulator ground truth ({action_topic} collision flag)",
        # (N, 3) x, y, yaw and (N, 2) x, y in the world frame, where the log has them
        **{k: kw.pop(k) for k in ("pose_before", "pose_after", "object_before", "object_after") if k in kw},
    }  # fmt: skip
    return StepTable(**kw, channels=names, scale=scale, action_set=aset, meta=meta)


def _check_steps(ac: dict[str, np.ndarray], aset: ActionSet, path: Path) -> None:
    """The ActionStep stream against itself and the run info: an inconsistency is an error."""
    start, end, aid, step = ac["start"], ac["end"], ac["action_id"], ac["step"]
    bad = np.flatnonzero(start > end)
    if len(bad):
        i = int(bad[0])
        raise InconsistentLogError(f"{path}: step {i} starts at {int(start[i])} ns, after it ends at {int(end[i])} ns "
                             f"({len(bad)} such step(s)): the log is inconsistent")
    back = np.flatnonzero(np.diff(step) <= 0)
    if len(back):
        i = int(back[0]) + 1
        raise InconsistentLogError(f"{path}: ActionStep {i} has step index {int(step[i])} after {int(step[i - 1])} "
                             f"({len(back)} time(s)): the log repeats or reorders steps")
    overlap = np.flatnonzero(start[1:] < end[:-1])
    if len(overlap):
        i = int(overlap[0]) + 1
        raise InconsistentLogError(f"{path}: step {i} starts at {int(start[i])} ns, before step {i - 1} ends at "
                             f"{int(end[i - 1])} ns: the log is inconsistent")
    if aid.min() < -1 or aid.max() >= len(aset.actions):
        i = int(np.flatnonzero((aid < -1) | (aid >= len(aset.actions)))[0])
        raise InconsistentLogError(f"{path}: step {i}: action_id {int(aid[i])} is outside the run's action set ({', '.join(aset.names)})")
    labels = ac.get("label")
    if labels is None:
        return
    names = np.array([n.encode("utf-8") for n in aset.names] + [b""], dtype=object)
    expected = names[aid]  # action_id -1 (continuous motion): no name
    given = labels.astype(object)
    wrong = np.flatnonzero((given != b"") & (given != expected))
    if len(wrong):
        i = int(wrong[0])
        label = given[i].decode("utf-8", "replace")
        if label not in aset.names:
            raise InconsistentLogError(f"{path}: step {i}: action {label!r} is not in the run's action set "
                                 f"({', '.join(aset.names)}) ({len(wrong)} such step(s))")
        raise InconsistentLogError(f"{path}: step {i}: action {label!r} contradicts its action_id {int(aid[i])} "
                             f"({expected[i].decode() if aid[i] >= 0 else 'no action'!r}) ({len(wrong)} such step(s))")


def _at_times(stream: dict[str, np.ndarray], times: np.ndarray) -> dict[str, np.ndarray] | None:
    """The stream's fields at exactly ``times`` (log time), or None where it lacks any of them."""
    t = stream.get("t")
    if t is None or len(t) == 0 or "x" not in stream:
        return None
    order = np.argsort(t, kind="stable")
    ts = t[order]
    k = np.clip(np.searchsorted(ts, times), 0, len(ts) - 1)
    if np.any(ts[k] != times):
        return None
    idx = order[k]
    return {c: v[idx] for c, v in stream.items() if c not in ("t", "stamp")}


def read_steps(paths: Sequence[Path | str] | Path | str, topic_map: TopicMap | None = None, *, on_progress: ProgressFn | None = None,
               workers: int = 1, executor: str = "local", scheduler: str | None = None,
               allow_repeats: bool = False, scratch: Path | None = None) -> StepTable:
    """Read one or more logs into one step table (episodes of different files kept apart).

    ``scratch`` (a folder, e.g. :func:`revtool.core.scratch.scratch_folder`'s): the states go
    to disk as each file is read and the table's state arrays are read-only memory maps of
    them (:mod:`revtool.logs.statestore`; the same values as without); with workers, the
    files are read in batches of :data:`BATCH_PER_WORKER` per worker, so only a batch's
    tables are in memory at once. The folder must outlive the table.

    ``workers > 1`` reads the files in that many worker processes, ``executor="dask"`` on
    the Dask cluster at ``scheduler`` (its workers open the same paths):
    :mod:`revtool.core.parallel`. The table is the same, in the order the paths are given.

    The same log twice (one path given twice, or two paths with the same SHA-256) is
    refused with :class:`UsageError` — its steps would count twice — unless
    ``allow_repeats=True`` asks for exactly that.

    Raises :class:`LogError` (unreadable/damaged file), :class:`TopicError` (missing or
    ambiguous topic) or :class:`StepTableError` (no steps, beam count change), naming the file.

    >>> import tempfile, pathlib, sim_logger
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "k.mcap"
    >>> _ = sim_logger.run("khepera-triangle-v1", "pairs", 20, 1, log)  # a 20-step simulator log
    >>> table = read_steps([log])
    >>> len(table), table.n_channels, table.action_set.names, table.scale
    (20, 8, ('F', 'B', 'L', 'R'), 1000.0)
    """
    tm = topic_map or TopicMap()
    if isinstance(paths, str | Path):
        paths = [paths]
    if not paths:
        raise LogError("no logs given")
    from revtool.core.parallel import check_workers, parallel_map

    check_workers(workers, executor, scheduler)
    if not allow_repeats:
        _refuse_repeats([Path(p) for p in paths])
    k = len(paths)
    tables: list[StepTable] = []
    # each read its own folder in scratch (evaluate reads its --train logs into the same scratch)
    store = None if scratch is None else StateStore(Path(tempfile.mkdtemp(prefix="steps-", dir=scratch)))
    keep = (lambda t: t) if store is None else store.stash
    if workers > 1 or executor != "local":
        # A cluster's workers may read paths this process cannot: they hash what they read.
        reader = _read_one_hashed if executor == "dask" else _read_one
        # Dask: one call (one question to the workers, one note), each table to disk as it arrives;
        # local workers: in batches (joblib runs ahead of what is taken from it).
        batch = k if store is None or executor == "dask" else read_batch(k, workers, executor)
        for first in range(0, k, batch):
            done = None if on_progress is None else (lambda i, n, f=first: on_progress(1000 * (f + i), 1000 * k))
            tables += parallel_map(reader, [Path(p) for p in paths[first:first + batch]], tm, None, workers=workers,
                                   executor=executor, scheduler=scheduler, on_done=done, each=keep)  # fmt: skip
    for i, p in enumerate(paths if not tables else ()):
        cb = None
        if on_progress is not None:

            def cb(done: int, total: int, i: int = i) -> None:
                on_progress(i * 1000 + (1000 * done // max(total, 1)), 1000 * k)

        tables.append(keep(_read_one(Path(p), tm, cb)))
    states = None if store is None else store.finish()
    if len(tables) == 1:
        one = tables[0] if states is None else replace(tables[0], state_before=states[0], state_after=states[1])
        return _warn(one, paths)
    if not allow_repeats:
        _refuse_same_content(tables)
    try:
        out = concat(tables, states=states)
    except RevtoolError as err:
        raise StepTableError(f"{', '.join(str(p) for p in paths)}: {err}") from err
    merged = dict(out.meta)
    for key in TREATMENTS:
        if any(key in t.meta for t in tables):
            merged[key] = sum(int(t.meta.get(key, 0) or 0) for t in tables)
    for key in ("step_end", "pose_before", "pose_after", "object_before", "object_after"):
        if all(key in t.meta for t in tables):
            merged[key] = np.concatenate([t.meta[key] for t in tables])
    merged["per_file"] = [dict(t.meta) for t in tables]
    merged["log_warnings"] = [f"{p}: {w}" for p, t in zip(paths, tables, strict=True) for w in t.meta.get("log_warnings", ())]
    if not merged["log_warnings"]:
        del merged["log_warnings"]
    sources = {t.meta.get("collision_labels") for t in tables}
    if len(sources) > 1:
        merged["collision_labels"] = "; ".join(f"{p}: {t.meta.get('collision_labels')}" for p, t in zip(paths, tables, strict=True))
    return _warn(replace(out, meta=merged), paths)


def _warn(table: StepTable, paths: Sequence[Path | str]) -> StepTable:
    """Each of the table's ``log_warnings`` as a :class:`LogWarning` naming its file (the CLI
    prints one ``warning:`` line each; ``inspect`` collects them instead)."""
    for w in table.meta.get("log_warnings", ()):
        warnings.warn(w if len(paths) > 1 else f"{paths[0]}: {w}", LogWarning, stacklevel=3)
    return table


def _refuse_repeats(paths: list[Path]) -> None:
    """The same log given twice would count every step twice: refused, before reading."""
    seen: dict[Path, Path] = {}
    for p in paths:
        key = p.resolve() if p.exists() else p
        if key in seen:
            raise UsageError(f"{p}: the same log is given twice ({seen[key]}); its steps would be counted twice")
        seen[key] = p


def _refuse_same_content(tables: list[StepTable]) -> None:
    """Two names for one log (a copy, a link): the same SHA-256 is refused like the same path.
    Only logs of equal size can have the same content: only those are hashed here."""
    from collections import Counter

    sources = [src for t in tables for src in t.sources]
    n_of_size = Counter(src.size for src in sources)
    seen: dict[str, str] = {}
    for src in sources:
        if src.size is not None and n_of_size[src.size] == 1:
            continue
        if src.sha256 and src.sha256 in seen:
            raise UsageError(f"{src.path}: the same log as {seen[src.sha256]} (SHA-256 {src.sha256[:12]}...); "
                             "its steps would be counted twice")
        seen[src.sha256] = src.path


__all__ = ["TREATMENTS", "find_topic", "norm_topic", "read_steps", "topic_types"]
