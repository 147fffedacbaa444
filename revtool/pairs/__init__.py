"""Reverse-action pair identification (docs/design.md, 'Reverse-action pairs'; thesis §4.1.2, App. C).

Which action undoes which, found from a log alone:

1. **Single actions** (Fig. 4.7): ``d_rev(s_after, s_before)`` against the action's non-zero
   component, translations and rotations apart.
2. **Consecutive pairs** ``p, q`` (steps ``i, i+1`` of one episode) in the sets TT, RR and
   RT-TR (Figs. 4.8-4.10): ``d_rev(s_final, s_init)`` against
   ``d_act(0, p + q) = |p_trans + q_trans| + |p_rot + q_rot|``.
3. **Thresholds** chosen automatically per set (the thesis picked ε_revT = 10, ε_revR = 100
   by eye): the *robust noise floor* of ``d_rev`` at ``p + q = 0``. Take the near-zero bin
   B: the ``floor_fraction`` (5 %, at least 20, at most 2000) pairs of the set with the
   smallest d_act(0, p + q); fit a Theil-Sen line ``d_rev = floor + slope · d_act`` to B, so
   the floor is d_rev extrapolated to an exact reversal (sensing and actuation noise) and
   the residual motion inside B does not inflate it; then

       ε = floor + k · 1.4826 · MAD(residuals of B),   k = 3.

   A pair is *identified* when its ``d_rev`` is below ε. Multiplying the readings by c
   multiplies floor, residuals and ε by exactly c; a change of action units rescales only
   the slope, so ε does not depend on them either.
4. **Rule inference**: Spearman ρ of ``d_rev`` on ``d_act(0, p + q)`` with a Fisher-z
   confidence interval (standard error sqrt(1.06 / (n - 3)), Fieller et al. 1957); for the
   identified pairs, the least-squares line ``q = slope · p + intercept`` of the non-zero
   components with R². A rule is stated only when the dependence is strong (lower CI bound
   of ρ >= ``rho_strong`` = 0.5), at least ``min_identified`` = 10 pairs are identified and
   the line fits (R² >= ``r2_min`` = 0.8); otherwise "no rule", with the reason.

Discrete action sets (e.g. a ``random``-pattern Khepera log): for every action p, each
candidate q is scored by ``median d_rev(s_final, s_init)`` over the pairs (p, q) divided by
the noise floor of p, ``median d_rev(s_after, s_before)`` over p's single steps (the fraction
of p's change that is still there after q). The reverse of p is the q of lowest score,
accepted when it has at least ``min_count`` = 5 pairs, a score below ``max_residual`` = 1,
and its d_rev sample is lower both than p's own single-step changes and than the runner-up
candidate's d_rev (one-sided Mann-Whitney tests, p < ``alpha`` = 0.01). No absolute cut on
the score: in a cramped box (Khepera, ~40 % collisions) many reversals fail and the best
score is 0.2-0.7, yet the reverse stands out clearly against the other candidates.

Everything is vectorized over steps (distances computed in chunks of rows by
:mod:`revtool.core.distances`, the model's d_rev); states with +inf ("no return", REP 117) are
read as the table's largest finite reading, NaN channels are left out of a distance and
counted.

Modules, one per concept: :mod:`~revtool.pairs.params` (names, :class:`PairParams`),
:mod:`~revtool.pairs.steps` (step kinds, consecutive pairs, d_rev),
:mod:`~revtool.pairs.statistics` (threshold, ρ, line fit), :mod:`~revtool.pairs.continuous`,
:mod:`~revtool.pairs.discrete`, :mod:`~revtool.pairs.identify` (:func:`identify_pairs`),
:mod:`~revtool.pairs.results` (the result records), :mod:`~revtool.pairs.output`
(``pairs.csv``, ``summary.json``, ``reverse_pairs.json``), :mod:`~revtool.pairs.plots`
(Figs. 4.7-4.10) and :mod:`~revtool.pairs.auto_actions` (a robot log's automatic action set
and its reverse pairs, derived after reading: :func:`read_with_actions`). Names are imported on first use, so reading :data:`DISTANCES` or
:class:`PairParams` does not load scipy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from revtool.pairs.auto_actions import read_with_actions, with_auto_actions
    from revtool.pairs.continuous import analyse_continuous
    from revtool.pairs.discrete import analyse_discrete
    from revtool.pairs.identify import identify_pairs
    from revtool.pairs.output import identify_pairs_to_folder, write_outputs
    from revtool.pairs.params import DISTANCES, MODES, PAPER_EPS_R, PAPER_EPS_T, SETS, PairParams
    from revtool.pairs.results import PairsResult, PairTable, SetResult, SingleResult
    from revtool.pairs.statistics import Dependence, LineFit, Threshold, fit_line, noise_floor_threshold, spearman_ci
    from revtool.pairs.steps import consecutive_pairs, pair_sets, state_distance, step_kinds

_WHERE = {
    "DISTANCES": "params",
    "MODES": "params",
    "PAPER_EPS_R": "params",
    "PAPER_EPS_T": "params",
    "SETS": "params",
    "PairParams": "params",
    "consecutive_pairs": "steps",
    "pair_sets": "steps",
    "state_distance": "steps",
    "step_kinds": "steps",
    "Dependence": "statistics",
    "LineFit": "statistics",
    "Threshold": "statistics",
    "fit_line": "statistics",
    "noise_floor_threshold": "statistics",
    "spearman_ci": "statistics",
    "PairTable": "results",
    "PairsResult": "results",
    "SetResult": "results",
    "SingleResult": "results",
    "analyse_continuous": "continuous",
    "analyse_discrete": "discrete",
    "identify_pairs": "identify",
    "identify_pairs_to_folder": "output",
    "write_outputs": "output",
    "read_with_actions": "auto_actions",
    "with_auto_actions": "auto_actions",
}


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use (PEP 562)."""
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'revtool.pairs' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"revtool.pairs.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])


__all__ = [
    "DISTANCES",
    "MODES",
    "PAPER_EPS_R",
    "PAPER_EPS_T",
    "SETS",
    "Dependence",
    "LineFit",
    "PairParams",
    "PairTable",
    "PairsResult",
    "SetResult",
    "SingleResult",
    "Threshold",
    "analyse_continuous",
    "analyse_discrete",
    "consecutive_pairs",
    "fit_line",
    "identify_pairs",
    "identify_pairs_to_folder",
    "noise_floor_threshold",
    "pair_sets",
    "read_with_actions",
    "spearman_ci",
    "state_distance",
    "step_kinds",
    "with_auto_actions",
    "write_outputs",
]
