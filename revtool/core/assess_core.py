"""The one assessment core of the model-free model (Fig. 4.3), numpy only.

Every assessor of reversibilities — :class:`revtool.reversibility.ReversibilityModel`, the
robot's :class:`revtool.runtime.RuntimeModel`, the online
:class:`revtool.reversibility.incremental.OnlineLearner` and the scikit-learn
:class:`revtool.reversibility.estimator.ReversibilityEstimator` (and the naive reference
:mod:`revtool.reversibility.naive`) — checks its queries and computes ``v_rev`` here:

- :func:`action_id` / :func:`action_ids`: an action name or id → the id (``ModelError`` otherwise);
- :func:`check_state` / :func:`check_states`: a state (or rows of states) of the model's width,
  finite (``ModelError`` otherwise);
- :func:`select_vrev`: reversibilities with ``a_fwd = a`` (available at ``t``), ``d_orig <
  ε_orig``, ranked by ``d_orig`` (ties: memory order), weights ``1/i^p`` → ``(v_rev, n_selected)``;
- :func:`weighted_vrev`: the one canonical ``v_rev`` formula (bit-identical everywhere);
- :func:`decide`: ``v_rev`` → prediction code (-1 none, 0 reversible, 1 irreversible).
- :func:`threshold_of`: the ε of an action from a per-action threshold vector.

Imports only numpy, the standard library and :mod:`revtool.core.errors` (the runtime uses it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from revtool.core.errors import ModelError


class _PointDistance(Protocol):
    def to_point(self, points: np.ndarray, q: np.ndarray) -> np.ndarray: ...


def action_id(names: Sequence[str], action: Any) -> int:
    """The id of ``action`` (a name of ``names`` or an id in ``0..len(names)-1``).

    >>> action_id(("F", "B"), "B"), action_id(("F", "B"), 0)
    (1, 0)
    >>> action_id(("F", "B"), "X")
    Traceback (most recent call last):
    ...
    revtool.core.errors.ModelError: unknown action 'X' (actions: F, B)
    """
    if isinstance(action, str):
        if action not in names:
            raise ModelError(f"unknown action {action!r} (actions: {', '.join(names)})")
        return list(names).index(action)
    a = int(action)
    if not 0 <= a < len(names):
        raise ModelError(f"action id {a} outside 0..{len(names) - 1}")
    return a


def action_ids(names: Sequence[str], actions: Sequence[Any] | np.ndarray, *, allow_none: bool = False) -> np.ndarray:
    """Ids of many actions (names or ids); ``allow_none``: integer id -1 = no action."""
    arr = np.asarray(actions).reshape(-1)
    if arr.dtype.kind in "UO":
        return np.array([action_id(names, x) for x in arr.tolist()], dtype=np.int64)
    if not allow_none:
        return np.array([action_id(names, x) for x in arr.tolist()], dtype=np.int64)
    a = arr.astype(np.int64)
    if np.any((a < -1) | (a >= len(names))):
        raise ModelError(f"action ids must be in -1..{len(names) - 1}")
    return a


def check_state(state: Any, n_channels: int, what: str = "the model") -> np.ndarray:
    """``state`` as a finite float64 vector of ``n_channels`` values (``ModelError`` otherwise)."""
    q = np.asarray(state, dtype=np.float64).reshape(-1)
    if q.shape != (n_channels,):
        raise ModelError(f"state has {q.size} channel(s), {what} expects {n_channels}")
    if not np.all(np.isfinite(q)):
        raise ModelError("state contains NaN/inf")
    return q


def check_states(states: Any, n_channels: int, what: str = "the model") -> np.ndarray:
    """Rows of states as a finite ``(N, n_channels)`` float64 array (``ModelError`` otherwise)."""
    s = np.asarray(states, dtype=np.float64)
    if s.shape[-1:] != (n_channels,):
        raise ModelError(f"state has {s.shape[-1] if s.ndim else 0} channel(s), {what} expects {n_channels}")
    if not np.all(np.isfinite(s)):
        raise ModelError("state contains NaN/inf")
    return s.reshape(-1, n_channels)


def rank_weights(n: int, power: float = 3.0) -> np.ndarray:
    """Weights 1/i^power for ranks i = 1..n (Fig. 4.3: 1, 1/8, 1/27, ...).

    >>> rank_weights(3).round(4).tolist()  # Fig. 4.3: 1, 1/8, 1/27
    [1.0, 0.125, 0.037]
    """
    return np.arange(1, n + 1, dtype=np.float64) ** -float(power)


def weighted_vrev(d_rev_ranked: np.ndarray, power: float = 3.0) -> float:
    """``v_rev`` of reversibilities already in rank order — the one canonical formula.

    Every exact ``v_rev`` in revtool is computed by this function on a fresh contiguous
    array, so all paths give bit-identical values when they are exact.

    >>> import numpy as np
    >>> round(weighted_vrev(np.array([1.0, 5.0, 9.0])), 4)  # nearest reversibility weighs most
    1.6853
    """
    d = np.ascontiguousarray(d_rev_ranked, dtype=np.float64)
    w = rank_weights(len(d), power)
    return float(np.sum(w * d) / np.sum(w))


def select_vrev(s_init: np.ndarray, a_fwd: np.ndarray, d_rev: np.ndarray, dist: _PointDistance, state: np.ndarray,
                action: int, eps_orig: float, power: float = 3.0, *, available_from: np.ndarray | None = None,
                t: int = 0) -> tuple[float, int]:
    """``(v_rev, n_selected)`` of ``action`` in ``state`` (Fig. 4.3); v_rev NaN when nothing is selected.

    Rows with ``a_fwd == action`` (and ``available_from <= t`` when given), ``d_orig =
    dist.to_point(s_init, state) < eps_orig`` strictly, ranked by ``d_orig`` with ties in row
    order, weighted ``1/i^power`` (:func:`weighted_vrev`).
    """
    mask = a_fwd == action
    if available_from is not None:
        mask &= available_from <= t
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return float("nan"), 0
    d = dist.to_point(s_init[idx], state)
    keep = d < eps_orig
    idx, d = idx[keep], d[keep]
    if len(idx) == 0:
        return float("nan"), 0
    order = np.argsort(d, kind="stable")  # ties keep memory order
    return weighted_vrev(d_rev[idx[order]], power), len(idx)


def decide(v_rev: np.ndarray, eps_rev: float | np.ndarray) -> np.ndarray:
    """Prediction codes: -1 none (NaN), 1 irreversible (v_rev > ε_rev), 0 reversible
    (``eps_rev``: one number, or one per query)."""
    v = np.asarray(v_rev, dtype=np.float64)
    pred = np.where(v > eps_rev, 1, 0).astype(np.int8)
    pred[np.isnan(v)] = -1
    return pred


def threshold_of(per_action: np.ndarray | None, default: float, a: int) -> float:
    """The threshold of action id ``a``: ``per_action[a]`` when a per-action vector is given,
    else ``default`` (and ``default`` for ``a = -1``, no action)."""
    if per_action is None or a < 0:
        return float(default)
    return float(per_action[a])


__all__ = ["action_id", "action_ids", "check_state", "check_states", "decide", "rank_weights", "select_vrev",
           "threshold_of", "weighted_vrev"]
