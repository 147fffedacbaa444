"""The online pass: at every step predict from the reversibilities completed before it.

``online_assess(table, params, prior=None, reverse_ids=None)`` runs Fig. 4.3 over a log in
one pass (the availability rule is in :mod:`.memory`: rows (k, k+1) are usable from row
k+3; a prior model's reversibilities from row 0, before the log's in memory order).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from revtool.core.errors import ModelError
from revtool.core.steptable import StepTable
from revtool.reversibility import memory as mem
from revtool.reversibility.engine import run_engine
from revtool.reversibility.memory import AssessmentMemory
from revtool.reversibility.params import PER_ACTION_PREDICTORS, Resolved, ReversibilityParams, resolve
from revtool.reversibility.per_action import assess_per_action, with_per_action
from revtool.reversibility.prepare import Prepared, check_prior_scale, prepare, resolve_prepared

if TYPE_CHECKING:
    from revtool.reversibility.model import ReversibilityModel


@dataclass(frozen=True, eq=False)
class OnlineResult:
    """Per-step output of the online pass (arrays of length N = steps of the table)."""

    v_rev: np.ndarray  # (N,) float64, NaN = no prediction
    prediction: np.ndarray  # (N,) int8: -1 no prediction, 0 reversible, 1 irreversible (collision)
    n_selected: np.ndarray  # (N,) int64 reversibilities with d_orig < eps_orig
    n_selected_exact: np.ndarray | None = None  # (N,) bool: n_selected exact there, else a lower bound
    eps_orig: float = float("nan")
    eps_rev: float = float("nan")
    thresholds: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def reward(self) -> np.ndarray:
        """Intrinsic reward r = ε_rev − v_rev (NaN where no prediction)."""
        return np.asarray(self.eps_rev - self.v_rev)


def _prior_memory(prior: ReversibilityModel, names: tuple[str, ...], n_channels: int, scale: float) -> mem.Reversibilities:
    if prior.n_channels != n_channels:
        raise ModelError(f"prior model has {prior.n_channels} state channels, the log has {n_channels}")
    mapping = np.array([names.index(n) if n in names else -1 for n in prior.action_set.names], dtype=np.int64)
    check_prior_scale(prior.scale, scale)
    r = prior.rev
    keep = mapping[r.a_fwd] >= 0
    r = r.select(np.flatnonzero(keep))
    return mem.Reversibilities(
        r.s_init, r.s_interim, r.s_final, mapping[r.a_fwd], mapping[r.a_rev],
        np.full(len(r), -1, dtype=np.int64), np.zeros(len(r), dtype=np.int64),
    )


def online_reversibilities(table: StepTable, params: ReversibilityParams, prior: ReversibilityModel | None = None,
                           reverse_ids: np.ndarray | None = None, *, prepared: Prepared | None = None,
                           ) -> tuple[Prepared, mem.Reversibilities, mem.Reversibilities]:
    """``(prepared log, reversibilities the auto thresholds come from, memory of the online
    pass)``: without ``prior`` both are the log's; with one, the thresholds come from the
    prior's reversibilities and the memory holds the prior's (available from row 0) before
    the log's. ``prepared``: the log already prepared (``ReversibilityModel.fit``'s, of the
    same table and reverse ids), so its reversibilities are not extracted twice."""
    prep = prepared if prepared is not None else prepare(table, params, reverse_ids, require_reversal=prior is None)
    if prior is None:
        return prep, prep.rev, prep.rev
    prior_rev = _prior_memory(prior, prep.action_set.names, table.n_channels, prep.scale)
    if len(prior_rev) == 0:
        raise ModelError("prior model has no reversibility for the log's actions")
    return prep, prior_rev, mem.concat(prior_rev, prep.rev)


def online_assess(table: StepTable, params: ReversibilityParams | None = None, *,
                  prior: ReversibilityModel | None = None, reverse_ids: np.ndarray | None = None,
                  on_progress: Callable[[int, int], None] | None = None,
                  resolved: Resolved | None = None, prepared: Prepared | None = None) -> OnlineResult:
    """Predict at every step of ``table`` from reversibilities completed before it.

    With ``prior`` (a model learned from other logs: pre-loaded experience), its
    reversibilities are in memory from the first step and ``auto`` thresholds are derived
    from the prior's reversibilities (not from this log). ``resolved`` (e.g.
    ``ReversibilityModel.fit(table, params).resolved``) skips re-deriving the distance and
    thresholds; it must come from the same table and params (or the prior); ``prepared``
    (``ReversibilityModel.fit(...).prepared``) skips preparing the log again. A per-action
    predictor (``params.predictor`` in :data:`.params.PER_ACTION_PREDICTORS`) runs
    :func:`online_assess_per_action`.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> res = online_assess(table, ReversibilityParams())
    >>> res.prediction[:12].tolist()  # -1 until a reversibility of that action is known
    [-1, -1, -1, -1, -1, -1, 0, -1, -1, 0, -1, 0]
    >>> round(res.eps_rev, 3), int((res.prediction == 1).sum())
    (4.416, 36)
    """
    params = params or ReversibilityParams()
    if params.predictor in PER_ACTION_PREDICTORS:
        return online_assess_per_action(table, params, prior=prior, reverse_ids=reverse_ids, on_progress=on_progress,
                                        unimodal=PER_ACTION_PREDICTORS[params.predictor], resolved=resolved,
                                        prepared=prepared)
    prep, threshold_rev, rev = online_reversibilities(table, params, prior, reverse_ids, prepared=prepared)
    if resolved is None:
        resolved = resolve_prepared(prep, params, threshold_rev,
                                    source="the pre-loaded model" if prior is not None else None)
    d_rev = rev.reversal_distances(resolved.dist)
    memory = AssessmentMemory(rev.s_init, rev.a_fwd, d_rev, rev.available_from)
    times = np.arange(len(table), dtype=np.int64)
    v, pred, nsel, nx, stats = run_engine(memory, prep.before, table.action_id, times, resolved, params,
                                      exact=params.exact, on_progress=on_progress)
    stats = {**stats, "reversibilities": len(rev), "prior_reversibilities": int(len(rev) - len(prep.rev))}
    return OnlineResult(v, pred, nsel, nx, resolved.eps_orig, resolved.eps_rev, resolved.thresholds, stats)


def online_assess_per_action(table: StepTable, params: ReversibilityParams | None = None, *,
                             prior: ReversibilityModel | None = None, reverse_ids: np.ndarray | None = None,
                             on_progress: Callable[[int, int], None] | None = None,
                             unimodal: str = "global", resolved: Resolved | None = None,
                             prepared: Prepared | None = None) -> OnlineResult:
    """:func:`online_assess` with per-action thresholds (:mod:`.per_action`; ``unimodal``
    as in :func:`.per_action.per_action_resolved`); the result's ``thresholds`` has the global ones and
    ``per_action`` (by action name). ``resolved``/``prepared``: a per-action model's
    (``ReversibilityModel.fit`` of the same table and params) instead of deriving them again.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(600, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> res = online_assess_per_action(table)
    >>> {a: round(t["eps_rev"]["value"], 2) for a, t in res.thresholds["per_action"].items()}
    {'F': 4.92, 'B': 5.65, 'L': 5.65, 'R': 5.65}
    """
    params = replace(params or ReversibilityParams(), eps_orig="auto", eps_rev="auto")
    prep, threshold_rev, rev = online_reversibilities(table, params, prior, reverse_ids, prepared=prepared)
    names = prep.action_set.names
    if resolved is None or resolved.eps_rev_per_action is None:
        resolved = with_per_action(threshold_rev, resolve(params, threshold_rev), names, unimodal)
    overall = resolved
    d_rev = rev.reversal_distances(overall.dist)
    memory = AssessmentMemory(rev.s_init, rev.a_fwd, d_rev, rev.available_from)
    times = np.arange(len(table), dtype=np.int64)
    v, pred, nsel, nx = assess_per_action(memory, prep.before, np.asarray(table.action_id, np.int64), times, overall,
                                          params, exact=params.exact, on_progress=on_progress)
    thresholds = overall.thresholds
    return OnlineResult(v, pred, nsel, nx, overall.eps_orig, overall.eps_rev, thresholds,
                        {"reversibilities": len(rev), "prior_reversibilities": int(len(rev) - len(prep.rev))})


__all__ = ["OnlineResult", "online_assess", "online_assess_per_action", "online_reversibilities", "run_engine"]
