"""Collision labels for logs without ground truth (docs/logs.md), with their source stated.

A real robot's bag has no collision flag. Two sources stand in for it, in this order
(``collision_labels = "auto"`` in the topic map; ``"bumper"``, ``"stall"`` or ``"none"``
force one):

1. **bumper**: a hazard/bumper topic — ``irobot_create_msgs/msg/HazardDetectionVector``
   (iRobot Create 3 / TurtleBot 4 ``/hazard_detection``; a ``BUMP`` or ``STALL``
   detection counts), or ``std_msgs/msg/Bool`` (``True`` = pressed) named by
   ``bumper_topic``. A step is a collision when a detection falls within the step, up to
   one publication period of the topic after its end (a sample reports what happened
   since the previous one).
2. **stall** (thesis App. B: the reward is "proportional to the unfinished part of the
   motion"): the *commanded* motion (the velocity commands integrated over the step) against
   the *achieved* motion (the odometry over the step), both ``[signed path length, heading
   change]``. Components are divided by their 95th-percentile magnitude among the commands,
   and ``completed`` = the achieved motion's projection on the commanded one, as a fraction
   of it (1 = done, 0 = stuck). A step is a collision when ``completed`` falls below the
   noise floor of free motion, chosen from the data: ``median - STALL_K x 1.4826 MAD`` of the
   completions (the spread at least ``MIN_SPREAD``; most steps must move freely: with a median
   below 0.5 there is no free-motion mode, and with fewer than ``MIN_STEPS`` steps no noise
   floor: then no step is labelled, source "none", never "0 collisions"). Any unfinished part beyond the
   odometry's noise counts, as in App. B's reward, where every collision is penalised.

Whatever the source, ``completed`` (clipped to [0, 1]) is known wherever commands and
odometry are, so Q-learning's App. B reward uses the same derived signal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

SOURCES = ("auto", "bumper", "stall", "none")
STALL_K = 4.0
MIN_SPREAD = 0.005
MIN_STEPS = 10


@dataclass(frozen=True)
class Labels:
    """Derived per-step labels and where they came from."""

    collision: np.ndarray  # (N,) bool
    known: np.ndarray  # (N,) bool
    completed: np.ndarray  # (N,) float, NaN where unknown
    source: str  # "bumper" | "stall" | "none"
    description: str  # one line for every output
    detail: dict[str, Any] = field(default_factory=dict)


def completion(commanded: np.ndarray, achieved: np.ndarray) -> np.ndarray:
    """(N,) fraction of the commanded motion achieved (module docstring); NaN where unknown.

    >>> completion(np.array([[0.15, 0.0], [0.0, 0.7]]), np.array([[0.15, 0.0], [0.0, 0.35]])).tolist()
    [1.0, 0.5]
    """
    c = np.asarray(commanded, np.float64)
    a = np.asarray(achieved, np.float64)
    ok = np.isfinite(c).all(axis=1) & np.isfinite(a).all(axis=1)
    scale = np.ones(2)
    if ok.any():
        for k in range(2):
            q = float(np.quantile(np.abs(c[ok, k]), 0.95))
            scale[k] = q if q > 0 else 1.0
    cn, an = c / scale, a / scale
    norm2 = (cn * cn).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = (an * cn).sum(axis=1) / norm2
    return np.where(ok & (norm2 > 1e-12), frac, np.nan)


def stall_threshold(completed: np.ndarray) -> tuple[float | None, dict[str, Any]]:
    """The completion below which a step counts as stalled (module docstring), or None.

    >>> cut, info = stall_threshold(np.r_[np.full(90, 1.0), np.full(10, 0.2)])
    >>> round(cut, 2), info["below"]
    (0.98, 10)
    """
    c = completed[np.isfinite(completed)]
    info: dict[str, Any] = {"method": f"noise floor: median - {STALL_K:g} x 1.4826 MAD of completed "
                            f"(spread at least {MIN_SPREAD:g})", "steps": len(c)}  # fmt: skip
    if len(c) < MIN_STEPS:
        info["reason"] = f"too few steps with commands and odometry ({len(c)} < {MIN_STEPS})"
        return None, info
    med = float(np.median(c))
    spread = max(1.4826 * float(np.median(np.abs(c - med))), MIN_SPREAD)
    cut = med - STALL_K * spread
    info.update({"median": med, "spread": spread, "below": int((c < cut).sum())})
    if med < 0.5:
        info["reason"] = f"the median step completes only {med:.2f} of its commanded motion: no free-motion mode to measure stalls against"
        return None, info
    return cut, info


def from_bumper(event_t: np.ndarray, start: np.ndarray, end: np.ndarray, period_ns: int) -> np.ndarray:
    """(N,) bool: a bumper event within [start, end + period] of each step.

    >>> from_bumper(np.array([15]), np.array([0, 10, 20]), np.array([5, 14, 25]), period_ns=2).tolist()
    [False, True, False]
    """
    ev = np.sort(np.asarray(event_t, np.int64))
    if len(ev) == 0:
        return np.zeros(len(start), bool)
    first = np.searchsorted(ev, start, side="left")
    last = np.searchsorted(ev, end + period_ns, side="right")
    return np.asarray(last > first)


def derive(start: np.ndarray, end: np.ndarray, *, mode: str = "auto", bumper: dict[str, Any] | None = None,
           commanded: np.ndarray | None = None, achieved: np.ndarray | None = None,
           motion_topics: tuple[str | None, str | None] = (None, None)) -> Labels:  # fmt: skip
    """Labels for steps ``[start, end]`` from what the log has (module docstring).

    ``bumper``: ``{"topic", "type", "t" (event times), "messages", "period_ns"}`` when the
    log has a bumper topic; ``commanded``/``achieved``: (N, 2) motions (or None);
    ``motion_topics``: the (cmd_vel, odometry) topic names for the description.
    """
    n = len(start)
    completed = np.full(n, np.nan)
    if commanded is not None and achieved is not None:
        completed = completion(commanded, achieved)
    comp01 = np.clip(completed, 0.0, 1.0)
    none = np.zeros(n, bool)
    cmd_topic, odom_topic = motion_topics
    if mode == "none":
        return Labels(none, none, comp01, "none", "none (collision_labels = \"none\")")
    if mode in ("auto", "bumper") and bumper is not None:
        coll = from_bumper(bumper["t"], start, end, int(bumper["period_ns"]))
        desc = f"bumper {bumper['topic']} ({bumper['type']}): {int(coll.sum())} of {n} steps with a detection"
        detail = {"topic": bumper["topic"], "type": bumper["type"], "messages": int(bumper["messages"]),
                  "detections": len(bumper["t"]), "window": "step start .. end + one publication period",
                  "period_s": bumper["period_ns"] * 1e-9}  # fmt: skip
        return Labels(coll, np.ones(n, bool), comp01, "bumper", desc, detail)
    if mode == "bumper":
        return Labels(none, none, comp01, "none", "none: no bumper/hazard topic in the log (collision_labels = \"bumper\")")
    if mode in ("auto", "stall") and commanded is not None and achieved is not None:
        known = np.isfinite(completed)
        if known.any():
            cut, info = stall_threshold(completed[known])
            detail = {"commanded": cmd_topic, "achieved": odom_topic, "threshold": cut, **info,
                      "unknown_steps": int((~known).sum())}  # fmt: skip
            if cut is None:  # no noise floor to measure stalls against: no labels, not "0 collisions"
                desc = f"none: no stall labels from commanded {cmd_topic} vs achieved {odom_topic} ({info['reason']})"
                return Labels(none, none, comp01, "none", desc, detail)
            coll = known & (completed < cut)
            desc = f"stall: commanded {cmd_topic} vs achieved {odom_topic}, completed < {cut:.3g} ({int(coll.sum())} stalls)"
            return Labels(coll, known, comp01, "stall", desc, detail)
    why = "no bumper/hazard topic"
    if commanded is None or achieved is None:
        why += f", and {'no odometry' if achieved is None else 'no cmd_vel'} to compare the commanded motion with"
    return Labels(none, none, comp01, "none", f"none: {why}")


__all__ = ["MIN_SPREAD", "MIN_STEPS", "SOURCES", "STALL_K", "Labels", "completion", "derive", "from_bumper",
           "stall_threshold"]
