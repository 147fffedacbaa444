"""Steps sorted into translations and rotations, consecutive pairs, and d_rev between their states.

>>> import numpy as np
>>> step_kinds(np.array([[0.5, 0.0], [0.0, 0.3], [0.2, 0.1]])).tolist()  # T, R, neither
[1, 2, 0]
>>> pair_sets(np.array([1, 2, 1]), np.array([1, 2, 2])).tolist()  # TT, RR, RT-TR
[0, 1, 2]
"""

from __future__ import annotations

import numpy as np

from revtool.core.distances import as_distance, paired
from revtool.core.errors import PairsError
from revtool.core.steptable import StepTable
from revtool.pairs.params import DISTANCES, KIND_R, KIND_T, SET_OTHER, SET_RR, SET_RTTR, SET_TT, ProgressCallback


def state_distance(
    a: np.ndarray,
    b: np.ndarray,
    rows_a: np.ndarray,
    rows_b: np.ndarray,
    metric: str = "manhattan",
    *,
    cap: float | None = None,
    finite: bool | None = None,
    on_progress: ProgressCallback | None = None,
) -> tuple[np.ndarray, int]:
    """``d(a[rows_a[k]], b[rows_b[k]])`` for every k, in chunks; returns (distances, NaN cells).

    The one d_rev of :mod:`revtool.core.distances` (:func:`~revtool.core.distances.paired`): +inf
    readings are replaced by ``cap`` (default: the largest finite reading of a and b); NaN
    cells are left out of the sum (and counted). A row of only NaN gives NaN.
    ``finite=True`` promises that a and b hold no inf/NaN (skips those checks).

    >>> a = np.array([[1.0, np.inf, 2.0], [np.nan, np.nan, np.nan]])
    >>> b = np.array([[1.0, np.inf, 5.0], [1.0, 1.0, 1.0]])
    >>> state_distance(a, b, [0, 0, 1], [0, 1, 1], "manhattan", cap=10.0)
    (array([ 3., 10., nan]), 3)
    """
    if metric not in DISTANCES:
        raise PairsError(f"unknown distance {metric!r} (choose from {', '.join(DISTANCES)})")
    return paired(as_distance(metric), a, b, rows_a, rows_b, cap=cap, finite=finite, on_progress=on_progress)


def step_kinds(action_vec: np.ndarray, trans_tol: float = 1e-6, rot_tol: float = 1e-6) -> np.ndarray:
    """(N,) int8: 1 translation (m_rot zero), 2 rotation (m_trans zero), 0 neither/both.

    >>> import numpy as np
    >>> step_kinds(np.array([[0.5, 0.0], [0.0, 0.3], [0.2, 0.1], [0.0, 0.0]])).tolist()  # T, R, neither, neither
    [1, 2, 0, 0]
    """
    v = np.asarray(action_vec, dtype=np.float64).reshape(-1, 2)
    zt = np.abs(v[:, 0]) <= trans_tol
    zr = np.abs(v[:, 1]) <= rot_tol
    kind = np.zeros(len(v), dtype=np.int8)
    kind[zr & ~zt] = KIND_T
    kind[zt & ~zr] = KIND_R
    return kind


def consecutive_pairs(table: StepTable) -> np.ndarray:
    """Indices i such that steps i and i+1 are consecutive steps of one episode.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # discrete actions F, B, L, R with a logged reverse table
    >>> idx = consecutive_pairs(table)
    >>> idx[:3].tolist(), len(idx)  # steps i with i+1 in the same episode
    ([0, 1, 2], 299)
    """
    n = len(table)
    if n < 2:
        return np.zeros(0, dtype=np.int64)
    same = table.episode[1:] == table.episode[:-1]
    t = table.t
    same &= t[1:] >= t[:-1]
    return np.flatnonzero(same).astype(np.int64)


def pair_sets(kind_p: np.ndarray, kind_q: np.ndarray) -> np.ndarray:
    """(M,) int8 set code: 0 TT, 1 RR, 2 RT-TR, -1 other (a step that is neither kind).

    >>> import numpy as np
    >>> pair_sets(np.array([1, 2, 1, 0]), np.array([1, 2, 2, 1])).tolist()  # TT, RR, RT-TR, other
    [0, 1, 2, -1]
    """
    s = np.full(len(kind_p), SET_OTHER, dtype=np.int8)
    s[(kind_p == KIND_T) & (kind_q == KIND_T)] = SET_TT
    s[(kind_p == KIND_R) & (kind_q == KIND_R)] = SET_RR
    mixed = ((kind_p == KIND_T) & (kind_q == KIND_R)) | ((kind_p == KIND_R) & (kind_q == KIND_T))
    s[mixed] = SET_RTTR
    return s


def nonzero_component(vec: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """The non-zero component of each action: m_trans for translations, m_rot for rotations."""
    v = np.asarray(vec, dtype=np.float64).reshape(-1, 2)
    return np.where(kind == KIND_R, v[:, 1], v[:, 0])


def is_discrete(table: StepTable) -> bool:
    """A log of discrete actions: every step has an action id and (mostly) its set's vector."""
    aset = table.action_set
    if aset is None or len(table) == 0 or (table.action_id < 0).any() or len(aset.actions) < 2:
        return False
    ref = aset.vectors()[table.action_id]
    tol = 0.25 * np.maximum(np.abs(ref), 1e-12)
    consistent = (np.abs(table.action_vec - ref) <= tol).all(axis=1)
    return bool(consistent.mean() >= 0.9)


def check_table(table: StepTable, source: str) -> None:
    """Refuse a table the analysis cannot use (no steps, a one-channel state)."""
    if len(table) == 0:
        raise PairsError(f"{source}: no steps")
    if table.n_channels < 2:
        raise PairsError(
            f"{source}: the state has {table.n_channels} channel(s); pair identification needs a "
            "multi-channel state (e.g. a laser scan) - choose more channels with --channels"
        )


__all__ = ["check_table", "consecutive_pairs", "is_discrete", "nonzero_component", "pair_sets", "state_distance", "step_kinds"]
