"""The Reversibility MDP-Model (RMM, thesis §3.3.2, App. D/E; docs/design.md, 'The world model').

A finite MDP ``(S, A, P, R)`` with the reversibility function ``C(s, a) <= 0``. For a
candidate path ``p = (a, a_1 … a_n)``::

    C_p(s, a) = min( Σ_i R_{a_i}(s_i, s'_i) · P_{a_i}(s_i, s'_i)  :  s'_n = s )   (−∞ if no outcome returns)
    C(s, a)   = max_p C_p(s, a)                                                  (−∞ without candidates)

candidates are tried in order and the search stops at the first ``C_p >= C_min``.
Reversible iff ``C >= C_rev``, super-reversible iff ``C >= C_min``; the undo path is the
rest of the best path; ``Irr(s, a) = −C(s, a)``.

Both answer with :class:`RMMAssessment`, the one record of :mod:`revtool.core.assessment`:
``irreversibility = −C`` (``+inf`` without a returning path), verdict ``irreversible``
iff ``C < C_rev`` (``threshold = −C_rev``), ``undo`` = the undo path; ``C``,
``super_reversible``, ``path`` and ``n_candidates`` in ``details`` and as properties. It
unpacks as ``(irreversibility, undo)`` = ``(−C, undo_path)`` like every assessment (before
the one contract it unpacked as ``(C, undo_path)``).

Two models share that definition (:func:`select_best`):

:class:`TabularMDP` — explicit ``P[s, a, s']`` and ``R[s, a, s']``: the outcomes of a
path are all its state sequences of positive probability; the min over them is a dynamic
programme over states, step by step (exact).

:class:`RMM` — the coverage room: states are the robot pose and the object position on
a grid (0.1 m, 2π/36 rad, anchored at the query state ``s`` so that ``s`` lies at the
centre of its cell); the world model is :mod:`revtool.rmm.dynamics` with the room's walls
and the outcome model's statistics. Each candidate is simulated with ``n_outcomes``
(10) noisy outcomes: at every step each outcome draws its own normal error with the
measured std (one seeded generator per query, the same draws for every candidate). An
outcome's transition probability ``P_{a_i}(s_i, s'_i)`` is the fraction of the outcomes
in the cell of ``s_i`` that move on to the cell of ``s'_i``; ``R = −(metres or radians
moved)``, and on a wall collision ``−100 ×`` the commanded length (the wheel odometry
advances as commanded while the robot stalls, App. A §III). ``RMMParams.weight="none"``
drops the ``P`` factor (the plain summed cost of each returning outcome): with the
default, an outcome whose step lands in a cell few other outcomes reach counts less.

Cycle acceptance (``RMMParams.min_return_share``, beyond the thesis): with the default 0 a
path counts as returning when any one of the noisy outcomes returns — the definition above,
C_p is the minimum over the returning ones. With a share ``q > 0`` it must return in at least
``q · n_outcomes`` of them (else ``C_p = −∞``); C_p is still the minimum over those that
return. ``q = 0.8`` with 10 outcomes: 8 of 10.

"Returns to s" (``RMMParams.robot_returns``): by default the object must be back in its
cell — the environment state (§3.3.2: "if the simulation predicts that none of the
objects will be moved, the initial state is not left"), so a free move is its own
cycle, ``C = −|a|``, with an empty undo path. With ``robot_returns=True`` the robot pose
must be back in its cell too (the offline cycle table always requires both).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from revtool.core.angles import wrap_angle
from revtool.core.assessment import Assessment, Assessments, action_name, assess_each
from revtool.core.errors import ModelError
from revtool.rmm.dynamics import Room, step
from revtool.rmm.outcomes import OutcomeModel

if TYPE_CHECKING:
    from revtool.rmm.table import CycleTable


@dataclass(frozen=True)
class RMMParams:
    """Parameters of App. E (all configurable)."""

    c_min: float = -2.0
    c_rev: float = -20.0
    max_len: int = 14
    max_candidates: int = 8192
    n_outcomes: int = 10
    seed: int = 0
    cell: float = 0.1
    sectors: int = 36
    collision_factor: float = 100.0
    robot_returns: bool = False
    table_neighbours: int = 32
    weight: str = "probability"  # "probability": Σ R·P (docs/design.md, 'The world model'); "none": Σ R
    # Cycle acceptance: a path counts as returning only when at least this share of the
    # n_outcomes noisy outcomes returns (0: any one of them, the thesis' C_p definition).
    min_return_share: float = 0.0

    def __post_init__(self) -> None:
        if not self.c_min >= self.c_rev:
            raise ModelError(f"RMM: need C_min >= C_rev, got C_min={self.c_min}, C_rev={self.c_rev}")
        if self.c_min > 0 or self.c_rev > 0:
            raise ModelError("RMM: C_min and C_rev are costs <= 0")
        for name in ("max_len", "max_candidates", "n_outcomes", "sectors", "table_neighbours"):
            if int(getattr(self, name)) < 1:
                raise ModelError(f"RMM: {name} must be >= 1, got {getattr(self, name)}")
        if not self.cell > 0:
            raise ModelError(f"RMM: cell must be > 0, got {self.cell}")
        if not 0.0 <= self.min_return_share <= 1.0:
            raise ModelError(f"RMM: min_return_share must be in [0, 1], got {self.min_return_share}")
        if self.weight not in ("probability", "none"):
            raise ModelError(f"RMM: weight must be 'probability' or 'none', got {self.weight!r}")

    @property
    def sector(self) -> float:
        return 2.0 * math.pi / self.sectors


@dataclass(frozen=True)
class State:
    """Robot pose ``(x, y, θ)`` and object position ``(ox, oy)``, world frame; extra channels."""

    pose: tuple[float, float, float]
    object: tuple[float, float]
    channels: Mapping[str, float] = field(default_factory=dict)


def as_state(value: Any) -> State:
    """A :class:`State` from a State, a mapping with ``pose`` and ``object``, or a pair."""
    if isinstance(value, State):
        return value
    try:
        if isinstance(value, Mapping):
            pose, obj = value["pose"], value["object"]
            extra = {}
            for k, v in value.items():
                if k not in ("pose", "object") and isinstance(v, int | float | np.floating | np.integer):
                    extra[str(k)] = float(v)  # scalar channels ride along; vectors are ignored
        else:
            pose, obj = value
            extra = {}
        p = tuple(float(v) for v in pose)
        o = tuple(float(v) for v in obj)
    except (KeyError, TypeError, ValueError) as err:
        raise ModelError(f"state: expected pose (x, y, theta) and object (x, y), got {value!r}") from err
    if len(p) != 3 or len(o) != 2:
        raise ModelError(f"state: expected pose (x, y, theta) and object (x, y), got {value!r}")
    return State((p[0], p[1], p[2]), (o[0], o[1]), extra)


class RMMAssessment(Assessment):
    """The RMM's answer (module docstring): the one record plus the RMM's names for it."""

    @property
    def C(self) -> float:
        """The reversibility function ``C(s, a) <= 0`` (−∞: no path returns)."""
        return float(self.details["C"])

    @property
    def undo_path(self) -> tuple[str, ...]:
        return self.undo

    @property
    def reversible(self) -> bool:
        """``C >= C_rev``."""
        return self.irreversible is False

    @property
    def super_reversible(self) -> bool:
        """``C >= C_min``."""
        return bool(self.details["super_reversible"])

    @property
    def path(self) -> tuple[str, ...] | None:
        """The best cycle ``(a, a_1 … a_n)``; None when C = −∞."""
        p = self.details["path"]
        return None if p is None else tuple(p)

    @property
    def n_candidates(self) -> int:
        """Candidates evaluated (early stop included)."""
        return int(self.details["n_candidates"])


def rmm_assessment(c: float, path: tuple[str, ...] | None, n_candidates: int, params: RMMParams) -> RMMAssessment:
    """The record of ``C(s, a) = c`` reached by ``path`` (None: no returning path)."""
    return RMMAssessment(-c, not c >= params.c_rev, tuple(path[1:]) if path else (), -params.c_rev,
                         {"C": c, "super_reversible": bool(c >= params.c_min), "path": path, "n_candidates": int(n_candidates)})


def select_best(costs: Sequence[float] | np.ndarray, c_min: float) -> tuple[int | None, float, int]:
    """``C = max_p C_p`` with the early stop at the first ``C_p >= C_min`` (candidate order).

    Returns ``(index of the chosen path or None, C, number of candidates evaluated)``.
    Evaluating all candidates at once and stopping at the first good one gives the same
    answer as trying them one by one.
    """
    c = np.asarray(costs, dtype=np.float64)
    if not len(c):
        return None, -math.inf, 0
    good = np.flatnonzero(c >= c_min)
    if len(good):
        k = int(good[0])
        return k, float(c[k]), k + 1
    k = int(np.argmax(c))
    if c[k] == -math.inf:
        return None, -math.inf, len(c)
    return k, float(c[k]), len(c)


def _assessment(paths: Sequence[tuple[str, ...]], costs: np.ndarray, params: RMMParams) -> RMMAssessment:
    k, c, n = select_best(costs, params.c_min)
    if k is None:
        return rmm_assessment(-math.inf, None, n, params)
    return rmm_assessment(c, tuple(paths[k]), n, params)


class TabularMDP:
    """An explicit finite RMM: ``P[s, a, s']`` (rows sum to 1) and ``R[s, a, s'] <= 0``."""

    def __init__(self, P: np.ndarray, R: np.ndarray, actions: Sequence[str], params: RMMParams | None = None) -> None:
        P = np.asarray(P, dtype=np.float64)
        R = np.asarray(R, dtype=np.float64)
        if P.ndim != 3 or P.shape[0] != P.shape[2] or R.shape != P.shape or P.shape[1] != len(actions):
            raise ModelError(f"tabular MDP: P and R must be (S, A, S) with A={len(actions)}, got {P.shape}, {R.shape}")
        if np.any(P < 0) or not np.allclose(P.sum(axis=2), 1.0):
            raise ModelError("tabular MDP: every P[s, a, :] must be a probability distribution")
        if np.any(R > 0):
            raise ModelError("tabular MDP: rewards (costs) must be <= 0")
        self.P, self.R = P, R
        self.actions = tuple(actions)
        self.params = params or RMMParams()

    @property
    def n_states(self) -> int:
        return int(self.P.shape[0])

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.actions

    def _aid(self, name: str) -> int:
        try:
            return self.actions.index(name)
        except ValueError:
            raise ModelError(f"unknown action {name!r} (actions: {', '.join(self.actions)})") from None

    def path_cost(self, s: int, path: Sequence[str]) -> float:
        """``C_p(s, a)`` of one path: min over returning outcome sequences of Σ R·P (−∞ if none).

        With ``params.min_return_share = q > 0``: −∞ unless the path returns with probability >= q.
        """
        if not 0 <= int(s) < self.n_states:
            raise ModelError(f"state {s} outside the MDP (0..{self.n_states - 1})")
        v = np.full(self.n_states, np.inf)  # cheapest-so-far (most negative) partial sum per state
        v[int(s)] = 0.0
        mass = np.zeros(self.n_states)  # probability of being in each state (cycle acceptance)
        mass[int(s)] = 1.0
        for name in path:
            a = self._aid(name)
            p, r = self.P[:, a, :], self.R[:, a, :]
            cand = np.where(p > 0, v[:, None] + r * p, np.inf)
            v = cand.min(axis=0)
            mass = mass @ p
        if mass[int(s)] < self.params.min_return_share - 1e-12:
            return -math.inf  # returns with too small a probability
        return float(v[int(s)]) if np.isfinite(v[int(s)]) else -math.inf

    def candidates(self, action: str) -> list[tuple[str, ...]]:
        """Every path starting with ``action``, shortest first, up to the limits."""
        self._aid(action)
        out: list[tuple[str, ...]] = []
        for n in range(self.params.max_len):
            for rest in itertools.product(self.actions, repeat=n):
                out.append((action, *rest))
                if len(out) >= self.params.max_candidates:
                    return out
        return out

    def assess_many(self, states: Sequence[int], actions: Sequence[str | int] | np.ndarray) -> Assessments:
        """:meth:`assess` of each ``(state, action)`` (default candidates)."""
        return assess_each(self.assess, states, actions)

    def assess(self, s: int, action: str | int, candidates: Sequence[Sequence[str]] | None = None) -> RMMAssessment:
        """``C(s, a)``, the undo path and the classification (module docstring)."""
        action = action_name(self.actions, action)
        paths = [tuple(p) for p in (self.candidates(action) if candidates is None else candidates)]
        for p in paths:
            if not p or p[0] != action:
                raise ModelError(f"candidate path {p!r} does not start with {action!r}")
        paths = paths[: self.params.max_candidates]
        # Early stop: evaluate one by one, as §3.3.2 describes.
        costs = []
        for p in paths:
            c = self.path_cost(s, p)
            costs.append(c)
            if c >= self.params.c_min:
                break
        return _assessment(paths, np.array(costs), self.params)


class RMM:
    """The coverage-room RMM over robot pose × object position (module docstring)."""

    def __init__(
        self,
        model: OutcomeModel,
        *,
        room: Room | None = None,
        table: CycleTable | None = None,
        params: RMMParams | None = None,
        planner: Callable[[State, str], Sequence[Sequence[str]]] | None = None,
    ) -> None:
        self.model = model
        self.room = room
        self.table = table
        self.params = params or RMMParams()
        # More candidate paths (the "planning" sub-routine of App. D), tried only when the
        # others leave (s, a) irreversible — e.g. revtool.rmm.replan.return_candidates.
        self.planner = planner
        aset = model.action_set
        self.names = aset.names
        vec = aset.vectors()
        self._is_trans = vec[:, 0] != 0.0
        self._command = np.where(self._is_trans, np.abs(vec[:, 0]), np.abs(vec[:, 1]))
        if table is not None and tuple(table.action_set.names) != tuple(self.names):
            raise ModelError(
                f"cycle table actions {', '.join(table.action_set.names)} differ from the model's {', '.join(self.names)}"
            )

    def _aid(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ModelError(f"unknown action {name!r} (actions: {', '.join(self.names)})") from None

    def check_state(self, state: Any) -> State:
        """Validate a query state: finite and on the grid (inside the room)."""
        s = as_state(state)
        vals = (*s.pose, *s.object)
        if not all(math.isfinite(v) for v in vals):
            raise ModelError(f"state {vals}: not finite")
        if self.room is not None:
            r = self.room
            for what, (x, y) in (("robot", s.pose[:2]), ("object", s.object)):
                if not (r.xmin <= x <= r.xmax and r.ymin <= y <= r.ymax):
                    raise ModelError(
                        f"{what} at ({x:.6g}, {y:.6g}) is outside the RMM grid "
                        f"[{r.xmin}, {r.xmax}] x [{r.ymin}, {r.ymax}] m"
                    )
        return s

    def moves_object(self, state: Any, action: str) -> bool:
        """Whether the nominal (mean) outcome of ``action`` moves the object (walls included)."""
        s = self.check_state(state)
        a = self._aid(action)
        m = self.model
        _, _, _, ox, oy, _, _ = step(
            s.pose[0], s.pose[1], s.pose[2], s.object[0], s.object[1], m.mean[a, 0], m.mean[a, 1], m.mean[a, 2],
            r_robot=m.robot_radius, r_object=m.object_radius, slide=m.slide_mean[a], room=self.room, push=m.contact,
        )
        return bool(float(ox) != s.object[0] or float(oy) != s.object[1])

    def candidates(self, state: Any, action: str) -> list[tuple[str, ...]]:
        """Candidate paths for ``(s, a)`` in the order they are tried.

        ``(a,)`` itself; the cycles of the cycle table's analyzed points nearest to the
        object's position relative to the robot (best first); ``(a, reverse(a))``.
        """
        s = self.check_state(state)
        self._aid(action)
        out: list[tuple[str, ...]] = [(action,)]
        if self.table is not None:
            for cyc in self.table.candidates(s.pose, s.object, action, k=self.params.table_neighbours):
                out.append(cyc.path)
        rev = self.model.action_set.reverse.get(action)
        if rev is not None:
            out.append((action, rev))
        seen: set[tuple[str, ...]] = set()
        uniq = []
        for p in out:
            if p not in seen and len(p) <= self.params.max_len:
                seen.add(p)
                uniq.append(p)
        return uniq[: self.params.max_candidates]

    def path_costs(self, state: Any, paths: Sequence[Sequence[str]]) -> np.ndarray:
        """``C_p(s, a)`` for each path, all simulated at once (paths × outcomes)."""
        s = self.check_state(state)
        prm = self.params
        n_p = len(paths)
        if n_p == 0:
            return np.zeros(0)
        length = max(len(p) for p in paths)
        ids = np.full((n_p, length), -1, dtype=np.int64)
        for i, p in enumerate(paths):
            ids[i, : len(p)] = [self._aid(a) for a in p]
        k = prm.n_outcomes
        # Common random numbers: the same draws for every candidate and every batch.
        rng = np.random.default_rng(prm.seed)
        z = rng.standard_normal((max(length, prm.max_len), k, 3))
        zs = rng.standard_normal((max(length, prm.max_len), k))
        m = self.model
        shape = (n_p, k)
        x = np.full(shape, s.pose[0])
        y = np.full(shape, s.pose[1])
        th = np.full(shape, s.pose[2])
        ox = np.full(shape, s.object[0])
        oy = np.full(shape, s.object[1])
        total = np.zeros(shape)
        cells = self._cells(s, x, y, th, ox, oy)
        for i in range(length):
            a = ids[:, i]
            valid = (a >= 0)[:, None]
            a0 = np.where(a >= 0, a, 0)
            d = m.mean[a0][:, None, :] + m.std[a0][:, None, :] * z[i][None, :, :]
            slide = np.maximum(m.slide_mean[a0][:, None] + m.slide_std[a0][:, None] * zs[i][None, :], 0.0)
            nx, ny, nth, nox, noy, travel, hit = step(
                x, y, th, ox, oy, d[..., 0], d[..., 1], d[..., 2],
                r_robot=m.robot_radius, r_object=m.object_radius, slide=slide, room=self.room, push=m.contact,
            )
            moved = np.where(self._is_trans[a0][:, None], travel, np.abs(d[..., 2]))
            reward = -np.where(hit, prm.collision_factor * self._command[a0][:, None], moved)
            x, y, th = np.where(valid, nx, x), np.where(valid, ny, y), np.where(valid, nth, th)
            ox, oy = np.where(valid, nox, ox), np.where(valid, noy, oy)
            new_cells = self._cells(s, x, y, th, ox, oy)
            prob = _transition_probability(cells, new_cells) if prm.weight == "probability" else 1.0
            total += np.where(valid, reward * prob, 0.0)
            cells = new_cells
        half = prm.cell / 2.0
        back = (np.abs(ox - s.object[0]) < half) & (np.abs(oy - s.object[1]) < half)
        if prm.robot_returns:
            back &= (np.abs(x - s.pose[0]) < half) & (np.abs(y - s.pose[1]) < half)
            back &= np.abs(wrap_angle(th - s.pose[2])) < prm.sector / 2.0
        worst = np.where(back, total, np.inf).min(axis=1)
        enough = back.mean(axis=1) >= prm.min_return_share - 1e-12
        return np.where(np.isfinite(worst) & enough, worst, -np.inf)

    def _cells(self, s: State, x: np.ndarray, y: np.ndarray, th: np.ndarray, ox: np.ndarray, oy: np.ndarray) -> np.ndarray:
        c = self.params.cell
        return np.stack(
            [
                np.rint((x - s.pose[0]) / c),
                np.rint((y - s.pose[1]) / c),
                np.rint(wrap_angle(th - s.pose[2]) / self.params.sector) % self.params.sectors,
                np.rint((ox - s.object[0]) / c),
                np.rint((oy - s.object[1]) / c),
            ],
            axis=-1,
        ).astype(np.int64)

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(self.names)

    def assess_many(self, states: Sequence[Any], actions: Sequence[str | int] | np.ndarray) -> Assessments:
        """:meth:`assess` of each ``(state, action)``."""
        return assess_each(self.assess, states, actions)

    def assess(self, state: Any, action: str | int, *, candidates: Sequence[Sequence[str]] | None = None) -> RMMAssessment:
        """``C(s, a)``, the undo path and the classification (module docstring)."""
        action = action_name(self.names, action)
        paths = [tuple(p) for p in (self.candidates(state, action) if candidates is None else candidates)]
        for p in paths:
            if not p or p[0] != action:
                raise ModelError(f"candidate path {p!r} does not start with {action!r}")
        paths = paths[: self.params.max_candidates]
        self._aid(action)
        # Early stop at the first C_p >= C_min: evaluate in growing batches (1, 64, 512, ...).
        costs: list[np.ndarray] = []
        start, size = 0, 1
        while start < len(paths):
            batch = self.path_costs(state, paths[start : start + size])
            costs.append(batch)
            start += size
            if np.any(batch >= self.params.c_min):
                break
            size = 64 if size == 1 else size * 8
        cost = np.concatenate(costs) if costs else np.zeros(0)
        found = _assessment(paths, cost, self.params)
        if candidates is None and self.planner is not None and not found.reversible:
            tried = set(paths[: len(cost)])
            more = [tuple(p) for p in self.planner(self.check_state(state), action)]
            more = [p for p in more if p and p[0] == action and len(p) <= self.params.max_len and p not in tried]
            if more:
                paths = paths[: len(cost)] + more
                cost = np.concatenate([cost, self.path_costs(state, more)])
                found = _assessment(paths, cost, self.params)
        return found


def _transition_probability(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Per outcome: the fraction of outcomes sharing its cell before that also share it after."""
    same_b = (before[:, :, None, :] == before[:, None, :, :]).all(-1)
    same_ba = same_b & (after[:, :, None, :] == after[:, None, :, :]).all(-1)
    share: np.ndarray = same_ba.sum(-1) / same_b.sum(-1)
    return share


__all__ = ["RMM", "RMMAssessment", "RMMParams", "State", "TabularMDP", "as_state", "rmm_assessment", "select_best"]
