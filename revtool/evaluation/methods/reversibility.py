"""``reversibility``: the world-model-free model with the thesis' faithful predictor (Fig. 4.3).

It never sees the collision flag: its predictions come from the log's own reversals. Value
and score: ``v_rev`` (NaN = no prediction). Pre-loaded experience: a model file
(``priors["reversibility"]``) or a model fitted here from ``context.train``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from revtool.core.steptable import StepTable
from revtool.evaluation.registry import Method, MethodContext, MethodOutput, register


def run_predictor(predictor: str, table: StepTable, context: MethodContext) -> MethodOutput:
    """One online pass of the reversibility model with ``predictor`` (faithful or noise-aware)."""
    from revtool import reversibility

    params = replace(context.reversibility_params(), predictor=predictor)
    info: dict[str, Any] = {}
    if predictor != "faithful" and (params.eps_orig != "auto" or params.eps_rev != "auto"):
        # The noise-aware distance is in noise units: thresholds given for the faithful
        # predictor's distance mean nothing there, so this predictor derives its own.
        params = replace(params, eps_orig="auto", eps_rev="auto")
        info["note"] = "given ε apply to the faithful predictor; this one derives its thresholds (auto)"
    prior = context.priors.get("reversibility")
    if context.train is not None:  # App. B test 3: pre-loaded with the training logs' reversibilities
        prior = reversibility.ReversibilityModel.fit(context.train, params, reverse_ids=context.reverse_ids)
    res = reversibility.online_assess(table, params, prior=prior, reverse_ids=context.reverse_ids,
                                      on_progress=context.on_progress)
    for key in ("eps_orig", "eps_rev", "thresholds"):
        val = getattr(res, key, None)
        if val is not None:
            info[key] = val
    v = np.asarray(res.v_rev, np.float64)
    # v_rev is exact where the selection was complete, else within the certified bound (params.exact: everywhere exact)
    exact = None if params.exact or res.n_selected_exact is None else res.n_selected_exact
    return MethodOutput(np.asarray(res.prediction, np.int8), v, "v_rev", v, info, value_exact=exact)


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    return run_predictor("faithful", table, context)


METHOD = register(Method("reversibility", "reversibility (faithful, Fig. 4.3)", "tab:blue", uses_labels=False, run=run,
                         info_path=("reversibility", "reversibility")))
