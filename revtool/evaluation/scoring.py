"""Scoring on the collision ground truth (thesis §4.1.1, App. B §3.6).

A prediction is correct when ``(prediction == 1) == collision``; "no prediction" (−1)
counts as wrong (thesis §4.1.1, "If no prediction is made, then it counts as incorrect
prediction"). Success rate per window: consecutive, non-overlapping windows of ``window``
steps (100 in the thesis) starting at step 0; a trailing partial window is left out of the
curve (a log shorter than one window gives one window over all its steps).
"""

from __future__ import annotations

import numpy as np

from revtool.core.assessment import NO_PREDICTION
from revtool.core.errors import EvaluationError


def correct(prediction: np.ndarray, collision: np.ndarray) -> np.ndarray:
    """(N,) bool: the prediction was made and matched the ground truth.

    >>> import numpy as np
    >>> correct(np.array([1, 0, -1]), np.array([True, True, False])).tolist()  # "no prediction" is wrong
    [True, False, False]
    """
    p = np.asarray(prediction)
    c = np.asarray(collision, dtype=bool)
    hit: np.ndarray = (p != NO_PREDICTION) & ((p == 1) == c)
    return hit


def window_rates(hits: np.ndarray, window: int) -> np.ndarray:
    """Success rate of each consecutive full window of ``window`` steps (see module docstring).

    >>> import numpy as np
    >>> window_rates(np.array([1, 1, 0, 1, 0, 0, 1, 1], dtype=bool), 4).tolist()
    [0.75, 0.5]
    """
    hits = np.asarray(hits, dtype=np.float64)
    if window < 1:
        raise EvaluationError(f"window must be >= 1, got {window}")
    n = len(hits)
    if n == 0:
        return np.zeros(0)
    if n < window:
        return np.array([hits.mean()])
    k = n // window
    rates: np.ndarray = hits[: k * window].reshape(k, window).mean(axis=1)
    return rates


def window_ends(n: int, window: int) -> np.ndarray:
    """The end step (steps seen) of each window of :func:`window_rates`.

    >>> window_ends(8, 4).tolist()
    [4, 8]
    """
    if n == 0:
        return np.zeros(0, np.int64)
    if n < window:
        return np.array([n], np.int64)
    return (np.arange(n // window, dtype=np.int64) + 1) * window


def first_step_at(rates: np.ndarray, ends: np.ndarray, level: float = 0.7) -> int | None:
    """End step of the first window whose rate reaches ``level``; None if none does.

    >>> import numpy as np
    >>> first_step_at(np.array([0.5, 0.75]), np.array([100, 200]))
    200
    """
    hit = np.flatnonzero(np.asarray(rates) >= level - 1e-12)
    return int(ends[hit[0]]) if hit.size else None


def confusion(prediction: np.ndarray, collision: np.ndarray) -> dict[str, int]:
    """Counts of (truth, prediction) with truth in {collision, free}, prediction in {collision, free, none}.

    >>> import numpy as np
    >>> c = confusion(np.array([1, 0, -1, 0]), np.array([True, True, False, False]))
    >>> c["collision/collision"], c["collision/free"], c["free/none"]
    (1, 1, 1)
    """
    p = np.asarray(prediction)
    c = np.asarray(collision, dtype=bool)
    out = {}
    for tname, tmask in (("collision", c), ("free", ~c)):
        for pname, pval in (("collision", 1), ("free", 0), ("none", NO_PREDICTION)):
            out[f"{tname}/{pname}"] = int(np.count_nonzero(tmask & (p == pval)))
    return out


__all__ = ["NO_PREDICTION", "confusion", "correct", "first_step_at", "window_ends", "window_rates"]
