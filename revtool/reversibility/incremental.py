"""Learning while acting: reversibilities added one at a time, exact Fig. 4.3 queries at any time.

:mod:`.online` runs the thesis' online pass over a whole log at once. A robot (or a
Gymnasium shield, :mod:`revtool.shield`) learns from a stream instead: after every executed
step it tells :class:`OnlineLearner` what it did (``observe(state_before, action,
state_after)``) and before every step it asks ``assess``/``assess_many``. Rebuilding the
model each step would cost O(M log M) per step; here each reversibility is appended once.

:class:`IncrementalMemory` keeps, per forward action, the reversibilities' transformed
initial states in a growing buffer, a k-d tree over a prefix of them and a brute-force
tail; the tree is rebuilt when the tail outgrows a quarter of the prefix (the ×1.25
growth of :mod:`.fast`, amortised O(log M) per insert). A query is exact: the tree's ball
search (radius ε_orig widened by the screening tolerance of
:meth:`~.distances.Distance.screen_tolerance`) plus the tail give every candidate; the
canonical distances of :mod:`.distances` decide ``d_orig < ε_orig``, ranking with ties in
memory order and :func:`~.naive.weighted_vrev` give ``v_rev`` — the values
:mod:`.naive` computes (a test compares them on random streams).

:class:`OnlineLearner` forms the reversibilities from the stream exactly as
:func:`.memory.extract` does from a log — rows ``k``, ``k+1`` of the same episode where
``a_{k+1}`` is the reverse of ``a_k`` — with the same availability rule (usable from row
``k + 3``, Fig. 4.3), so its answers at row ``t`` are those of
:func:`.online.online_assess` on the log of the executed steps (tested). Thresholds:

- given numbers (``ReversibilityParams(eps_orig=..., eps_rev=...)``) are used as they are;
- ``auto`` thresholds (and the noise-aware predictor's weights) are derived by
  :func:`.params.resolve` from the reversibilities completed so far — never from the
  future — first when ``min_reversibilities`` of them exist (at least two of one action),
  then again each time their number has doubled (16, 32, 64, ... by default). Until the
  first resolution there is no prediction. A prior model (pre-loaded experience) brings
  its thresholds and distance and is in memory from row 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from revtool.core import assess_core as core
from revtool.core.assessment import Assessments, ModelFreeAssessment, verdict
from revtool.core.distances import Distance
from revtool.core.errors import ModelError
from revtool.core.steptable import ActionSet
from revtool.reversibility.memory import AVAILABLE_LAG, Reversibilities
from revtool.reversibility.params import Resolved, ReversibilityParams, resolve
from revtool.reversibility.prepare import check_prior_scale

#: the tail is brute-forced until it exceeds max(TAIL_MIN, TAIL_FRACTION x tree size)
TAIL_MIN = 64
TAIL_FRACTION = 0.25
#: first threshold resolution of an ``auto`` learner (then at each doubling)
MIN_REVERSIBILITIES = 16


class _Growing:
    """An append-only (n, *shape) float64/int64 array with amortised doubling."""

    def __init__(self, shape: tuple[int, ...], dtype: type) -> None:
        self.data: np.ndarray = np.zeros((16, *shape), dtype=dtype)
        self.n = 0

    def append(self, row: Any) -> None:
        if self.n == len(self.data):
            self.data = np.concatenate([self.data, np.zeros_like(self.data)])
        self.data[self.n] = row
        self.n += 1

    @property
    def view(self) -> np.ndarray:
        return self.data[: self.n]


class _Bucket:
    """The reversibilities of one forward action: memory indices, tree prefix, tail."""

    def __init__(self) -> None:
        self.index = _Growing((), np.int64)  # into the memory's arrays, ascending
        self.available = _Growing((), np.int64)  # non-decreasing (stream order)
        self.tree: cKDTree | None = None
        self.n_tree = 0

    def refresh(self, coords: np.ndarray) -> None:
        """Rebuild the tree when the tail has outgrown the prefix (``coords``: transformed s_init)."""
        n = self.index.n
        if n - self.n_tree > max(TAIL_MIN, TAIL_FRACTION * self.n_tree):
            self.tree = cKDTree(coords[self.index.view], balanced_tree=False, compact_nodes=False)
            self.n_tree = n


class IncrementalMemory:
    """Reversibilities in memory order, with exact assessment at any time (module docstring)."""

    def __init__(self, n_channels: int, dist: Distance, power: float = 3.0) -> None:
        self.n_channels = int(n_channels)
        self.power = float(power)
        self.s_init = _Growing((self.n_channels,), np.float64)
        self.s_interim = _Growing((self.n_channels,), np.float64)
        self.s_final = _Growing((self.n_channels,), np.float64)
        self.a_fwd = _Growing((), np.int64)
        self.a_rev = _Growing((), np.int64)
        self.step = _Growing((), np.int64)
        self.available_from = _Growing((), np.int64)
        self.set_distance(dist)

    def __len__(self) -> int:
        return self.a_fwd.n

    def set_distance(self, dist: Distance) -> None:
        """Use ``dist`` for d_orig and d_rev from now on (recomputes both; rebuilds the trees)."""
        self.dist = dist
        self._coords = _Growing((self.n_channels,), np.float64)
        self._d_rev = _Growing((), np.float64)
        self._buckets: dict[int, _Bucket] = {}
        self._coord_max = 0.0
        for j in range(len(self)):
            self._index(j)

    def _index(self, j: int) -> None:
        x = self.s_init.data[j]
        c = self.dist.transform(x)
        self._coords.append(c)
        self._coord_max = max(self._coord_max, float(np.max(np.abs(c))) if len(c) else 0.0)
        self._d_rev.append(self.dist.rowwise(self.s_final.data[j : j + 1], self.s_init.data[j : j + 1])[0])
        b = self._buckets.setdefault(int(self.a_fwd.data[j]), _Bucket())
        b.index.append(j)
        b.available.append(self.available_from.data[j])

    def add(self, s_init: np.ndarray, a_fwd: int, s_interim: np.ndarray, a_rev: int, s_final: np.ndarray,
            step: int, available_from: int) -> None:
        """Append one reversibility (``available_from`` must not decrease within an action)."""
        b = self._buckets.get(int(a_fwd))
        if b is not None and b.available.n and available_from < b.available.data[b.available.n - 1]:
            raise ModelError("reversibilities must be added in the order they become available")
        for arr, v in ((self.s_init, s_init), (self.s_interim, s_interim), (self.s_final, s_final),
                       (self.a_fwd, a_fwd), (self.a_rev, a_rev), (self.step, step),
                       (self.available_from, available_from)):
            arr.append(v)
        self._index(len(self) - 1)

    @property
    def d_rev(self) -> np.ndarray:
        return self._d_rev.view

    def reversibilities(self) -> Reversibilities:
        """The memory as a :class:`~.memory.Reversibilities` (views, no copy)."""
        return Reversibilities(self.s_init.view, self.s_interim.view, self.s_final.view, self.a_fwd.view,
                               self.a_rev.view, self.step.view, self.available_from.view)

    def query(self, state: np.ndarray, action: int, t: int, eps_orig: float) -> tuple[float, int]:
        """``(v_rev, n_selected)`` of ``action`` in ``state`` at row ``t`` (NaN: nothing selected)."""
        b = self._buckets.get(int(action))
        if b is None:
            return float("nan"), 0
        m = int(np.searchsorted(b.available.view, t, side="right"))  # entries usable at t
        if m == 0:
            return float("nan"), 0
        b.refresh(self._coords.data)
        q = np.asarray(state, dtype=np.float64)
        parts = []
        if b.tree is not None and b.n_tree:
            # radius in the transformed norm, widened to cover screening rounding
            rel, abs_ = self.dist.screen_tolerance(self.n_channels, max(self._coord_max, float(np.max(np.abs(
                self.dist.transform(q)))) if len(q) else 0.0))
            r = float(np.sqrt(eps_orig)) if self.dist.name == "sqeuclidean" else float(eps_orig)
            hits = b.tree.query_ball_point(self.dist.transform(q), r * (1.0 + rel) + abs_ + 1e-12 * r,
                                           p=self.dist.minkowski_p, return_sorted=False)
            parts.append(np.asarray(hits, dtype=np.int64))
        parts.append(np.arange(b.n_tree, b.index.n, dtype=np.int64))
        pos = np.concatenate(parts)
        pos = np.sort(pos[pos < m])  # bucket positions, i.e. memory order
        if len(pos) == 0:
            return float("nan"), 0
        idx = b.index.data[pos]  # the candidates of this action, in memory order: the one selection decides
        return core.select_vrev(self.s_init.data[idx], self.a_fwd.data[idx], self._d_rev.data[idx], self.dist, q,
                                int(action), eps_orig, self.power)


class OnlineLearner:
    """The world-model-free model learned from a stream of executed steps (module docstring).

    >>> import numpy as np
    >>> from revtool.core.steptable import Action, ActionSet
    >>> aset = ActionSet((Action("F", (0.1, 0.0)), Action("B", (-0.1, 0.0))), {"F": "B", "B": "F"})
    >>> ol = OnlineLearner(aset, 2, ReversibilityParams(eps_orig=5.0, eps_rev=1.0))
    >>> [ol.observe(*step) for step in [([0, 0], "F", [1, 0]), ([1, 0], "B", [0, 0]), ([0, 0], "F", [1, 0])]]
    [False, True, True]
    >>> ol.assess_arrays([[0.0, 0.0]], ["F"])[0]  # v_rev: the undo held exactly
    array([0.])
    """

    def __init__(self, action_set: ActionSet, n_channels: int, params: ReversibilityParams | None = None, *,
                 reverse_ids: np.ndarray | None = None, prior: Any = None, scale: float | None = None,
                 min_reversibilities: int = MIN_REVERSIBILITIES) -> None:
        self.action_set = action_set
        self.params = params or ReversibilityParams()
        self.reverse_ids = np.asarray(action_set.reverse_ids() if reverse_ids is None else reverse_ids, dtype=np.int64)
        if len(self.reverse_ids) != len(action_set.actions):
            raise ModelError(f"reverse_ids: {len(self.reverse_ids)} entries for {len(action_set.actions)} actions")
        self.n_channels = int(n_channels)
        self.scale = scale
        self.min_reversibilities = max(2, int(min_reversibilities))
        self.time = 0  # rows observed so far = the row the next step will have
        self._last: tuple[np.ndarray, int, np.ndarray, int] | None = None  # (before, action, after, episode)
        self.resolved: Resolved | None = None
        self._next_resolve = self.min_reversibilities
        self.resolutions = 0
        p = self.params
        # Thresholds and distance known without data: given numbers, an unweighted distance.
        self._fixed = (p.eps_orig != "auto" and p.eps_rev != "auto" and p.predictor == "faithful"
                       and (p.distance != "scaled" or p.weights is not None))
        self.memory = IncrementalMemory(self.n_channels, Distance("euclidean"), p.power)
        self.n_prior = 0
        if prior is not None:
            self._load_prior(prior)
        elif self._fixed:
            self.resolved = resolve(p, self.memory.reversibilities())
            self.memory.set_distance(self.resolved.dist)

    # -- setup ---------------------------------------------------------------------------
    def _load_prior(self, prior: Any) -> None:
        """Pre-loaded experience: a ReversibilityModel's reversibilities, available from row 0."""
        if prior.n_channels != self.n_channels:
            raise ModelError(f"prior model has {prior.n_channels} state channels, the stream has {self.n_channels}")
        names = self.action_set.names
        mapping = np.array([names.index(n) if n in names else -1 for n in prior.action_set.names], dtype=np.int64)
        self.resolved = prior.resolved
        if prior.resolved.eps_rev_per_action is not None:  # a per-action prior: its thresholds by this stream's ids
            r, where = prior.resolved, {n: i for i, n in enumerate(prior.action_set.names)}
            self.resolved = replace(r, eps_orig_per_action=np.array([r.eps_orig_of(where.get(n, -1)) for n in names]),
                                    eps_rev_per_action=np.array([r.eps_rev_of(where.get(n, -1)) for n in names]))
        self.memory.set_distance(prior.resolved.dist)
        if self.scale is not None:
            check_prior_scale(prior.scale, self.scale)  # states are scaled once, where they are read
        r = prior.rev
        s_interim, s_final = r.s_interim, r.s_final  # read once: a fitted model's are gathered from its table's rows
        for j in range(len(r)):
            a, ra = int(mapping[r.a_fwd[j]]), int(mapping[r.a_rev[j]])
            if a >= 0:
                self.memory.add(r.s_init[j], a, s_interim[j], ra, s_final[j], -1, 0)
        self.n_prior = len(self.memory)
        self._fixed = True  # a prior brings its thresholds (as online_assess(prior=...) does)

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.action_set.names

    @property
    def eps_orig(self) -> float:
        return self.resolved.eps_orig if self.resolved is not None else float("nan")

    @property
    def eps_rev(self) -> float:
        return self.resolved.eps_rev if self.resolved is not None else float("nan")

    def _action_id(self, action: str | int) -> int:
        return core.action_id(self.action_set.names, action)

    def _state(self, state: Any) -> np.ndarray:
        return core.check_state(state, self.n_channels, "the learner")

    # -- learning ------------------------------------------------------------------------
    def observe(self, state_before: Any, action: str | int, state_after: Any, episode: int = 0) -> bool:
        """Record one executed step (row ``self.time``); return True when it completed a reversibility."""
        before, after = self._state(state_before), self._state(state_after)
        a = self._action_id(action)
        formed = False
        last = self._last
        if last is not None and last[3] == episode and self.reverse_ids[last[1]] == a:
            k = self.time - 1  # the forward step's row
            self.memory.add(last[0], last[1], last[2], a, after, k, k + AVAILABLE_LAG)
            formed = True
        self._last = (before, a, after, int(episode))
        self.time += 1
        if formed and not self._fixed and len(self.memory) >= self._next_resolve:
            self._resolve()
        return formed

    def _resolve(self) -> None:
        rev = self.memory.reversibilities()
        if np.max(rev.counts(len(self.action_set.actions))) < 2:
            return  # auto ε_orig needs two reversibilities of one action
        res = resolve(self.params, rev)
        if res.dist.name != self.memory.dist.name or res.dist.weights is not None:
            self.memory.set_distance(res.dist)
        self.resolved = res
        self.resolutions += 1
        while self._next_resolve <= len(self.memory):
            self._next_resolve *= 2

    # -- assessment ----------------------------------------------------------------------
    def assess_arrays(self, states: Any, actions: Sequence[str | int] | np.ndarray,
                      t: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(v_rev, prediction, n_selected)`` of each (state, action) at row ``t`` (default: now)."""
        s = np.asarray(states, dtype=np.float64).reshape(-1, self.n_channels)
        acts = [self._action_id(a) for a in (actions.tolist() if isinstance(actions, np.ndarray) else actions)]
        if len(acts) != len(s):
            raise ModelError(f"{len(s)} states but {len(acts)} actions")
        t = self.time if t is None else int(t)
        v = np.full(len(acts), np.nan)
        n = np.zeros(len(acts), dtype=np.int64)
        eps_rev = np.full(len(acts), self.eps_rev)
        if self.resolved is not None:
            for i, a in enumerate(acts):
                v[i], n[i] = self.memory.query(self._state(s[i]), a, t, self.resolved.eps_orig_of(a))
                eps_rev[i] = self.resolved.eps_rev_of(a)
        return v, core.decide(v, eps_rev), n

    def eps_rev_of(self, action: str | int) -> float:
        """ε_rev of ``action`` (a per-action prior's own; NaN before the first resolution)."""
        return self.resolved.eps_rev_of(self._action_id(action)) if self.resolved is not None else float("nan")

    def undo_of(self, action: str | int) -> tuple[str, ...]:
        r = int(self.reverse_ids[self._action_id(action)])
        return (self.action_set.names[r],) if r >= 0 else ()

    # -- the assessment contract (revtool.core.assessment) ------------------------------------
    def assess(self, state: Any, action: str | int) -> ModelFreeAssessment:
        """The assessment of ``action`` in ``state`` now (as ``ReversibilityModel.assess``)."""
        v, p, n = self.assess_arrays([state], [action])
        eps_rev = self.eps_rev_of(action)
        return ModelFreeAssessment(float(v[0]), verdict(int(p[0])), self.undo_of(action), eps_rev,
                                   {"n_selected": int(n[0]), "reward": eps_rev - float(v[0])})

    def assess_many(self, states: Any, actions: Sequence[str | int] | np.ndarray) -> Assessments:
        """Many queries at the current row; ``details``: ``n_selected``, ``reward`` arrays."""
        acts = list(actions.tolist() if isinstance(actions, np.ndarray) else actions)
        v, p, n = self.assess_arrays(states, acts)
        eps = np.array([self.eps_rev_of(a) for a in acts], dtype=np.float64) if acts else np.zeros(0)
        details: dict[str, Any] = {"n_selected": n, "reward": eps - v}
        if self.resolved is not None and self.resolved.eps_rev_per_action is not None:
            details["eps_rev"] = eps
        return Assessments(v, p, tuple(self.undo_of(a) for a in acts), self.eps_rev, details)

    def summary(self) -> dict[str, Any]:
        return {
            "rows": self.time,
            "reversibilities": len(self.memory),
            "prior_reversibilities": self.n_prior,
            "eps_orig": self.eps_orig,
            "eps_rev": self.eps_rev,
            "resolutions": self.resolutions,
            "thresholds": dict(self.resolved.thresholds) if self.resolved is not None else None,
        }


__all__ = ["MIN_REVERSIBILITIES", "IncrementalMemory", "OnlineLearner"]
