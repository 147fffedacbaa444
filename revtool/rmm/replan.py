"""Re-planning an undo from an observed state: a bounded search (closed-loop undo).

An undo path from the cycle table is planned before the push, on the world model. After
each executed action the object is observed where it really is, and the rest of the undo
is re-planned from there: :class:`ReturnSearch` finds the cheapest action sequence of at
most ``max_len`` actions after which the world model puts the object within ``tol`` of its
target (its position before the push). The robot may end anywhere — online, "returns to
s" means the object is back (:mod:`revtool.rmm.mdp`, ``robot_returns=False``).

The search is the cycle search's machinery (:mod:`revtool.rmm.search`) from an arbitrary
start: robot poses on the action lattice anchored at the observed pose, object positions
exact; breadth-first by path length over the whole frontier at once (numpy); equal states
merge and a state reached earlier at no greater cost dominates; branch and bound with an
admissible bound on the cost still to pay (the robot must travel to touch the object and
push it the remaining distance: ``max(|P − O| − ρ_max, 0) + (|O − T| − tol) / k``, ``k``
the most the object moves per metre pushed). The cost is the RMM's metres + radians, or,
given the robot's speeds, the nominal duration (the closed-loop undo minimizes time). Steps that collide with a wall (or sweep the
rear pusher through the object, see :mod:`revtool.rmm.dynamics`) are dropped. The
frontier is capped at ``max_states`` states (the lowest ``g + bound`` survive), which
bounds the time per re-plan; when the cap bites the result is no longer guaranteed
optimal (``SearchResult.n_states`` tells the effort).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from revtool.core.errors import ModelError
from revtool.rmm.dynamics import Room, _free_travel, step
from revtool.rmm.outcomes import OutcomeModel
from revtool.rmm.search import EPS, Lattice, _Visited, distinct_fresh, trace_path

DEFAULT_TOL = 0.05  # m, half an RMM grid cell


@dataclass(frozen=True)
class ReturnPlan:
    """Cheapest path (action names) that brings the object within ``tol`` of the target."""

    path: tuple[str, ...]
    cost: float  # metres + radians (inf: none within max_len)
    n_states: int
    object_end: tuple[float, float] | None = None  # where the world model leaves the object

    @property
    def found(self) -> bool:
        return math.isfinite(self.cost)


class ReturnSearch:
    """Bounded search for the rest of an undo (module docstring)."""

    def __init__(self, model: OutcomeModel, room: Room | None = None, *, max_len: int = 10, tol: float = DEFAULT_TOL,
                 cell: float = 0.1, sector: float = 2.0 * math.pi / 36, max_states: int = 60_000,
                 merge: float = 0.01, speeds: tuple[float, float] | None = None) -> None:
        if max_len < 1 or not tol > 0 or max_states < 1:
            raise ModelError(f"return search: need max_len >= 1, tol > 0, max_states >= 1 (got {max_len}, {tol}, {max_states})")
        self.model = model
        self.room = room
        self.lattice = Lattice(model.action_set, cell, sector)
        self.names = model.action_set.names
        self.max_len = int(max_len)
        self.tol = float(tol)
        self.max_states = int(max_states)
        self.merge = float(merge)
        lat = self.lattice
        tr = lat.k != 0
        self.reach = model.contact.reach(model.robot_radius, model.object_radius)
        slide = np.maximum(model.slide_mean, 0.0)
        # The most the object can move per metre the robot travels in contact (slides included).
        self.gain = float(np.max((lat.cost[tr] + slide[tr]) / lat.cost[tr])) if tr.any() else 1.0
        # Cost of an action: metres or radians (the RMM's R), or with ``speeds = (v, w)`` its
        # nominal duration |trans| / v + |rot| / w (seconds); the bounds scale alike.
        vec = model.action_set.vectors()
        if speeds is None:
            self.cost = lat.cost.astype(np.float64)
            self.per_metre = 1.0
        else:
            v, w = (float(x) for x in speeds)
            self.cost = np.abs(vec[:, 0]) / v + np.abs(vec[:, 1]) / w
            self.per_metre = 1.0 / v

    def _world(self, pose: Sequence[float], i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lx, ly = self.lattice.xy(i, j)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        return pose[0] + c * lx - s * ly, pose[1] + s * lx + c * ly

    def plan(self, pose: Sequence[float], obj: Sequence[float], target: Sequence[float], *,
             upper: float = math.inf, forbid_first: Sequence[str] = ()) -> ReturnPlan:
        """Cheapest path from robot ``pose`` and object ``obj`` that puts the object at ``target``.

        An empty path (cost 0) when it is there already; cost inf when no path of at most
        ``max_len`` actions cheaper than ``upper`` exists. ``forbid_first``: actions the path
        may not start with (the closed loop's memory of what did not work from here).
        """
        lat = self.lattice
        m = self.model
        tx, ty = float(target[0]), float(target[1])
        ox0, oy0 = float(obj[0]), float(obj[1])
        if math.hypot(ox0 - tx, oy0 - ty) <= self.tol:
            return ReturnPlan((), 0.0, 0, (ox0, oy0))
        p0 = (float(pose[0]), float(pose[1]), float(pose[2]))
        rot_unit = 2.0 * math.pi / lat.n
        si = np.zeros(1, np.int64)
        sj = np.zeros(1, np.int64)
        sh = np.zeros(1, np.int64)
        sox, soy = np.array([ox0]), np.array([oy0])
        g = np.zeros(1)
        parents: list[np.ndarray] = []
        acts: list[np.ndarray] = []
        best = float(upper)
        found: tuple[int, int, int] | None = None
        end_obj: tuple[float, float] | None = None
        n_states = 0
        size = 2 * (self.max_len * int(np.abs(lat.k).max()) + 1) + 1
        w = size // 2
        seen = _Visited()
        # The start state itself: a path that comes back to it (f b) is never the cheapest.
        distinct_fresh(np.zeros(1, np.int64), np.array([(w * size + w) * lat.n]), self._merged(sox), self._merged(soy),
                       np.zeros(1), seen)
        vec = m.action_set.vectors()
        for depth in range(self.max_len):
            rem = self.max_len - depth - 1
            x, y = self._world(p0, si, sj)
            th = p0[2] + sh * rot_unit
            dist_obj = np.hypot(sox - x, soy - y)
            parts = []
            for a in range(len(lat.k)):
                if depth == 0 and self.names[a] in forbid_first:
                    continue
                if lat.k[a]:
                    ni = si + lat.k[a] * lat.coef[sh, 0]
                    nj = sj + lat.k[a] * lat.coef[sh, 1]
                    nh = sh
                else:
                    ni, nj, nh = si, sj, (sh + lat.r[a]) % lat.n
                # The world model: nominal (lattice) motion, the contact model's push, walls.
                # Only robots near the object can touch it: the others just meet walls.
                nox, noy = sox, soy
                ok = np.ones(len(si), dtype=bool)
                if lat.k[a] and self.room is not None:
                    ux, uy = np.cos(th), np.sin(th)
                    sgn = 1.0 if vec[a, 0] > 0 else -1.0
                    ok = _free_travel(x, y, sgn * ux, sgn * uy, self.room, m.robot_radius) >= abs(vec[a, 0]) - EPS
                near = dist_obj < self.reach + abs(vec[a, 0])
                if not lat.k[a] and not m.contact.has_rear:
                    near = np.zeros(len(si), dtype=bool)
                nb = np.flatnonzero(near)
                if len(nb):
                    _, _, _, px_, py_, _, hit = step(x[nb], y[nb], th[nb], sox[nb], soy[nb], vec[a, 0], 0.0, vec[a, 1],
                                                     r_robot=m.robot_radius, r_object=m.object_radius,
                                                     slide=m.slide_mean[a], room=self.room, push=m.contact)
                    nox, noy = sox.copy(), soy.copy()
                    nox[nb], noy[nb] = px_, py_
                    ok[nb] &= ~np.asarray(hit, dtype=bool)
                src = np.flatnonzero(ok)
                if not len(src):
                    continue
                parts.append((ni[src], nj[src], nh[src], np.asarray(nox)[src], np.asarray(noy)[src],
                              g[src] + self.cost[a], src, np.full(len(src), a)))
            if not parts:
                break
            ci, cj, ch, cox, coy, cg, cpar, cact = (np.concatenate([p[t] for p in parts]) for t in range(8))
            left = np.hypot(cox - tx, coy - ty)
            goal = left <= self.tol
            if goal.any():
                k = np.flatnonzero(goal)
                k = k[np.argmin(cg[k])]
                if cg[k] < best - EPS:
                    best = float(cg[k])
                    found = (depth, int(cpar[k]), int(cact[k]))
                    end_obj = (float(cox[k]), float(coy[k]))
            if rem == 0:
                break
            px, py = self._world(p0, ci, cj)
            touch = np.maximum(np.hypot(cox - px, coy - py) - self.reach, 0.0)
            bound = (touch + np.maximum(left - self.tol, 0.0) / self.gain) * self.per_metre
            need = np.ceil(np.maximum(bound / self.per_metre - EPS, 0.0) / lat.max_trans)
            idx = np.flatnonzero(~goal & (cg + bound < best - EPS) & (need <= rem))
            if not len(idx):
                break
            code = ((ci[idx] + w) * size + (cj[idx] + w)) * lat.n + ch[idx]
            # Object positions closer than ``merge`` count as one state (the cheapest survives):
            # far below the RMM's 0.1 m grid, and it keeps the frontier from splitting on every
            # slightly different push.
            sel = distinct_fresh(idx, code, self._merged(cox[idx]), self._merged(coy[idx]), cg, seen)
            if len(sel) > self.max_states:
                # Beam: keep the states closest to done by an informed estimate (the way round
                # to the object's far side from the target, then the push).
                pri = cg[sel] + self._estimate(px[sel], py[sel], cox[sel], coy[sel], tx, ty, left[sel])
                sel = sel[np.argsort(pri, kind="stable")[: self.max_states]]
            if not len(sel):
                break
            si, sj, sh, sox, soy, g = ci[sel], cj[sel], ch[sel], cox[sel], coy[sel], cg[sel]
            parents.append(cpar[sel])
            acts.append(cact[sel])
            n_states += len(sel)
        if found is None:
            return ReturnPlan((), math.inf, n_states, None)
        return ReturnPlan(tuple(self.names[a] for a in trace_path(parents, acts, found)), best, n_states, end_obj)

    def _merged(self, v: np.ndarray) -> np.ndarray:
        """Object coordinates as merged for state equality (``merge`` grid; exact when 0)."""
        return np.round(v / self.merge) if self.merge > 0 else v

    def _estimate(self, px: np.ndarray, py: np.ndarray, ox: np.ndarray, oy: np.ndarray, tx: float, ty: float,
                  left: np.ndarray) -> np.ndarray:
        """Cost-to-go estimate (not a bound): reach a pushing position behind the object, push.

        A push towards the target starts with the robot on the object's far side from it: on
        the half circle of radius ``r_robot + r_object`` around the object facing away from
        the target; a robot on the near side must first go round to one of its ends.
        """
        m = self.model
        reach = m.robot_radius + m.object_radius
        with np.errstate(invalid="ignore", divide="ignore"):
            dx, dy = (tx - ox) / np.maximum(left, 1e-9), (ty - oy) / np.maximum(left, 1e-9)
        wx, wy = px - ox, py - oy
        along = wx * dx + wy * dy  # > 0: the robot is on the target's side
        side = np.abs(wy * dx - wx * dy)
        d2 = wx * wx + wy * wy
        round_ = np.sqrt(np.maximum(d2 + reach * reach - 2.0 * reach * side, 0.0))
        get_there = np.where(along > 0.0, round_, np.maximum(np.sqrt(d2) - reach, 0.0))
        return np.where(left <= self.tol, 0.0, (get_there + np.maximum(left - self.tol, 0.0) / self.gain) * self.per_metre)

    def predict(self, pose: Sequence[float], obj: Sequence[float], path: Sequence[str]) -> tuple[tuple[float, float], bool]:
        """Where the world model (nominal motion) leaves the object after ``path``; whether it collided."""
        m = self.model
        x, y, th = (float(v) for v in pose)
        ox, oy = float(obj[0]), float(obj[1])
        vec = m.action_set.vectors()
        collided = False
        for name in path:
            a = self.names.index(name)
            nx, ny, nth, nox, noy, _, hit = step(x, y, th, ox, oy, vec[a, 0], 0.0, vec[a, 1], r_robot=m.robot_radius,
                                                 r_object=m.object_radius, slide=m.slide_mean[a], room=self.room,
                                                 push=m.contact)
            x, y, th, ox, oy = float(nx), float(ny), float(nth), float(nox), float(noy)
            collided |= bool(hit)
        return (ox, oy), collided

    def path_cost(self, path: Sequence[str]) -> float:
        """The search's cost of ``path`` (metres + radians, or seconds with ``speeds``)."""
        return float(sum(self.cost[self.names.index(a)] for a in path))




def return_candidates(search: ReturnSearch) -> Callable[[Any, str], list[tuple[str, ...]]]:
    """A candidate planner for :class:`revtool.rmm.RMM` (its ``planner``): ``(a, undo…)``.

    For ``(s, a)`` it predicts ``a``'s mean outcome on the search's world model and searches
    the cheapest way to put the object back from there (robot anywhere, the online "returns
    to s"); no candidate when ``a`` does not move the object or no way is found. The RMM then
    evaluates the candidate like any other (noisy outcomes, acceptance share). Answers are
    cached per state on a 1 cm / 1° grid.
    """
    cache: dict[tuple[int, ...], list[tuple[str, ...]]] = {}

    def plan(state: Any, action: str) -> list[tuple[str, ...]]:
        pose, obj = tuple(state.pose), tuple(state.object)
        key = (*(round(v / 0.01) for v in (*pose[:2], *obj)), round(math.degrees(pose[2])), search.names.index(action))
        if key not in cache:
            m = search.model
            a = search.names.index(action)
            vec = m.action_set.vectors()
            nx, ny, nth, nox, noy, _, hit = step(pose[0], pose[1], pose[2], obj[0], obj[1], vec[a, 0], 0.0, vec[a, 1],
                                                 r_robot=m.robot_radius, r_object=m.object_radius,
                                                 slide=m.slide_mean[a], room=search.room, push=m.contact)
            moved = math.hypot(float(nox) - obj[0], float(noy) - obj[1]) > 1e-9
            out: list[tuple[str, ...]] = []
            if moved and not bool(hit):
                res = search.plan((float(nx), float(ny), float(nth)), (float(nox), float(noy)), obj)
                if res.found and res.path:
                    out = [(action, *res.path)]
            if len(cache) > 4096:
                cache.clear()
            cache[key] = out
        return cache[key]

    return plan


__all__ = ["DEFAULT_TOL", "ReturnPlan", "ReturnSearch", "return_candidates"]
