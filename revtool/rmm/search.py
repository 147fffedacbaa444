"""Exact search for undo cycles (docs/design.md, 'The world model', offline cycle table; thesis §4.2, App. D/E).

Problem: the robot stands at the origin with heading 0, the object at ``O`` (robot
frame); the first action ``a`` moves the object. Find the cheapest path ``(a, a_1 … a_n)``,
``n + 1 <= max_len``, after which the robot is back in its initial grid cell (pose) and the
object back in its initial cell, on the nominal noise-free model without walls
(:mod:`revtool.rmm.dynamics`). The cost of a path is the metres and radians moved
(``-C_p``); without walls it does not depend on the outcome.

Two implementations of the same definition:

:func:`plain_enumeration` — the thesis' method: every path of every length ``<= max_len``
that starts with ``a``, simulated in continuous coordinates (vectorized numpy over all
``6**(L-1)`` paths of a length, in chunks). ``O(6**max_len)``; feasible to depth ~10.

:class:`CycleSearch` — revtool's search, exact and much faster. Four ideas:

1. *Lattice states.* Rotations are multiples of ``2π/n`` (here 60°) and translations
   multiples of a base step (0.15 m), so robot poses lie on a lattice ``(i, j, h)``
   (hexagonal for n = 6) and are integers; the grid cell of the start contains no other
   lattice pose, so "robot back in its cell" is exactly ``(i, j, h) == (0, 0, 0)``.
2. *Dynamic programming over states, layer by layer* (breadth-first by path length).
   A state is ``(i, j, h, ox, oy)``; two paths of the same length that reach the same
   state have the same futures, so only the cheaper survives (exact duplicates, compared
   bit for bit: no rounding). Per layer the whole frontier advances in one numpy step.
3. *Branch and bound with admissible bounds on the cost still to pay*, each a true lower
   bound of any completion of ``r`` remaining steps:
   - ``T_r(i, j, h)``: the exact cheapest robot-only return home in ``<= r`` steps
     (a Bellman–Ford table over relative lattice poses, computed once per action set;
     the object never changes how the robot moves in free space), infinite when home is
     more than ``r`` steps away;
   - when the object is not yet back: the robot must first touch it where it lies now and
     then come home, so it still travels at least ``|P-O'| - ρ + |O'| - ρ``
     (``ρ = r_robot + r_object``, triangle inequality) and turns at least back to heading
     0 — via a heading of another line of travel when the object is off its current line
     (``turns_detour``); the same gives a bound on the number of steps left.
   A state with ``g + bound >=`` the best cycle found so far, or too many steps from
   completion, is dropped.
4. *Symmetry of the action set* (used by :mod:`revtool.rmm.table`): mirroring the world
   in the robot's x axis swaps L and R; reflecting it in the y axis swaps forward and
   backward and L and R. Backward actions and objects on the right are solved as their
   forward/left images, a quarter of the problems.

Both return the same best cost (tested on sampled positions, tests/test_rmm_search.py);
ties between equally cheap paths may be broken differently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from revtool.core.angles import wrap_angle
from revtool.core.errors import ModelError
from revtool.core.steptable import ActionSet
from revtool.rmm.dynamics import MOTION, Contact, _rear_sweeps, step
from revtool.rmm.geometry import rotation_order

EPS = 1e-9


@dataclass(frozen=True)
class SearchResult:
    """Best cycle of one problem: ``cost`` >= 0 (inf: none within ``max_len``), ``path`` action ids."""

    cost: float
    path: tuple[int, ...]
    n_states: int = 0

    @property
    def found(self) -> bool:
        return math.isfinite(self.cost)


class Lattice:
    """The action set as integer moves on the pose lattice ``(i, j, h)``."""

    def __init__(self, action_set: ActionSet, cell: float, sector: float) -> None:
        self.action_set = action_set
        self.n = rotation_order(action_set)
        if self.n not in (1, 2, 3, 4, 6):
            raise ModelError(f"rotations of 2π/{self.n}: robot positions do not form a lattice (need n in 1, 2, 3, 4, 6)")
        vec = action_set.vectors()
        trans = np.abs(vec[:, 0][vec[:, 0] != 0.0])
        if not len(trans):
            raise ModelError("the action set has no translation: nothing can move the object")
        self.step = float(trans.min())
        k = vec[:, 0] / self.step
        if np.any(np.abs(k - np.rint(k)) > 1e-9):
            raise ModelError(f"translations {sorted(set(trans.tolist()))} m are not multiples of {self.step} m")
        self.k = np.rint(k).astype(np.int64)  # translation in base steps (0: rotation)
        rot_unit = 2.0 * math.pi / self.n
        self.r = np.rint(vec[:, 1] / rot_unit).astype(np.int64) if self.n > 1 else np.zeros(len(vec), np.int64)
        self.cost = np.where(self.k != 0, np.abs(vec[:, 0]), np.abs(vec[:, 1]))
        self.dirs = np.array([[math.cos(rot_unit * h), math.sin(rot_unit * h)] for h in range(self.n)])
        b1 = self.dirs[1] if self.n >= 3 else np.array([0.0, 1.0])
        self.basis = np.stack([self.dirs[0], b1], axis=1)  # columns: lattice basis vectors
        coef = np.linalg.solve(self.basis, self.dirs.T).T
        self.coef = np.rint(coef).astype(np.int64)
        if np.any(np.abs(coef - self.coef) > 1e-9):
            raise ModelError("heading directions are not lattice vectors")  # pragma: no cover
        if self.step <= cell / 2.0 * math.sqrt(2.0) or (self.n > 1 and rot_unit <= sector / 2.0):
            raise ModelError("the grid cell is too coarse for the action set: several lattice poses share the start cell")
        self.max_trans = float(np.abs(vec[:, 0]).max())

    def xy(self, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (
            self.step * (i * self.basis[0, 0] + j * self.basis[0, 1]),
            self.step * (i * self.basis[1, 0] + j * self.basis[1, 1]),
        )

    def home_table(self, max_steps: int) -> tuple[np.ndarray, int]:
        """``T[m, i+W, j+W, h]``: cheapest robot-only return to (0, 0, 0) in <= m steps (inf: none)."""
        w = int(max_steps * np.abs(self.k).max()) + 1
        size = 2 * w + 1
        table = np.full((max_steps + 1, size, size, self.n), np.inf)
        table[0, w, w, 0] = 0.0
        for m in range(1, max_steps + 1):
            prev = table[m - 1]
            cur = prev.copy()
            for a in range(len(self.k)):
                for h in range(self.n):
                    if self.k[a]:
                        di, dj = (int(v) for v in self.k[a] * self.coef[h])
                        h2 = h
                    else:
                        di = dj = 0
                        h2 = int((h + self.r[a]) % self.n)
                    # value of the successor (i+di, j+dj, h2) for each (i, j)
                    src = np.full((size, size), np.inf)
                    src[max(0, -di) : size - max(0, di), max(0, -dj) : size - max(0, dj)] = prev[
                        max(0, di) : size - max(0, -di), max(0, dj) : size - max(0, -dj), h2
                    ]
                    np.minimum(cur[:, :, h], src + self.cost[a], out=cur[:, :, h])
            table[m] = cur
        return table, w


class CycleSearch:
    """Exact best-cycle search on the nominal model (see the module docstring)."""

    def __init__(
        self,
        action_set: ActionSet,
        *,
        r_robot: float,
        r_object: float,
        slide: np.ndarray | float = 0.0,
        max_len: int = 14,
        cell: float = 0.1,
        sector: float = 2.0 * math.pi / 36,
        bounds: str = "all",
        contact: Contact = MOTION,
    ) -> None:
        if max_len < 1:
            raise ModelError(f"max_len must be >= 1, got {max_len}")
        self.lattice = Lattice(action_set, cell, sector)
        self.r_robot = float(r_robot)
        self.r_object = float(r_object)
        self.contact = contact
        # The farthest robot-to-object centre distance at which a pusher touches (the bounds'
        # reach): the round body's, or the rear pusher's when it reaches farther.
        self.reach = contact.reach(self.r_robot, self.r_object)
        self.slide = np.broadcast_to(np.asarray(slide, dtype=np.float64), (len(action_set.actions),)).copy()
        self.max_len = int(max_len)
        if bounds not in ("all", "robot", "none"):
            raise ModelError(f"bounds must be 'all', 'robot' or 'none', got {bounds!r}")
        # "robot": only the exact robot-only table; "none": plain DP over states (for checking).
        self.bounds = bounds
        self.tol = cell / 2.0
        self.tol_r = self.tol * math.sqrt(2.0)  # farthest a returned object can lie from O
        self.table, self.w = self.lattice.home_table(max(self.max_len - 1, 0))
        lat = self.lattice
        tr = lat.k != 0
        self.rho = float(np.max((lat.cost[tr] + self.slide[tr]) / lat.cost[tr]))
        # Turn bounds in rotation units (2π/n): home from heading h, and home via a heading
        # on another line of travel (to reach an object off its current line the robot must
        # translate along another line first).
        n = lat.n
        self.max_r = max(1, int(np.abs(lat.r).max()) if len(lat.r) else 1)
        t = np.array([[min((b - a) % n, (a - b) % n) for b in range(n)] for a in range(n)])
        line = np.arange(n) % (n // 2) if n % 2 == 0 else np.arange(n)
        has_rot = bool(np.any(lat.r != 0))
        self.turns_home = t[:, 0].astype(np.float64)
        detour = np.zeros(n)
        for h in range(n):
            other = [t[h, g] + t[g, 0] for g in range(n) if line[g] != line[h]]
            detour[h] = max(t[h, 0], min(other)) if has_rot and other else np.inf
        self.turns_detour = detour

    def best(self, obj: tuple[float, float], first: int, *, upper: float = math.inf) -> SearchResult:
        """Cheapest cycle starting with action id ``first`` with the object at ``obj``.

        ``upper``: only cycles cheaper than this are of interest (a known bound).
        Returns cost inf and an empty path when no cycle of <= max_len actions exists, and
        cost nan when ``first`` does not move the object (nothing to undo).
        """
        lat = self.lattice
        ox0, oy0 = float(obj[0]), float(obj[1])
        tol = self.tol
        reach = self.reach
        rear = self.contact.has_rear
        # Layer 0: the start state.
        si = np.zeros(1, np.int64)
        sj = np.zeros(1, np.int64)
        sh = np.zeros(1, np.int64)
        sox = np.array([ox0])
        soy = np.array([oy0])
        g = np.zeros(1)
        parents: list[np.ndarray] = []
        acts: list[np.ndarray] = []
        best = float(upper)
        found: tuple[int, int, int] | None = None
        n_states = 0
        n_act = len(lat.k)
        rot_unit = 2.0 * math.pi / lat.n
        size = 2 * self.w + 1
        last = np.full(1, -1, np.int64)  # action that led to each state
        touched = np.ones(1, dtype=bool)  # did that action move the object?
        inverse_rot = np.array([[lat.k[a] == 0 and lat.k[b] == 0 and lat.r[a] + lat.r[b] == 0 for b in range(n_act)]
                                for a in range(n_act)] + [[False] * n_act])
        inverse_trans = np.array([[lat.k[a] != 0 and lat.k[a] + lat.k[b] == 0 for b in range(n_act)]
                                  for a in range(n_act)] + [[False] * n_act])
        seen = _Visited()
        for depth in range(self.max_len):
            rem = self.max_len - depth - 1
            ids = [first] if depth == 0 else list(range(n_act))
            x, y = lat.xy(si, sj)
            dist_obj = np.hypot(sox - x, soy - y)
            all_src = np.arange(len(si))
            parts = []
            for a in ids:
                if lat.k[a]:
                    # Driving back along a segment that touched nothing touches nothing either
                    # and returns to a cheaper, earlier state: skip it. (Not backwards with a
                    # rear pusher: it sweeps what the forward move did not test.)
                    back = inverse_trans[last, a] & ~touched
                    if rear and lat.k[a] < 0:
                        back = np.zeros(len(si), dtype=bool)
                    if back.any():
                        src = np.flatnonzero(~back)
                        if not len(src):
                            continue
                        bi, bj, bh, box_, boy_, bd, bx, by = si[src], sj[src], sh[src], sox[src], soy[src], dist_obj[src], x[src], y[src]
                    else:
                        src = all_src
                        bi, bj, bh, box_, boy_, bd, bx, by = si, sj, sh, sox, soy, dist_obj, x, y
                    ni = bi + lat.k[a] * lat.coef[bh, 0]
                    nj = bj + lat.k[a] * lat.coef[bh, 1]
                    nh = bh
                    nox, noy = box_, boy_
                    # Only robots near the object can touch it: simulate those.
                    nb = np.flatnonzero(bd < reach + abs(lat.k[a]) * lat.step)
                    if len(nb):
                        _, _, _, px_, py_, _, _ = step(
                            bx[nb], by[nb], bh[nb] * rot_unit, box_[nb], boy_[nb], lat.k[a] * lat.step, 0.0,
                            0.0, r_robot=self.r_robot, r_object=self.r_object, slide=self.slide[a],
                            push=self.contact,
                        )
                        nox = box_.copy()
                        noy = boy_.copy()
                        nox[nb] = px_
                        noy[nb] = py_
                else:
                    # A rotation right after its inverse only returns to a cheaper, earlier state.
                    keep = ~inverse_rot[last, a]
                    if rear:
                        # A turn that sweeps the rear pusher through the object is a push the
                        # model cannot represent (dynamics.py): not part of any cycle.
                        keep &= ~_rear_sweeps(x, y, sh * rot_unit, np.full(len(si), lat.r[a] * rot_unit), sox, soy,
                                              self.contact, self.r_object)
                    src = np.flatnonzero(keep)
                    if not len(src):
                        continue
                    ni, nj, nh, nox, noy = si[src], sj[src], (sh[src] + lat.r[a]) % lat.n, sox[src], soy[src]
                parts.append((ni, nj, nh, nox, noy, g[src] + lat.cost[a], src, np.full(len(src), a)))
            if not parts:
                break
            ci, cj, ch, cox, coy, cg, cpar, cact = (np.concatenate([p[t] for p in parts]) for t in range(8))
            if depth == 0 and cox[0] == ox0 and coy[0] == oy0:
                return SearchResult(math.nan, (), 0)
            back = (np.abs(cox - ox0) < tol) & (np.abs(coy - oy0) < tol)
            home = back & (ci == 0) & (cj == 0) & (ch == 0)
            if home.any():
                hidx = np.flatnonzero(home)
                k = hidx[np.argmin(cg[hidx])]
                if cg[k] < best - EPS:
                    best = float(cg[k])
                    found = (depth, int(cpar[k]), int(cact[k]))
            if rem == 0:
                break
            # Bounds on the cost still to pay (module docstring, 3.): the robot-only table first.
            ii = np.clip(ci + self.w, 0, 2 * self.w)
            jj = np.clip(cj + self.w, 0, 2 * self.w)
            bound = self.table[rem][ii, jj, ch]
            if self.bounds == "none":
                bound = np.zeros(len(cg))
            idx = np.flatnonzero((cg + bound < best + EPS) & ~home)
            if len(idx) and self.bounds == "all":
                px, py = lat.xy(ci[idx], cj[idx])
                qox, qoy, qh = cox[idx], coy[idx], ch[idx]
                off = np.maximum(np.abs(qox - ox0), np.abs(qoy - oy0))
                away = off >= tol
                to_obj = np.maximum(np.hypot(qox - px, qoy - py) - reach, 0.0)
                # Touch it where it is, then (last contact near its start O) come home; the
                # pushing in between moves the robot at least |O'-O|/ρ_slide.
                via = np.maximum(np.hypot(qox, qoy) - reach, 0.0)
                back_push = np.maximum(np.hypot(qox - ox0, qoy - oy0) - self.tol_r, 0.0) / self.rho
                home_from_o = max(math.hypot(ox0, oy0) - reach - self.tol_r, 0.0)
                travel = np.where(away, to_obj + np.maximum(via, back_push + home_from_o), 0.0)
                turns = self.turns_home[qh]
                # Object off the robot's current line of travel: it must turn before it can
                # touch it, and turn back (the detour's turns, precomputed per heading).
                ux, uy = lat.dirs[qh, 0], lat.dirs[qh, 1]
                off_line = away & (np.abs(ux * (qoy - py) - uy * (qox - px)) >= reach)
                turns = np.where(off_line, self.turns_detour[qh], turns)
                b2 = np.maximum(travel + turns * rot_unit * (lat.n > 1), np.where(away, (off - tol) / self.rho, 0.0))
                steps_needed = np.ceil(np.maximum(travel - EPS, 0.0) / lat.max_trans) + np.ceil(turns / self.max_r)
                idx = idx[(cg[idx] + b2 < best + EPS) & (steps_needed <= rem)]
            if not len(idx):
                break
            # Merge duplicate states (compared exactly, bit for bit), drop dominated ones.
            code = ((ci[idx] + self.w) * size + (cj[idx] + self.w)) * lat.n + ch[idx]
            sel = distinct_fresh(idx, code, cox[idx], coy[idx], cg, seen)
            if not len(sel):
                break
            touched = (cox[sel] != sox[cpar[sel]]) | (coy[sel] != soy[cpar[sel]])
            si, sj, sh, sox, soy, g = ci[sel], cj[sel], ch[sel], cox[sel], coy[sel], cg[sel]
            last = cact[sel]
            parents.append(cpar[sel])
            acts.append(cact[sel])
            n_states += len(sel)
        if found is None:
            return SearchResult(math.inf, (), n_states)
        return SearchResult(best, trace_path(parents, acts, found), n_states)


def trace_path(parents: list[np.ndarray], acts: list[np.ndarray], found: tuple[int, int, int]) -> tuple[int, ...]:
    """Action ids of a layered search's path ending with ``found = (depth, parent row, action)``."""
    depth, row, last = found
    path = [last]
    for d in range(depth - 1, -1, -1):
        path.append(int(acts[d][row]))
        row = int(parents[d][row])
    return tuple(reversed(path))


def distinct_fresh(idx: np.ndarray, code: np.ndarray, ox: np.ndarray, oy: np.ndarray, g: np.ndarray,
                   seen: _Visited) -> np.ndarray:
    """The candidate states ``idx`` (lattice ``code`` and object ``ox``, ``oy`` alongside) that
    survive: the cheapest (``g[idx]``) of each distinct state, unless an earlier layer reached
    it at no greater cost; they are recorded in ``seen``."""
    key = _hash(code, ox, oy)
    order = np.lexsort((g[idx], key))
    ok_, oc, ox_, oy_ = key[order], code[order], ox[order], oy[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = (ok_[1:] != ok_[:-1]) | (oc[1:] != oc[:-1]) | (ox_[1:] != ox_[:-1]) | (oy_[1:] != oy_[:-1])
    keep = order[first]
    sel = idx[keep]
    fresh = seen.update(key[keep], code[keep], ox[keep], oy[keep], g[sel])
    out: np.ndarray = sel[fresh]
    return out


def _hash(code: np.ndarray, ox: np.ndarray, oy: np.ndarray) -> np.ndarray:
    """64-bit mix of a state (lattice pose code, object float bits); equal states, equal hash."""
    with np.errstate(over="ignore"):
        h = code * np.int64(-7046029254386353131)
        h ^= ox.view(np.int64) * np.int64(0x5BD1E995)
        h ^= oy.view(np.int64) * np.int64(-4658895280553007687)
    return np.asarray(h)


class _Visited:
    """States of earlier layers with their cost, one sorted block per layer (vectorized lookup).

    A hash match counts only when the stored state is equal too, so a collision can never
    drop a state.
    """

    def __init__(self) -> None:
        self.blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def update(self, key: np.ndarray, code: np.ndarray, ox: np.ndarray, oy: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Mask of the given (distinct) states not dominated by an earlier visit; record them."""
        fresh = np.ones(len(key), dtype=bool)
        for bk, bc, bx, by, bg in self.blocks:
            pos = np.minimum(np.searchsorted(bk, key), len(bk) - 1)
            same = (bk[pos] == key) & (bc[pos] == code) & (bx[pos] == ox) & (by[pos] == oy)
            fresh &= ~(same & (bg[pos] <= g + EPS))
        k = np.flatnonzero(fresh)
        if len(k):
            order = k[np.argsort(key[k], kind="stable")]
            self.blocks.append((key[order], code[order], ox[order], oy[order], g[order]))
        return fresh


def plain_enumeration(
    action_set: ActionSet,
    obj: tuple[float, float],
    first: int,
    *,
    r_robot: float,
    r_object: float,
    slide: np.ndarray | float = 0.0,
    max_len: int = 8,
    cell: float = 0.1,
    sector: float = 2.0 * math.pi / 36,
    chunk: int = 1 << 18,
    contact: Contact = MOTION,
) -> SearchResult:
    """Reference: try every path ``(first, a_1 … a_n)`` with ``n + 1 <= max_len`` (continuous simulation)."""
    vec = action_set.vectors()
    n_act = len(vec)
    slide_a = np.broadcast_to(np.asarray(slide, dtype=np.float64), (n_act,))
    cost_a = np.where(vec[:, 0] != 0.0, np.abs(vec[:, 0]), np.abs(vec[:, 1]))
    ox0, oy0 = float(obj[0]), float(obj[1])
    tol = cell / 2.0
    x1, y1, th1, ox1, oy1, _, hit1 = step(0.0, 0.0, 0.0, ox0, oy0, vec[first, 0], 0.0, vec[first, 1],
                                          r_robot=r_robot, r_object=r_object, slide=slide_a[first], push=contact)
    if float(ox1) == ox0 and float(oy1) == oy0:
        return SearchResult(math.nan, (), 0)
    best = math.inf
    best_path: tuple[int, ...] = ()
    tried = 0
    for length in range(1, max_len + 1):
        n = length - 1
        total = n_act**n
        for start in range(0, total, chunk):
            codes = np.arange(start, min(total, start + chunk), dtype=np.int64)
            seq = np.empty((len(codes), n), dtype=np.int64)
            rest = codes.copy()
            for col in range(n - 1, -1, -1):
                seq[:, col] = rest % n_act
                rest //= n_act
            x = np.full(len(codes), float(x1))
            y = np.full(len(codes), float(y1))
            th = np.full(len(codes), float(th1))
            ox = np.full(len(codes), float(ox1))
            oy = np.full(len(codes), float(oy1))
            c = np.full(len(codes), cost_a[first])
            bad = np.full(len(codes), bool(hit1))
            for col in range(n):
                a = seq[:, col]
                x, y, th, ox, oy, _, hit = step(x, y, th, ox, oy, vec[a, 0], 0.0, vec[a, 1],
                                                r_robot=r_robot, r_object=r_object, slide=slide_a[a], push=contact)
                c = c + cost_a[a]
                bad |= hit  # a rear-pusher turn through the object (no walls here)
            ok = (
                (np.abs(x) < tol) & (np.abs(y) < tol) & (np.abs(wrap_angle(th)) < sector / 2.0)
                & (np.abs(ox - ox0) < tol) & (np.abs(oy - oy0) < tol) & ~bad
            )
            tried += len(codes)
            if ok.any():
                k = np.flatnonzero(ok)
                k = k[np.argmin(c[k])]
                if c[k] < best - EPS:
                    best = float(c[k])
                    best_path = (first, *(int(v) for v in seq[k]))
    return SearchResult(best, best_path, tried)


def replay_cost(action_set: ActionSet, path: tuple[int, ...], obj: tuple[float, float], *, r_robot: float,
                r_object: float, slide: np.ndarray | float = 0.0, cell: float = 0.1,
                sector: float = 2.0 * math.pi / 36, contact: Contact = MOTION) -> float:
    """Cost of ``path`` if it is a cycle from ``obj`` on the continuous nominal model, else inf."""
    vec = action_set.vectors()
    slide_a = np.broadcast_to(np.asarray(slide, dtype=np.float64), (len(vec),))
    x = y = th = 0.0
    ox, oy = obj
    cost = 0.0
    for a in path:
        x, y, th, ox, oy, _, hit = (float(v) for v in step(x, y, th, ox, oy, vec[a, 0], 0.0, vec[a, 1], r_robot=r_robot,
                                                           r_object=r_object, slide=slide_a[a], push=contact))
        if hit:
            return math.inf
        cost += abs(vec[a, 0]) if vec[a, 0] != 0.0 else abs(vec[a, 1])
    tol = cell / 2.0
    ok = abs(x) < tol and abs(y) < tol and abs(float(wrap_angle(th))) < sector / 2.0
    ok = ok and abs(ox - obj[0]) < tol and abs(oy - obj[1]) < tol
    return cost if ok else math.inf


__all__ = ["CycleSearch", "Lattice", "SearchResult", "plain_enumeration", "replay_cost"]
