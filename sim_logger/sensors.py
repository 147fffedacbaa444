"""Range sensors as ray casts (docs/collect.md, 'The simulator'): Khepera IR ring, Scitos range readings, laser.

Two implementations of the same ray cast:

- :class:`RayCaster` — vectorized numpy intersection of all beams with the room's wall
  boundary, the furniture and the movable object in one shot (the simulator uses this:
  421 beams cost about as much as a few pymunk queries);
- :func:`scan_pymunk` — one ``pymunk.Space.segment_query_first`` per beam against the
  physics shapes, the reference the numpy caster is tested against.

Readings follow REP 117: a beam with no return within ``range_max`` reads ``+inf``; a
return closer than ``range_min`` (when ``range_min > 0``) reads ``-inf``. Every beam starts
at the scenario's sensor origin; ring sensors on the body surface subtract
``sensors.offset`` so they read the distance from the body (Khepera: 0 mm = touching).
Sensing noise (``noise.range_std``, metres) is added to finite readings, which are then
clipped to ``[range_min, range_max]``.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from sim_logger.errors import SimError
from sim_logger.scenario import Scenario

MAX_COORD = 1e6
"""m: the largest |x|, |y| a pose or circle may have in a ray cast (100 x a scenario's bound)."""


def _check_pose(x: float, y: float, yaw: float, circle: tuple[float, float, float] | None) -> None:
    ok = abs(x) <= MAX_COORD and abs(y) <= MAX_COORD and math.isfinite(yaw)  # NaN fails the comparisons
    if circle is not None:
        ok = ok and abs(circle[0]) <= MAX_COORD and abs(circle[1]) <= MAX_COORD and 0.0 <= circle[2] <= MAX_COORD
    if not ok:
        raise SimError(f"ray cast from pose ({x:.6g}, {y:.6g}, {yaw:.6g})"
                       + (f" with the object at ({circle[0]:.6g}, {circle[1]:.6g}, r {circle[2]:.6g})" if circle else "")
                       + f": outside the simulated world (|x|, |y| <= {MAX_COORD:g} m, finite)")


def _segments(scenario: Scenario) -> np.ndarray:
    """Static segments ``(M, 4)`` = x1, y1, x2, y2: the room's interior boundary and furniture edges."""
    segs: list[tuple[float, float, float, float]] = []
    loops = [scenario.interior] + [o.polygon for o in scenario.obstacles if o.polygon]
    for loop in loops:
        n = len(loop)
        for i in range(n):
            (x1, y1), (x2, y2) = loop[i], loop[(i + 1) % n]
            segs.append((x1, y1, x2, y2))
    return np.asarray(segs, dtype=np.float64).reshape(-1, 4)


class RayCaster:
    """Vectorized ray cast of a scenario's beams (see the module docstring)."""

    def __init__(self, scenario: Scenario) -> None:
        s = scenario.sensors
        self.sensors = s
        self.angles = np.asarray(s.angles, dtype=np.float64)
        self._cos = np.cos(self.angles)
        self._sin = np.sin(self.angles)
        seg = _segments(scenario)
        self._a = seg[:, 0:2]
        self._e = seg[:, 2:4] - seg[:, 0:2]
        circles = [o.circle for o in scenario.obstacles if o.circle is not None]
        self._circles = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
        self._reach = s.range_max + s.offset
        # Plain-float copies for the scalar path (few beams: Khepera, Scitos box).
        self._beam_list = list(zip(self._cos.tolist(), self._sin.tolist(), strict=True))
        self._seg_list = [tuple(r) for r in np.hstack([self._a, self._e]).tolist()]
        self._circle_list = [tuple(r) for r in self._circles.tolist()]
        self.scalar = len(self._beam_list) * (len(self._seg_list) + len(self._circle_list) + 1) <= 256

    def cast(self, x: float, y: float, yaw: float, extra_circle: tuple[float, float, float] | None = None,
             rng: np.random.Generator | None = None, range_std: float = 0.0) -> np.ndarray:
        """Readings (REP 117) of all beams from pose ``(x, y, yaw)``, with optional sensing noise.

        The pose and the circle must be finite and within :data:`MAX_COORD` of the origin (a
        scenario's coordinates are within 1e4 m): anything else is a :class:`SimError`, not
        readings computed from overflowed products.
        """
        _check_pose(x, y, yaw, extra_circle)
        if self.scalar:
            return self._ranges_scalar(self.distances_scalar(x, y, yaw, extra_circle), rng, range_std)
        else:
            d = self.distances(x, y, yaw, extra_circle)
        return self.ranges(d, rng, range_std)

    def distances(self, x: float, y: float, yaw: float, extra_circle: tuple[float, float, float] | None = None) -> np.ndarray:
        """True hit distance from the sensor origin along each beam (``inf`` = nothing within reach)."""
        c, s = math.cos(yaw), math.sin(yaw)
        ox0, oy0 = self.sensors.origin
        ox = x + c * ox0 - s * oy0
        oy = y + s * ox0 + c * oy0
        dx = c * self._cos - s * self._sin  # (K,)
        dy = s * self._cos + c * self._sin
        ex, ey = self._e[:, 0], self._e[:, 1]  # (M,)
        aox = self._a[:, 0] - ox
        aoy = self._a[:, 1] - oy
        denom = dx[:, None] * ey[None, :] - dy[:, None] * ex[None, :]  # (K, M)
        num_t = aox * ey - aoy * ex  # (M,)
        num_u = aox[None, :] * dy[:, None] - aoy[None, :] * dx[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num_t[None, :] / denom
            u = num_u / denom
        ok = (denom != 0.0) & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
        t = np.where(ok, t, np.inf)
        best = t.min(axis=1) if t.shape[1] else np.full(dx.shape, np.inf)
        circles = self._circles
        if extra_circle is not None:
            circles = np.vstack([circles, np.asarray(extra_circle, dtype=np.float64)[None, :]])
        if circles.shape[0]:
            cx = ox - circles[:, 0]
            cy = oy - circles[:, 1]
            b = dx[:, None] * cx[None, :] + dy[:, None] * cy[None, :]  # (K, C)
            cc = cx * cx + cy * cy - circles[:, 2] ** 2  # (C,)
            disc = b * b - cc[None, :]
            with np.errstate(invalid="ignore"):
                root = np.sqrt(disc)
            t1 = -b - root
            t2 = -b + root
            tc = np.where(t1 >= 0.0, t1, np.where(t2 >= 0.0, t2, np.inf))
            tc = np.where(disc >= 0.0, tc, np.inf)
            best = np.minimum(best, tc.min(axis=1))
        return best

    def distances_scalar(self, x: float, y: float, yaw: float,
                         extra_circle: tuple[float, float, float] | None = None) -> list[float]:
        """Same as :meth:`distances` in plain Python floats: faster for a handful of beams."""
        c, s = math.cos(yaw), math.sin(yaw)
        ox0, oy0 = self.sensors.origin
        ox = x + c * ox0 - s * oy0
        oy = y + s * ox0 + c * oy0
        segs = self._seg_list
        circles = self._circle_list if extra_circle is None else [*self._circle_list, tuple(extra_circle)]
        out = []
        inf = math.inf
        for bc, bs in self._beam_list:
            dx = c * bc - s * bs
            dy = s * bc + c * bs
            best = inf
            for ax, ay, ex, ey in segs:
                denom = dx * ey - dy * ex
                if denom == 0.0:
                    continue
                aox = ax - ox
                aoy = ay - oy
                t = (aox * ey - aoy * ex) / denom
                if t < 0.0 or t >= best:
                    continue
                u = (aox * dy - aoy * dx) / denom
                if 0.0 <= u <= 1.0:
                    best = t
            for cx0, cy0, r in circles:
                cx = ox - cx0
                cy = oy - cy0
                b = dx * cx + dy * cy
                disc = b * b - (cx * cx + cy * cy - r * r)
                if disc < 0.0:
                    continue
                root = math.sqrt(disc)
                t = -b - root
                if t < 0.0:
                    t = -b + root
                if 0.0 <= t < best:
                    best = t
            out.append(best)
        return out

    def clearance(self, x: float, y: float, extra_circle: tuple[float, float, float] | None = None) -> float:
        """Distance from point ``(x, y)`` to the nearest wall, furniture or object surface."""
        best = math.inf
        for ax, ay, ex, ey in self._seg_list:
            px, py = x - ax, y - ay
            ee = ex * ex + ey * ey
            u = (px * ex + py * ey) / ee if ee > 0.0 else 0.0
            u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
            dx, dy = px - u * ex, py - u * ey
            d = dx * dx + dy * dy
            if d < best:
                best = d
        best = math.sqrt(best)
        circles = self._circle_list if extra_circle is None else [*self._circle_list, tuple(extra_circle)]
        for cx, cy, r in circles:
            d = math.hypot(x - cx, y - cy) - r
            if d < best:
                best = d
        return best

    def _ranges_scalar(self, distances: list[float], rng: np.random.Generator | None, range_std: float) -> np.ndarray:
        s = self.sensors
        lo, hi, off = s.range_min, s.range_max, s.offset
        noise = rng.normal(0.0, range_std, size=len(distances)).tolist() if rng is not None and range_std > 0.0 else None
        out = []
        for i, d in enumerate(distances):
            r = d - off
            if not r <= hi:
                out.append(math.inf)
                continue
            if lo > 0.0 and r < lo:
                out.append(-math.inf)
                continue
            if noise is not None:
                r += noise[i]
            out.append(lo if r < lo else hi if r > hi else r)
        return np.array(out)

    def ranges(self, distances: np.ndarray, rng: np.random.Generator | None = None, range_std: float = 0.0) -> np.ndarray:
        """Readings (REP 117) from true distances, with optional Gaussian sensing noise."""
        s = self.sensors
        r = distances - s.offset
        far = ~(r <= s.range_max)  # inf and beyond reach: no return
        if rng is not None and range_std > 0.0:
            r = r + rng.normal(0.0, range_std, size=r.shape)
        r = np.clip(r, s.range_min, s.range_max)
        if s.range_min > 0.0:
            near = (distances - s.offset) < s.range_min
            r = np.where(near, -np.inf, r)
        return np.where(far, np.inf, r)


def scan_pymunk(space: pymunk.Space, scenario: Scenario, x: float, y: float, yaw: float,
                shape_filter: pymunk.ShapeFilter) -> np.ndarray:
    """Reference ray cast with ``pymunk.Space.segment_query_first`` (true distances, no noise)."""
    s = scenario.sensors
    c, sn = math.cos(yaw), math.sin(yaw)
    ox = x + c * s.origin[0] - sn * s.origin[1]
    oy = y + sn * s.origin[0] + c * s.origin[1]
    reach = s.range_max + s.offset
    out = np.full(len(s.angles), np.inf)
    for i, a in enumerate(s.angles):
        d = (math.cos(yaw + a), math.sin(yaw + a))
        hit = space.segment_query_first((ox, oy), (ox + d[0] * reach, oy + d[1] * reach), 0.0, shape_filter)
        if hit is not None:
            out[i] = hit.alpha * reach
    return out


__all__ = ["MAX_COORD", "RayCaster", "scan_pymunk"]
