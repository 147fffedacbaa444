"""What is in a log: format, duration, topics, beams per scan, and its steps when it has any."""

from __future__ import annotations

import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.digests import sha256_file
from revtool.core.errors import InconsistentLogError, LogError, LogWarning, StepTableError, TopicError
from revtool.logs import kinds
from revtool.logs.messages import (
    T_ODOM,
    T_TWIST,
    TREATMENTS,
    collect_topics,
    find_topic,
    read_run_info,
    state_topic,
    topic_types,
)
from revtool.logs.reader import open_log
from revtool.logs.topicmap import TopicMap
from revtool.logs.verdict import RECORD, verdict
from revtool.logs.verify import check_log
from revtool.pairs.auto_actions import read_with_actions


def _scan_summary(data: dict[str, np.ndarray]) -> dict[str, Any]:
    if "ranges" not in data:
        return {"messages": 0, "beams": None}
    r = data["ranges"]
    return {
        "messages": int(r.shape[0]),
        "beams": int(r.shape[1]),
        "angle_min_deg": float(np.degrees(data["angle_min"][0])),
        "angle_max_deg": float(np.degrees(data["angle_max"][0])),
        "range_min": float(data["range_min"][0]),
        "range_max": float(data["range_max"][0]),
        "nan": int(np.isnan(r).sum()),
        "pos_inf": int(np.isposinf(r).sum()),
        "neg_inf": int(np.isneginf(r).sum()),
        "negative": int((np.isfinite(r) & (r < 0)).sum()),
        "above_range_max": int((np.isfinite(r) & (r > data["range_max"][:, None])).sum()),
    }


def inspect_log(path: Path | str, topic_map: TopicMap | None = None) -> dict[str, Any]:
    """A JSON-able description of one log (see docs/logs.md, ``revtool inspect``).

    Unreadable files raise :class:`LogError`, a named topic that is not there
    :class:`TopicError`. Problems that only concern steps (no
    odometry, several scan topics to choose from, a beam count change) do not fail the
    inspection: they are reported under ``steps_note``.

    >>> import tempfile, pathlib, sim_logger
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "k.mcap"
    >>> _ = sim_logger.run("khepera-triangle-v1", "pairs", 20, 1, log)  # a 20-step simulator log
    >>> info = inspect_log(log)
    >>> info["format"], info["steps"]["count"], info["scans"]["/scan"]["beams"]
    ('mcap', 20, 8)
    """
    path = Path(path)
    tm = topic_map or TopicMap()
    with open_log(path, tm.ros_distro) as (reader, fmt):
        check = check_log(path, fmt, reader)  # an inconsistent summary or index is an error
        types = topic_types(reader)
        # Where the summary's statistics disagree with the log's indexes, the indexes count.
        counts = check.counts or {}
        topics: list[dict[str, Any]] = [
            {"topic": c.topic, "type": c.msgtype, "count": int(counts.get(c.topic, c.msgcount))}
            for c in sorted(reader.connections, key=lambda c: c.topic)
        ]
        start, end = int(reader.start_time), int(reader.end_time)
        messages = int(reader.message_count)
        if check.counts is not None:
            messages = sum(int(t["count"]) for t in topics)
            start, end = check.start_ns or 0, check.end_ns or 0
        # A topic the user named must exist (and have the right type), even for inspect.
        if tm.scan_topic:
            state_topic(types, tm.scan_topic, path)
        for wanted, accept, role, flag in (
            (tm.odom_topic, (T_ODOM,), "Odometry", "--odom-topic"),
            (tm.cmd_vel_topic, T_TWIST, "Twist", "--cmd-vel-topic"),
        ):
            if wanted:
                find_topic(types, wanted, accept, role, path, flag)
        run = read_run_info(reader, path, types)
        scans: dict[str, Any] = {}
        state_kinds = {t: k.name for t in sorted(types) if (k := kinds.of_type(types[t])) is not None and k.state is not None}
        scan_topics = list(state_kinds)
        state = (run or {}).get("state")
        try:
            data = collect_topics(reader, path, state_kinds, None, state_params=state if isinstance(state, dict) else None)
            scans = {t: _scan_summary(data[t]) for t in scan_topics}
        except (StepTableError, TopicError) as err:  # a beam count change, a topic on interleaved channels
            scans = {t: {"error": str(err)} for t in scan_topics}
    duration = (end - start) * 1e-9 if messages else 0.0
    summary: dict[str, Any] = {
        "path": str(path),
        "format": fmt,
        "sha256": sha256_file(path),
        "messages": messages,
        "start_ns": start if messages else None,
        "end_ns": end if messages else None,
        "duration_s": duration,
        "topics": topics,
        "scans": scans,
        "run_info": run,
        "steps": None,
        "steps_note": None,
        "verified": list(check.checked),
        "warnings": list(check.warnings),
        "verdict": None,
    }
    try:
        with warnings.catch_warnings():  # they are in the table's meta: shown once, with the log
            warnings.simplefilter("ignore", LogWarning)
            table = read_with_actions([path], tm)
    except InconsistentLogError:
        raise  # not a matter of which topics to read: the log contradicts itself
    except (TopicError, StepTableError) as err:
        summary["steps_note"] = str(err).removeprefix(f"{path}: ")
        summary["verdict"] = {"learnable": False, "reversals": {}, "candidates": {}, "total": 0, "candidates_total": 0,
                              "line": f"cannot learn: no steps ({summary['steps_note']}); {RECORD}"}  # fmt: skip
        return summary
    except LogError:
        raise
    names = table.action_names()
    counts = Counter(str(n) for n in names if n)
    steps: dict[str, Any] = {
        "count": len(table),
        "source": table.meta.get("step_source"),
        "segmented": table.meta.get("source") == "segmented",
        "scan_topic": table.meta.get("scan_topic"),
        "channels": table.n_channels,
        "scale": table.scale,
        "episodes": len(np.unique(table.episode)) if len(table) else 0,
        "actions": dict(counts),
        "reverse": dict(table.action_set.reverse) if table.action_set else {},
        "collisions": int(table.collision[table.collision_known].sum()) if table.collision_known.any() else None,
        "collision_known": bool(table.collision_known.all()) if len(table) else False,
        "collision_source": table.meta.get("collision_source"),
        "collision_labels": table.meta.get("collision_labels"),
        "auto_actions": _auto_summary(table.meta.get("auto_actions")),
        "m_trans": _stats(table.action_vec[:, 0]),
        "m_rot": _stats(table.action_vec[:, 1]),
    }
    for key in TREATMENTS:
        if key in table.meta:
            steps[key] = int(table.meta[key] or 0)
    summary["steps"] = steps
    summary["warnings"] = list(table.meta.get("log_warnings", check.warnings))
    summary["verdict"] = verdict(table)
    return summary


def _auto_summary(report: dict[str, Any] | None) -> dict[str, Any] | None:
    if not report:
        return None
    keep = ("method", "k", "silhouette", "actions", "reverse", "reverse_method", "unpaired", "reason")
    return {k: report[k] for k in keep if k in report}


def _stats(x: np.ndarray) -> dict[str, float] | None:
    if len(x) == 0:
        return None
    return {"min": float(x.min()), "mean": float(x.mean()), "max": float(x.max()), "mean_abs": float(np.abs(x).mean())}


__all__ = ["inspect_log"]
