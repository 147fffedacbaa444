"""Steps of a log without ``/revtool/action``: a real robot's bag, a robot-style simulator log,
or a revtool log read with an explicit motion topic (docs/design.md, 'Topic maps for robot bags').

1. **Topics.** The state is the LaserScan (``scan_topic``, or the only one). The motion:
   velocity commands (``cmd_vel_topic``, or a Twist topic named ``/cmd_vel``, or the only
   one) and odometry (``odom_topic``, or ``/odom``, or the only Odometry topic). Steps are
   segmented from the commands when the log has them (a step's action is then what was
   commanded, also when an obstacle stopped the robot), else from the odometry; an explicit
   ``odom_topic`` segments from the odometry. The other topic, when present, gives the
   achieved (or commanded) motion for the stall labels.
2. **Steps** (:mod:`revtool.logs.segment`): motions between stationary periods, split where
   the kind of motion changes and into pieces of at most ``max_step_s``; action =
   ``[signed path length, heading change]``.
3. **States**: the scan inside the stationary period just before the step's start (the last
   one there) and just after its end (the first one there), where the robot stands still;
   for a boundary inside a motion the scan nearest in time (``meta["max_scan_offset_s"]``
   says how far the farthest one was).
4. **Collision labels** (:mod:`revtool.logs.labels`): a bumper topic, else stalls (commanded
   vs achieved motion), else unknown; ``meta["collision_source"]`` states which. A step the
   derived labels cannot cover (no command or odometry around it) is dropped, counted as
   ``dropped_unlabelled_steps``, so a labelled table is labelled everywhere.
5. **Actions**: snapped to the topic map's ``[snap]`` action set, clustered automatically
   (``"auto"``, the default), or none (``"none"``: ``action_id`` -1). The reader only
   snaps: it records the mode in ``meta["snap_actions"]`` (``"snapped"``, ``"auto"`` or
   ``"none"``) and leaves ``action_id`` -1 for ``"auto"``; the action set and its reverse
   pairs are derived after reading, over all the logs read together, by
   :func:`revtool.pairs.with_auto_actions`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.errors import StepTableError, TopicError
from revtool.core.steptable import ActionSet, StepTable
from revtool.logs import kinds
from revtool.logs import labels as lab
from revtool.logs.messages import (
    ACTION_TOPIC,
    T_ODOM,
    T_TWIST,
    ProgressFn,
    ScanPrep,
    collect_topics,
    drop_nan_steps,
    find_topic,
    no_state_topic,
    norm_topic,
    run_scale,
    set_states,
    stamp_warning,
    state_topic,
    topic_listing,
)
from revtool.logs.segment import (
    Segments,
    achieved_motion,
    clean_odometry,
    commanded_motion,
    from_cmd_vel,
    from_odometry,
    snap,
)
from revtool.logs.topicmap import TopicMap

T_HAZARD = kinds.get("hazard").types[0]
T_BOOL = kinds.get("bool").types[0]


def _pick(types: dict[str, str], accept: tuple[str, ...], prefer: str) -> tuple[str | None, str]:
    """The topic of an accepted type named ``prefer``, or the only one; (None, why) otherwise."""
    cands = sorted(t for t, ty in types.items() if ty in accept)
    named = [t for t in cands if norm_topic(t) == prefer]
    if named:
        return named[0], ""
    if len(cands) == 1:
        return cands[0], ""
    return None, (f"several ({', '.join(cands)})" if cands else "none")


def motion_topics(types: dict[str, str], tm: TopicMap, path: Path) -> tuple[str | None, str | None, str, dict[str, str]]:
    """``(cmd_vel topic, odometry topic, segment from "twist"|"odom", notes)`` (module docstring)."""
    notes: dict[str, str] = {}
    cmd = find_topic(types, tm.cmd_vel_topic, T_TWIST, "Twist", path, "--cmd-vel-topic") if tm.cmd_vel_topic else None
    odom = find_topic(types, tm.odom_topic, (T_ODOM,), "Odometry", path, "--odom-topic") if tm.odom_topic else None
    if cmd is None:
        cmd, why = _pick(types, T_TWIST, "/cmd_vel")
        if cmd is None and why != "none":
            notes["cmd_vel"] = f"{why} Twist topics; choose one with --cmd-vel-topic"
    if odom is None:
        odom, why = _pick(types, (T_ODOM,), "/odom")
        if odom is None and why != "none":
            notes["odometry"] = f"{why} Odometry topics; choose one with --odom-topic"
    if tm.odom_topic:
        kind = "odom"
    elif cmd is not None:
        kind = "twist"
    elif odom is not None:
        kind = "odom"
    else:
        if notes:
            raise TopicError(f"{path}: " + "; ".join(notes.values()))
        raise StepTableError(
            f"{path}: no steps: the log has no {ACTION_TOPIC} actions and no odometry or cmd_vel topic to segment "
            f"them from (topics: {topic_listing(types)}); name one with --odom-topic or --cmd-vel-topic"
        )
    return cmd, odom, kind, notes


# Topics whose conventional name says what they hold: one of another type is not used (the
# steps or labels then come from elsewhere), and the reading says so in a warning.
CONVENTIONAL = (("/scan", kinds.get("scan").types, "state"), ("/cmd_vel", T_TWIST, "velocity commands"),
                ("/odom", (T_ODOM,), "odometry"), ("/hazard_detection", (T_HAZARD,), "bumper"))  # fmt: skip


def misnamed_topics(types: dict[str, str], tm: TopicMap) -> list[tuple[str, str, str]]:
    """``(topic, accepted types, role)`` of each conventionally named topic of another type whose
    role the topic map does not give to a named topic."""
    named = {"state": tm.scan_topic, "velocity commands": tm.cmd_vel_topic, "odometry": tm.odom_topic,
             "bumper": tm.bumper_topic}  # fmt: skip
    out = []
    for name, accept, role in CONVENTIONAL:
        if named[role] or (role == "bumper" and tm.collision_labels in ("stall", "none")):
            continue
        for topic, ty in types.items():
            if norm_topic(topic) == name and ty not in accept:
                out.append((topic, " or ".join(accept), role))
    return out


def bumper_topic(types: dict[str, str], tm: TopicMap, path: Path) -> tuple[str, str] | None:
    """``(topic, decoder kind)`` of the bumper/hazard topic, or None."""
    if tm.bumper_topic:
        topic = find_topic(types, tm.bumper_topic, kinds.types_of("bumper"), "bumper", path, "bumper_topic")
        assert topic is not None
        kind = kinds.of_type(types[topic])
        assert kind is not None
        return topic, kind.name
    hz = sorted(t for t, ty in types.items() if ty == T_HAZARD)
    if len(hz) > 1:
        raise TopicError(f"{path}: several hazard topics ({', '.join(hz)}); choose one with bumper_topic in the topic map")
    return (hz[0], "hazard") if hz else None


def _scan_index(ts: np.ndarray, times: np.ndarray, lo: np.ndarray, hi: np.ndarray, last: bool) -> tuple[np.ndarray, np.ndarray]:
    """Index into sorted scan times ``ts`` for each boundary: the last (``last``) or first scan
    within ``[lo, hi]`` when there is one, else the nearest; and the offset from the boundary."""
    n = len(ts)
    k = np.clip(np.searchsorted(ts, times), 1, n - 1) if n > 1 else np.zeros(len(times), np.int64)
    if n > 1:
        k = np.where(np.abs(times - ts[k - 1]) <= np.abs(ts[k] - times), k - 1, k)
    if last:
        j = np.searchsorted(ts, hi, side="right") - 1
        inside = (j >= 0) & (ts[np.clip(j, 0, n - 1)] >= lo)
    else:
        j = np.searchsorted(ts, lo, side="left")
        inside = (j < n) & (ts[np.clip(j, 0, n - 1)] <= hi)
    k = np.where(inside, np.clip(j, 0, n - 1), k)
    return k, np.abs(ts[k] - times)


def read_segmented(reader: Any, path: Path, types: dict[str, str], run: dict[str, Any] | None, tm: TopicMap,
                   on_progress: ProgressFn | None) -> StepTable:  # fmt: skip
    """A step table segmented from the log's motion topics (module docstring)."""
    state_obj = (run or {}).get("state")
    run_state: dict[str, Any] = state_obj if isinstance(state_obj, dict) else {}
    scan_name = tm.scan_topic or run_state.get("topic")
    found = state_topic(types, scan_name, path)
    if found is None:
        raise no_state_topic(types, path)
    scan, state_kind = found
    cmd, odom, kind, notes = motion_topics(types, tm, path)
    bump = bumper_topic(types, tm, path) if tm.collision_labels in ("auto", "bumper") else None
    scale = tm.scale if tm.scale is not None else run_scale(run_state, path)
    prep = ScanPrep(path, scan, tm.channels)
    wanted = {scan: state_kind.name, **({cmd: "twist"} if cmd else {}), **({odom: "odom"} if odom else {})}
    if bump is not None:
        wanted[bump[0]] = bump[1]
    data = collect_topics(reader, path, wanted, on_progress, prep, run_state)
    sc = data[scan]
    if "ranges" not in sc:
        raise StepTableError(f"{path}: {scan} has no messages")
    motion = cmd if kind == "twist" else odom
    assert motion is not None
    mo = data[motion]
    opts = {"still_speed": tm.still_speed, "still_turn_rate": tm.still_turn_rate, "max_step_s": tm.max_step_s,
            "min_motion": tm.min_motion, "min_piece_s": tm.min_piece_s}  # fmt: skip
    seg: Segments
    if kind == "odom":
        if "x" not in mo:
            raise StepTableError(f"{path}: {motion} has no messages")
        seg = from_odometry(mo["t"], mo["x"], mo["y"], mo["yaw"], qnorm=mo.get("qnorm"), stamp=mo.get("stamp"),
                            source=f"{path}: {motion}", **opts)  # fmt: skip
    else:
        if "v" not in mo:
            raise StepTableError(f"{path}: {motion} has no messages")
        seg = from_cmd_vel(mo["t"], mo["v"], mo["w"], **opts)
    n = len(seg)
    if n == 0:
        raise StepTableError(f"{path}: no steps segmented from {motion}: {seg.reason}")
    ts_order = np.argsort(sc["t"], kind="stable")
    ts = sc["t"][ts_order]
    kb, ob = _scan_index(ts, seg.start, seg.still_since, seg.start, last=True)
    ka, oa = _scan_index(ts, seg.end, seg.end, seg.still_until, last=False)
    # A step whose state before and after is one scan (too few scans for the steps) says
    # nothing about what its action did: counted and warned about.
    same_scan = kb == ka
    # Commanded and achieved motion over each step, for the stall labels.
    commanded = achieved = None
    treatments = dict(seg.treatments)
    if cmd is not None and "v" in data[cmd]:
        c = data[cmd]
        commanded = seg.action if kind == "twist" else commanded_motion(c["t"], c["v"], c["w"], seg.start, seg.end)
    if odom is not None and "x" in data[odom]:
        o = data[odom]
        if kind == "odom":
            achieved = seg.action
        else:
            t_o, x_o, y_o, yaw_o, tr = clean_odometry(o["t"], o["x"], o["y"], o["yaw"], o.get("qnorm"), o.get("stamp"),
                                                      source=f"{path}: {odom}")  # fmt: skip
            for key, val in tr.items():
                treatments[key] = treatments.get(key, 0) + val
            achieved = achieved_motion(t_o, x_o, y_o, yaw_o, seg.start, seg.end)
    bumper_info = None
    if bump is not None:
        b = data[bump[0]]
        bt = b.get("t", np.zeros(0, np.int64))
        hit = b.get("hit", np.zeros(len(bt), bool))
        period = int(np.median(np.diff(np.sort(bt)))) if len(bt) > 1 else 0
        bumper_info = {"topic": bump[0], "type": types[bump[0]], "t": bt[hit], "messages": len(bt), "period_ns": period}
    labels = lab.derive(seg.start, seg.end, mode=tm.collision_labels, bumper=bumper_info, commanded=commanded,
                        achieved=achieved, motion_topics=(cmd, odom))  # fmt: skip
    aid = np.full(n, -1, np.int64)
    aset = tm.snap_actions if isinstance(tm.snap_actions, ActionSet) else None
    snap_err = None
    if aset is not None:
        aid, err = snap(seg.action, aset.vectors())
        snap_err = float(err.mean())
    kw: dict[str, Any] = {
        "action_id": aid, "action_vec": seg.action,
        "collision": labels.collision, "collision_known": labels.known, "completed": labels.completed,
        "t": seg.start, "episode": np.zeros(n, np.int64), "end": seg.end, "scan_offset": np.maximum(ob, oa),
    }  # fmt: skip
    set_states(sc, ts_order[kb], ts_order[ka], scale, kw)
    # Derived labels cover every step or none: a step they cannot label (no command or no
    # odometry around it) is dropped like a NaN step (counted; its neighbours become episodes).
    unlabelled = ~labels.known & ~kw["nan_step"] if labels.source != "none" else np.zeros(n, bool)
    kw["nan_step"] = kw["nan_step"] | unlabelled
    dropped = drop_nan_steps(kw) - int(unlabelled.sum())
    end, offset = kw.pop("end"), kw.pop("scan_offset")
    n_stamps, stamp_line = stamp_warning(sc, scan)
    warnings = _warnings(types, tm, scan, motion, labels, same_scan, len(ts)) + ([stamp_line] if stamp_line else [])
    meta: dict[str, Any] = {
        "source": "segmented", "step_source": motion, "segmented_from": kind, "scan_topic": scan,
        "cmd_vel_topic": cmd, "odom_topic": odom, "motion_notes": notes,
        "step_end": end, "max_scan_offset_s": float(offset.max()) * 1e-9 if len(offset) else 0.0,
        "dropped_partial_steps": seg.dropped_partial, "dropped_tiny_steps": seg.dropped_tiny, "split_steps": seg.split,
        "dropped_nan_steps": dropped, "dropped_unlabelled_steps": int(unlabelled.sum()), "snap_mean_error": snap_err, **treatments, **prep.meta(),
        "collision_source": labels.source, "collision_labels": labels.description, "labels": labels.detail,
        "stamp_mismatch_scans": n_stamps, "same_scan_steps": int(same_scan.sum()),
        "snap_actions": "snapped" if aset is not None else str(tm.snap_actions),
    }  # fmt: skip
    if warnings:
        meta["log_warnings"] = warnings
    if run is not None:
        meta["run_info"] = run
    # Automatic actions are found after reading, over all the logs read together (revtool.pairs.with_auto_actions).
    return StepTable(**kw, channels=prep.names, scale=scale, action_set=aset, meta=meta)


def _warnings(types: dict[str, str], tm: TopicMap, scan: str, motion: str, labels: lab.Labels, same_scan: np.ndarray,
              n_scans: int) -> list[str]:
    """What a reader of this table must be told (``meta["log_warnings"]``, one ``warning:`` line each)."""
    out = []
    for topic, accept, role in misnamed_topics(types, tm):
        used = {"state": f"the state is {scan}", "velocity commands": f"the steps are segmented from {motion}",
                "odometry": f"the steps are segmented from {motion}",
                "bumper": f"collision labels: {labels.source}"}[role]  # fmt: skip
        out.append(f"{topic} is a {types[topic]}, not a {accept}: it is not used as the {role} ({used}); name the topic "
                   "to use in the topic map if this is not what you want")  # fmt: skip
    if tm.collision_labels == "stall" and labels.source != "stall":
        out.append(f'collision_labels = "stall": no step is labelled ({labels.description.removeprefix("none: ")})')
    n_same = int(same_scan.sum())
    if n_same:
        out.append(f"{n_same} of {len(same_scan)} steps have the same {scan} message as their state before and after "
                   f"({n_scans} scans for {len(same_scan)} steps): their states say nothing about what their action did; "
                   "record the scans more often than the steps")  # fmt: skip
    return out


__all__ = ["CONVENTIONAL", "T_BOOL", "T_HAZARD", "bumper_topic", "misnamed_topics", "motion_topics", "read_segmented"]
