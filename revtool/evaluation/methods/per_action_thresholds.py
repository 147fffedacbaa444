"""``per-action-thresholds``: the faithful model with ε_rev and ε_orig chosen per action
from that action's own reversibilities (:mod:`revtool.reversibility.per_action`).

Self-supervised (no collision label read); value and score ``v_rev``; thresholds always
``auto`` (given ``--eps-*`` are global numbers and are not used here). Evaluation-only:
the model file and the numpy runtime hold one ε_rev and one ε_orig (docs/evaluate.md).
Pre-loaded: a model file (``priors["reversibility"]``) or one fitted from ``context.train``.

Option ``unimodal`` (``--unimodal``): the ε_rev of an action whose own d_rev has no second
mode — ``global`` (default: the global ε_rev) or ``robust`` (a robust cut of that action's
own undo noise, median + 3 · 1.4826 · MAD, never below the global ε_rev;
:mod:`revtool.reversibility.per_action`). ``robust`` is the former ``per-action-robust``
method, folded in (issue 28): why it exists — on l-arena-v1 the 3 % rotation noise spreads
the rotations' undo distances into one wide mode and the global ε_rev inside it made 41-58 %
of the free rotations false alarms (benchmarks/compare_methods.py --noise-ablation).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from revtool.core.steptable import StepTable
from revtool.evaluation.registry import Method, MethodContext, MethodOption, MethodOutput, register

UNIMODAL = MethodOption("unimodal", str, "global", "The eps_rev of an action whose d_rev has "
                        "one mode: global (the global eps_rev) or robust (median + 3 robust sd of its own undo noise, "
                        "never below the global one).", choices=("global", "robust"))


def run(table: StepTable, context: MethodContext, unimodal: str | None = None) -> MethodOutput:
    """This method's pass (``unimodal``: the one-mode rule; default the ``--unimodal`` option)."""
    unimodal = unimodal or context.option("unimodal")
    from revtool.reversibility import ReversibilityModel
    from revtool.reversibility.online import online_assess_per_action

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
    info["unimodal"] = unimodal
    v = np.asarray(res.v_rev, np.float64)
    exact = None if params.exact else res.n_selected_exact
    return MethodOutput(np.asarray(res.prediction, np.int8), v, "v_rev", v, info, value_exact=exact)


METHOD = register(Method("per-action-thresholds", "reversibility (per-action thresholds)", "tab:brown",
                         uses_labels=False, run=run, default=False, options=(UNIMODAL,)))
