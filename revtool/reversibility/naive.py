"""The plain per-step brute-force reference of Fig. 4.3 — small and obviously correct.

For every query (state ``s``, action ``a``, time ``t``): take the reversibilities with
``a_fwd = a`` available at ``t``, compute ``d_orig(s_init, s)`` for each, keep those with
``d_orig < ε_orig``, sort ascending (ties: memory order), weight the i-th by ``1/i^p``
(p = 3 in the thesis), ``v_rev`` = weighted mean of their ``d_rev(s_init, s_final)``;
predict 1 (irreversible) when ``v_rev > ε_rev``, 0 otherwise, -1 when nothing is selected.

O(M) per query, O(N·M) per log. :mod:`revtool.reversibility.online` gives the same
decisions fast; the tests and ``benchmarks/bench_learn.py`` compare the two.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from revtool.core.assess_core import decide, rank_weights, select_vrev, weighted_vrev
from revtool.core.distances import Distance
from revtool.reversibility.memory import AssessmentMemory


def assess_one(memory: AssessmentMemory, state: np.ndarray, action: int, t: int, dist: Distance, eps_orig: float,
               power: float = 3.0) -> tuple[float, int]:
    """``(v_rev, n_selected)`` for one query (:func:`revtool.core.assess_core.select_vrev`); NaN when nothing is selected."""
    return select_vrev(memory.s_init, memory.a_fwd, memory.d_rev, dist, state, action, eps_orig, power,
                       available_from=memory.available_from, t=t)


def naive_assess(memory: AssessmentMemory, states: np.ndarray, actions: np.ndarray, times: np.ndarray, dist: Distance,
                 eps_orig: float, eps_rev: float, power: float = 3.0,
                 on_progress: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(v_rev, prediction, n_selected)`` for every query, one at a time."""
    n = len(actions)
    v = np.full(n, np.nan)
    nsel = np.zeros(n, dtype=np.int64)
    for j in range(n):
        if actions[j] >= 0:
            v[j], nsel[j] = assess_one(memory, states[j], int(actions[j]), int(times[j]), dist, eps_orig, power)
        if on_progress is not None and (j % 1000 == 0 or j == n - 1):
            on_progress(j + 1, n)
    return v, decide(v, eps_rev), nsel


__all__ = ["assess_one", "decide", "naive_assess", "rank_weights", "weighted_vrev"]
