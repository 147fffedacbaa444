"""Segmenting continuous motion into steps (SPEC §3: real bags carry no discrete actions).

A step is a motion between two stationary periods. From odometry, an interval between
consecutive samples is *moving* when the robot translated faster than ``still_speed`` or
turned faster than ``still_turn_rate`` (pose differences over the interval; a duplicate
time stamp counts as the median sampling interval). A maximal run of moving intervals is
one step; its action is the odometry delta in the start pose's frame:
``m_trans`` = displacement along the start heading (signed), ``m_rot`` = change of the
(unwrapped) yaw. From velocity commands (zero-order hold between messages), a run of
non-zero commands is one step and its action is the integrated command
``[∫v dt, ∫w dt]`` (the commanded motion).

Motions that touch the beginning or end of the log have no stationary period on that
side: they are dropped (``partial``). Steps moving less than ``min_motion`` (in metres
and radians) are dropped (``tiny``). With ``max_step_s > 0`` long motions are split into
consecutive pieces of at most that duration (for logs of continuous driving).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Segments:
    """Segmented steps: start/end times (int ns) and actions ``[m_trans, m_rot]``."""

    start: np.ndarray
    end: np.ndarray
    action: np.ndarray
    dropped_partial: int = 0
    dropped_tiny: int = 0


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop (exclusive) indices of the runs of True in ``mask``."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    d = np.diff(m.astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def _split(t0: int, t1: int, max_ns: int) -> np.ndarray:
    if max_ns <= 0 or t1 - t0 <= max_ns:
        return np.array([t0, t1], np.int64)
    k = int(np.ceil((t1 - t0) / max_ns))
    return np.rint(np.linspace(t0, t1, k + 1)).astype(np.int64)


def _finish(start: list[int], end: list[int], act: list[np.ndarray], partial: int, min_motion: float) -> Segments:
    s = np.array(start, np.int64)
    e = np.array(end, np.int64)
    a = np.array(act, np.float64).reshape(-1, 2)
    keep = (np.abs(a[:, 0]) >= min_motion) | (np.abs(a[:, 1]) >= min_motion)
    return Segments(s[keep], e[keep], a[keep], partial, int((~keep).sum()))


def from_odometry(
    t: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, *,
    still_speed: float, still_turn_rate: float, max_step_s: float = 0.0, min_motion: float = 0.0,
) -> Segments:  # fmt: skip
    """Steps from odometry samples (times int ns, sorted)."""
    order = np.argsort(t, kind="stable")
    t, x, y = t[order], x[order], y[order]
    yaw_u = np.unwrap(yaw[order])
    if len(t) < 2:
        return Segments(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)))
    dt = np.diff(t) * 1e-9
    pos = dt[dt > 0]
    dt_eff = np.maximum(dt, float(np.median(pos)) if len(pos) else 1.0)
    dist = np.hypot(np.diff(x), np.diff(y))
    rot = np.abs(np.diff(yaw_u))
    moving = (dist > still_speed * dt_eff) | (rot > still_turn_rate * dt_eff)
    run_start, run_stop = _runs(moving)
    n_int = len(moving)
    starts: list[int] = []
    ends: list[int] = []
    acts: list[np.ndarray] = []
    partial = 0
    max_ns = int(max_step_s * 1e9)
    for a, b in zip(run_start, run_stop, strict=True):
        # Intervals a..b-1 move: samples a (last still) .. b (first still).
        if a == 0 or b == n_int:
            partial += 1
            continue
        cuts = _split(int(t[a]), int(t[b]), max_ns)
        idx = np.searchsorted(t[a : b + 1], cuts, side="left") + a
        idx[-1] = b
        idx = np.unique(idx)
        for i, j in itertools.pairwise(idx):
            c, s = np.cos(yaw_u[i]), np.sin(yaw_u[i])
            dx, dy = x[j] - x[i], y[j] - y[i]
            starts.append(int(t[i]))
            ends.append(int(t[j]))
            acts.append(np.array([dx * c + dy * s, yaw_u[j] - yaw_u[i]]))
    return _finish(starts, ends, acts, partial, min_motion)


def from_cmd_vel(
    t: np.ndarray, v: np.ndarray, w: np.ndarray, *,
    still_speed: float, still_turn_rate: float, max_step_s: float = 0.0, min_motion: float = 0.0,
) -> Segments:  # fmt: skip
    """Steps from velocity commands (times int ns), each held until the next one."""
    order = np.argsort(t, kind="stable")
    t, v, w = t[order], v[order], w[order]
    if len(t) < 2:
        return Segments(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)))
    moving = (np.abs(v) > still_speed) | (np.abs(w) > still_turn_rate)
    dt = np.diff(t) * 1e-9
    # Cumulative commanded motion at each message time (zero-order hold).
    cum_v = np.concatenate([[0.0], np.cumsum(v[:-1] * dt)])
    cum_w = np.concatenate([[0.0], np.cumsum(w[:-1] * dt)])

    def integral(tq: np.ndarray) -> np.ndarray:
        k = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 1)
        h = (tq - t[k]) * 1e-9
        return np.stack([cum_v[k] + v[k] * h, cum_w[k] + w[k] * h], axis=1)

    run_start, run_stop = _runs(moving)
    starts: list[int] = []
    ends: list[int] = []
    acts: list[np.ndarray] = []
    partial = 0
    max_ns = int(max_step_s * 1e9)
    for a, b in zip(run_start, run_stop, strict=True):
        # Commands a..b-1 move; the command at b stops the robot.
        if a == 0 or b == len(t):
            partial += 1
            continue
        cuts = _split(int(t[a]), int(t[b]), max_ns)
        f = integral(cuts)
        for k in range(len(cuts) - 1):
            starts.append(int(cuts[k]))
            ends.append(int(cuts[k + 1]))
            acts.append(f[k + 1] - f[k])
    return _finish(starts, ends, acts, partial, min_motion)


def snap(actions: np.ndarray, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest action of ``vectors`` (A, 2) for each measured action (N, 2).

    Components are compared relative to the action set's largest magnitude per component
    (metres and radians are not commensurable). Returns ``(ids, relative error)``.
    """
    scale = np.max(np.abs(vectors), axis=0)
    scale[scale == 0] = 1.0
    d = np.abs((actions[:, None, :] - vectors[None, :, :]) / scale).sum(axis=2)
    ids = np.argmin(d, axis=1) if len(vectors) else np.full(len(actions), -1)
    err = d[np.arange(len(actions)), ids] if len(actions) and len(vectors) else np.zeros(len(actions))
    return ids.astype(np.int64), err


__all__ = ["Segments", "from_cmd_vel", "from_odometry", "snap"]
