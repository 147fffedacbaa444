"""Small kinematic worlds that produce realistic step tables without the simulator.

Used by the tests (the "simulated logs" of the property tests) and by
``benchmarks/bench_learn.py`` (10⁶-step 8-channel Khepera-like logs and 421-beam scans).
A circular robot moves in a polygon world; range sensors read the distance from the
body's edge to the nearest wall along fixed directions, clipped at ``max_range``; a
translation that would bring the body into a wall stops at contact (the motors stall,
the collision flag is set, as in App. A §III). Pattern ``pairs`` (Fig. 4.2): a random
action, its reverse, a random action, repeated. Deterministic for a given seed.
"""

from __future__ import annotations

import math

import numpy as np

from revtool.core.steptable import Action, ActionSet, StepTable


def _segments(poly: list[tuple[float, float]]) -> np.ndarray:
    p = np.asarray(poly, dtype=np.float64)
    return np.concatenate([p, np.roll(p, -1, axis=0)], axis=1)  # (S, 4): x1 y1 x2 y2


def _clearance(segs: list[tuple[float, float, float, float, float]], x: float, y: float) -> float:
    """Distance from (x, y) to the nearest segment (plain Python: called once per step)."""
    best = math.inf
    for ax, ay, dx, dy, inv in segs:
        t = ((x - ax) * dx + (y - ay) * dy) * inv
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        d = math.hypot(ax + t * dx - x, ay + t * dy - y)
        if d < best:
            best = d
    return best


def _ray_cast(segs: np.ndarray, x: np.ndarray, y: np.ndarray, ang: np.ndarray, max_dist: float) -> np.ndarray:
    """Distance from (x, y) along angles ``ang`` (N, B) to the first segment (capped at max_dist)."""
    out = np.full(ang.shape, float(max_dist), dtype=np.float32)
    for a in range(0, len(ang), 4096):
        sl = slice(a, a + 4096)
        # float32 is plenty for synthetic ranges (sub-millimetre) and twice as fast
        ux, uy = np.cos(ang[sl]).astype(np.float32), np.sin(ang[sl]).astype(np.float32)
        px, py = x[sl, None].astype(np.float32), y[sl, None].astype(np.float32)
        o = out[sl]
        for ax, ay, bx, by in segs.astype(np.float32):
            ex, ey = bx - ax, by - ay
            rx, ry = ax - px, ay - py  # (n, 1)
            den = ux * ey - uy * ex
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / den
                t = (rx * ey - ry * ex) * inv
                u = (rx * uy - ry * ux) * inv
            hit = (t >= 0) & (u >= 0) & (u <= 1) & (t < o)
            np.copyto(o, t, where=hit)
    return out.astype(np.float64)


def simulate(n_steps: int, *, seed: int = 0, polygons: list[list[tuple[float, float]]], start: tuple[float, float],
             radius: float, sensor_angles: np.ndarray, max_range: float, actions: dict[str, tuple[float, float]],
             reverse: dict[str, str], noise: float = 0.0, unit_scale: float = 1000.0, pattern: str = "pairs") -> StepTable:
    """Simulate ``n_steps`` and return the step table (states in metres × ``unit_scale``)."""
    rng = np.random.default_rng(seed)
    segs = np.concatenate([_segments(p) for p in polygons])
    psegs = [(float(a), float(b), float(c - a), float(d - b), 1.0 / float((c - a) ** 2 + (d - b) ** 2)) for a, b, c, d in segs]
    names = list(actions)
    vecs = np.array([actions[n] for n in names], dtype=np.float64)
    rev_idx = np.array([names.index(reverse[n]) for n in names])
    choice = rng.integers(0, len(names), size=n_steps)
    if pattern == "pairs":  # random, its reverse, random; repeat
        idx = np.arange(n_steps)
        follow = idx % 3 == 1
        choice[follow] = rev_idx[choice[idx[follow] - 1]]
    coll = np.zeros(n_steps, dtype=bool)
    vec_l = vecs.tolist()
    choice_l = choice.tolist()
    xs, ys, ths = [0.0] * (n_steps + 1), [0.0] * (n_steps + 1), [0.0] * (n_steps + 1)
    x, y, th = float(start[0]), float(start[1]), 0.0
    xs[0], ys[0], ths[0] = x, y, th
    two_pi, pi = 2 * math.pi, math.pi
    for i in range(n_steps):
        m, r = vec_l[choice_l[i]]
        if m != 0.0:
            c, sn = math.cos(th), math.sin(th)
            nx, ny = x + m * c, y + m * sn
            if _clearance(psegs, nx, ny) >= radius:
                x, y = nx, ny
            else:  # stop at contact (bisection on the fraction of the motion)
                lo, hi = 0.0, 1.0
                for _ in range(12):
                    mid = 0.5 * (lo + hi)
                    if _clearance(psegs, x + mid * m * c, y + mid * m * sn) >= radius:
                        lo = mid
                    else:
                        hi = mid
                x, y = x + lo * m * c, y + lo * m * sn
                coll[i] = True
        if r != 0.0:
            th = (th + r + pi) % two_pi - pi
        xs[i + 1], ys[i + 1], ths[i + 1] = x, y, th
    pose = np.column_stack([xs, ys, ths])
    ang = pose[:, 2:3] + np.asarray(sensor_angles)[None, :]
    ranges = _ray_cast(segs, pose[:, 0], pose[:, 1], ang, max_range + radius) - radius
    if noise > 0:
        ranges = ranges + rng.normal(0.0, noise, size=ranges.shape)
    ranges = np.clip(ranges, 0.0, max_range) * unit_scale
    aset = ActionSet(tuple(Action(n, (float(v[0]), float(v[1]))) for n, v in zip(names, vecs, strict=True)), reverse)
    d = len(sensor_angles)
    return StepTable(
        state_before=ranges[:-1], state_after=ranges[1:], action_id=choice, action_vec=vecs[choice],
        collision=coll, collision_known=np.ones(n_steps, dtype=bool), t=np.arange(n_steps, dtype=np.int64) * 500_000_000,
        episode=np.zeros(n_steps, dtype=np.int64), channels=tuple(f"s{c}" for c in range(d)), scale=unit_scale,
        action_set=aset, meta={"synthetic": "revtool.reversibility.synthetic", "seed": seed},
    )


KHEPERA_ACTIONS = {"F": (0.016, 0.0), "B": (-0.016, 0.0), "L": (0.0, math.radians(30)), "R": (0.0, -math.radians(30))}
SCITOS_ACTIONS = {"F": (0.15, 0.0), "B": (-0.15, 0.0), "L": (0.0, math.radians(42)), "R": (0.0, -math.radians(42))}
REVERSE = {"F": "B", "B": "F", "L": "R", "R": "L"}


def khepera_like(n_steps: int, *, seed: int = 0, n_channels: int = 8, noise: float = 0.0005) -> StepTable:
    """Khepera II in the 196/125/233 mm right triangle, 8 sensors (max 100 mm), readings in mm.

    >>> table = khepera_like(300, seed=1)
    >>> len(table), table.n_channels, table.action_set.names, int(table.collision.sum())
    (300, 8, ('F', 'B', 'L', 'R'), 91)
    """
    tri = [(0.0, 0.0), (0.196, 0.0), (0.0, 0.125)]
    angles = np.arange(n_channels) * (2 * math.pi / n_channels)
    return simulate(n_steps, seed=seed, polygons=[tri], start=(0.06, 0.04), radius=0.035, sensor_angles=angles,
                    max_range=0.1, actions=KHEPERA_ACTIONS, reverse=REVERSE, noise=noise)


def scan_room(n_steps: int, *, seed: int = 0, n_beams: int = 421, noise: float = 0.01) -> StepTable:
    """Scitos-like robot in a 5 x 4 m room with furniture, a laser over ±105° (421 beams), mm.

    >>> table = scan_room(20, seed=1)
    >>> table.n_channels, table.action_set.names
    (421, ('F', 'B', 'L', 'R'))
    """
    room = [(0.0, 0.0), (5.0, 0.0), (5.0, 4.0), (0.0, 4.0)]
    boxes = [[(1.0, 1.0), (1.6, 1.0), (1.6, 1.4), (1.0, 1.4)], [(3.2, 2.4), (4.0, 2.4), (4.0, 3.0), (3.2, 3.0)],
             [(2.5, 0.0), (2.8, 0.0), (2.8, 0.6), (2.5, 0.6)]]
    angles = np.radians(np.linspace(-105.0, 105.0, n_beams))
    return simulate(n_steps, seed=seed, polygons=[room, *boxes], start=(2.2, 2.0), radius=0.3, sensor_angles=angles,
                    max_range=5.6, actions=SCITOS_ACTIONS, reverse=REVERSE, noise=noise)


__all__ = ["khepera_like", "scan_room", "simulate"]
