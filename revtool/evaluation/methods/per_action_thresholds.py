"""``per-action-thresholds``: the faithful model with ε_rev and ε_orig chosen per action
from that action's own reversibilities (:mod:`revtool.reversibility.per_action`).

Self-supervised (no collision label read); value and score ``v_rev``; thresholds always
``auto`` (given ``--eps-*`` are global numbers and are not used here). Evaluation-only:
the model file and the numpy runtime hold one ε_rev and one ε_orig (docs/evaluate.md).
Pre-loaded: a model file (``priors["reversibility"]``) or one fitted from ``context.train``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from revtool.evaluation.registry import Method, MethodContext, MethodOutput, register
from revtool.steptable import StepTable


def run(table: StepTable, context: MethodContext, unimodal: str = "global") -> MethodOutput:
    """This method's pass (``unimodal="robust"``: ``per-action-robust``, its one-mode rule)."""
    from revtool.reversibility import ReversibilityModel
    from revtool.reversibility.per_action import online_assess_per_action

    params = context.reversibility_params()
    info: dict[str, Any] = {}
    if params.eps_orig != "auto" or params.eps_rev != "auto":
        info["note"] = "given ε are global; this method derives its thresholds per action (auto)"
    prior = context.priors.get("reversibility")
    if context.train is not None:
        prior = ReversibilityModel.fit(context.train, params, reverse_ids=context.reverse_ids)
    res = online_assess_per_action(table, params, prior=prior, reverse_ids=context.reverse_ids,
                                   on_progress=context.on_progress, unimodal=unimodal)
    info["thresholds"] = res.thresholds
    v = np.asarray(res.v_rev, np.float64)
    exact = None if params.exact else res.n_selected_exact
    return MethodOutput(np.asarray(res.prediction, np.int8), v, "v_rev", v, info, value_exact=exact)


METHOD = register(Method("per-action-thresholds", "reversibility (per-action thresholds)", "tab:brown",
                         uses_labels=False, run=run, default=False))
