"""Write small, real revtool MCAP logs from arrays, for tests of every module.

    from logfactory import write_log   # tests/ is on sys.path under pytest (conftest.py)

    path = write_log(
        tmp_path / "run.mcap",
        states,                 # (N+1, D) boundary states of one episode, or a list of such
                                # arrays (one per episode), or a tuple (before, after) of (N, D)
        actions,                # N action labels ("F", "B", ...) or ints indexing action_set
        action_vecs=None,       # (N, 2) [m_trans, m_rot]; default: the action set's vectors
        collisions=None,        # (N,) bool ground truth; default all False
        *,
        action_set=None,        # {"F": (0.016, 0.0), ...} or [{"name", "vec"}]; default: the
                                # labels in order of appearance with their first vector
        reverse=None,           # {"F": "B", ...}; default: pairs whose vectors are exact negatives
        episodes=None,          # (N,) episode ids, only with the (before, after) form
        rewards=None, completed=None,   # (N,) floats; default NaN
        scale=1.0,              # run info state scale; ranges written = states / scale
        scenario="test-v1", seed=0, pattern="pairs",
        step_ns=500_000_000,    # duration of one step on the simulation clock
        angle_min=-pi, angle_increment=None (2 pi / D), range_min=0.0, range_max=None (inf),
        odom=True,              # also write /odom, /ground_truth, /tf at boundaries, /cmd_vel
        run_info=None,          # extra/overriding run-info keys
        compression="zstd",     # MCAP chunk compression: "zstd", "lz4" or "none"
    ) -> Path

Layout written: the (N+1, D) form writes one /scan per boundary and steps back to back;
the (before, after) form writes two scans per step (start, end) with steps separated by
a gap, so every step's states are exactly ``before[i]`` / ``after[i]``. Ranges are stored as
float32: values exactly representable in float32 (e.g. integers with ``scale=1``)
round-trip exactly; others within float32 precision. NaN/inf in ``states`` are written
as given (REP 117 tests).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sim_logger.mcap_log import RunLogWriter


def _action_set(
    names: list[str], vecs: np.ndarray, action_set: Mapping[str, Sequence[float]] | Sequence[Mapping[str, Any]] | None
) -> list[dict[str, Any]]:
    if action_set is None:
        seen: dict[str, list[float]] = {}
        for name, vec in zip(names, vecs, strict=True):
            seen.setdefault(name, [float(vec[0]), float(vec[1])])
        return [{"name": n, "vec": v} for n, v in seen.items()]
    if isinstance(action_set, Mapping):
        return [{"name": str(n), "vec": [float(v[0]), float(v[1])]} for n, v in action_set.items()]
    return [{"name": str(a["name"]), "vec": [float(a["vec"][0]), float(a["vec"][1])]} for a in action_set]


def _auto_reverse(aset: list[dict[str, Any]]) -> dict[str, str]:
    rev: dict[str, str] = {}
    for a in aset:
        for b in aset:
            va, vb = np.asarray(a["vec"]), np.asarray(b["vec"])
            if a["name"] != b["name"] and np.any(va != 0) and np.array_equal(va, -vb):
                rev[a["name"]] = b["name"]
    return rev


def _yaw_step(x: float, y: float, yaw: float, vec: np.ndarray) -> tuple[float, float, float]:
    return x + float(vec[0]) * math.cos(yaw), y + float(vec[0]) * math.sin(yaw), yaw + float(vec[1])


def write_log(
    path: str | Path,
    states: np.ndarray | Sequence[np.ndarray] | tuple[np.ndarray, np.ndarray],
    actions: Sequence[str] | Sequence[int] | np.ndarray,
    action_vecs: np.ndarray | None = None,
    collisions: np.ndarray | Sequence[bool] | None = None,
    *,
    action_set: Mapping[str, Sequence[float]] | Sequence[Mapping[str, Any]] | None = None,
    reverse: Mapping[str, str] | None = None,
    episodes: np.ndarray | Sequence[int] | None = None,
    rewards: np.ndarray | Sequence[float] | None = None,
    completed: np.ndarray | Sequence[float] | None = None,
    scale: float = 1.0,
    scenario: str = "test-v1",
    seed: int = 0,
    pattern: str = "pairs",
    step_ns: int = 500_000_000,
    angle_min: float = -math.pi,
    angle_increment: float | None = None,
    range_min: float = 0.0,
    range_max: float | None = None,
    odom: bool = True,
    run_info: Mapping[str, Any] | None = None,
    compression: str = "zstd",
) -> Path:
    """Write a revtool run log at ``path`` from arrays (see the module docstring)."""
    path = Path(path)
    # Normalise the states to per-step before/after, episode ids and "contiguous" flags.
    if isinstance(states, tuple):
        before, after = (np.asarray(s, dtype=np.float64) for s in states)
        if before.shape != after.shape or before.ndim != 2:
            raise ValueError(f"before/after must be (N, D) alike, got {before.shape} and {after.shape}")
        ep = np.zeros(len(before), np.int64) if episodes is None else np.asarray(episodes, np.int64)
        chains = None
    else:
        runs = [np.asarray(states, np.float64)] if isinstance(states, np.ndarray) else [np.asarray(s, np.float64) for s in states]
        for r in runs:
            if r.ndim != 2 or len(r) < 2:
                raise ValueError(f"boundary states must be (N+1, D) with N >= 1, got {r.shape}")
        before = np.concatenate([r[:-1] for r in runs])
        after = np.concatenate([r[1:] for r in runs])
        ep = np.concatenate([np.full(len(r) - 1, k, np.int64) for k, r in enumerate(runs)])
        chains = runs
    n, d = before.shape

    acts = list(actions)
    if len(acts) != n:
        raise ValueError(f"{len(acts)} actions for {n} steps")
    if acts and not isinstance(acts[0], str):
        if action_set is None:
            raise ValueError("integer actions need an action_set")
        aset = _action_set([], np.zeros((0, 2)), action_set)
        names = [aset[int(i)]["name"] for i in acts]
    else:
        names = [str(a) for a in acts]
    if action_vecs is None:
        if action_set is None:
            raise ValueError("give action_vecs or an action_set")
        table = {a["name"]: a["vec"] for a in _action_set([], np.zeros((0, 2)), action_set)}
        vecs = np.array([table[nm] for nm in names], np.float64).reshape(n, 2)
    else:
        vecs = np.asarray(action_vecs, np.float64).reshape(n, 2)
    aset = _action_set(names, vecs, action_set)
    ids = {a["name"]: i for i, a in enumerate(aset)}
    rev = dict(_auto_reverse(aset) if reverse is None else reverse)
    coll = np.zeros(n, bool) if collisions is None else np.asarray(collisions, bool).reshape(n)
    rew = np.full(n, np.nan) if rewards is None else np.asarray(rewards, np.float64).reshape(n)
    comp = np.full(n, np.nan) if completed is None else np.asarray(completed, np.float64).reshape(n)
    inc = (2 * math.pi / d) if angle_increment is None else float(angle_increment)
    rmax = math.inf if range_max is None else float(range_max)

    info: dict[str, Any] = {
        "scenario": scenario,
        "seed": int(seed),
        "pattern": pattern,
        "steps": int(n),
        "episodes": len(np.unique(ep)) if n else 0,
        "sim_logger_version": "test",
        "actions": aset,
        "reverse": rev,
        "state": {"topic": "/scan", "channels": [f"s{i}" for i in range(d)], "scale": float(scale), "unit": "m" if scale == 1 else "mm"},
        "reward": "test",
        "noise": {},
        **dict(run_info or {}),
    }

    def scan(log: RunLogWriter, t: int, s: np.ndarray) -> None:
        log.scan(t, s / scale, angle_min, inc, range_min, rmax)

    def poses(log: RunLogWriter, t: int, pose: tuple[float, float, float], v: float = 0.0, w: float = 0.0) -> None:
        if odom:
            log.odom(t, *pose, v=v, w=w)
            log.odom(t, *pose, topic="/ground_truth", v=v, w=w)
            log.tf(t, *pose)

    with RunLogWriter(path, info, compression=compression) as log:
        pose = (0.0, 0.0, 0.0)
        if chains is not None:
            t = 0
            k = 0
            for e, run in enumerate(chains):
                scan(log, t, run[0])
                poses(log, t, pose)
                for j in range(1, len(run)):
                    start, end = t, t + step_ns
                    if odom:
                        log.cmd_vel(start, vecs[k, 0] / (step_ns * 1e-9), vecs[k, 1] / (step_ns * 1e-9))
                        log.cmd_vel(end, 0.0, 0.0)
                    pose = _yaw_step(*pose, vecs[k])
                    scan(log, end, run[j])
                    poses(log, end, pose)
                    log.action(
                        start, end, episode=e, step=k, action=names[k], action_id=ids[names[k]],
                        action_vec=vecs[k], achieved_delta=vecs[k], odom_delta=vecs[k], collision=coll[k],
                        stalled=coll[k], completed=comp[k], reward=rew[k],
                    )  # fmt: skip
                    t = end
                    k += 1
                t += 10 * step_ns  # a gap between episodes
        else:
            for k in range(n):
                start, end = 3 * k * step_ns, (3 * k + 1) * step_ns
                scan(log, start, before[k])
                poses(log, start, pose)
                pose = _yaw_step(*pose, vecs[k])
                scan(log, end, after[k])
                poses(log, end, pose)
                log.action(
                    start, end, episode=int(ep[k]), step=k, action=names[k], action_id=ids[names[k]],
                    action_vec=vecs[k], achieved_delta=vecs[k], odom_delta=vecs[k], collision=coll[k],
                    stalled=coll[k], completed=comp[k], reward=rew[k],
                )  # fmt: skip
    return path


__all__ = ["write_log"]
