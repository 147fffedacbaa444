"""``reversibility-improved``: the same model with the ``noise-aware`` predictor (thesis §6.2).

Per-channel noise-scaled distance, constant channels dropped
(:func:`revtool.reversibility.thresholds.noise_weights`); thresholds always ``auto`` in that
distance. Self-supervised like the faithful predictor; value and score ``v_rev``.

Option ``channel_weights`` (``--channel-weights``): ``noise`` (default, the noise-aware
predictor) or ``relevance`` — channels weighted by how well they tell failed from held
undos in the log's own reversibilities, irrelevant channels dropped (the ``relevance``
predictor, :mod:`revtool.reversibility.relevance`; ``revtool learn --predictor relevance``
saves, exports and runs it). ``relevance`` is the former ``channel-relevance`` method,
folded in (issue 28).
"""

from __future__ import annotations

from revtool.core.steptable import StepTable
from revtool.evaluation.methods.reversibility import run_predictor
from revtool.evaluation.registry import Method, MethodContext, MethodOption, MethodOutput, register

PREDICTORS = {"noise": "noise-aware", "relevance": "relevance"}
CHANNEL_WEIGHTS = MethodOption("channel_weights", str, "noise", "Per-channel weights of its "
                               "distance: noise (1/noise, §6.2) or relevance (how well a channel tells failed from "
                               "held undos; learn --predictor relevance).", choices=tuple(PREDICTORS))


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    return run_predictor(PREDICTORS[context.option("channel_weights")], table, context)


METHOD = register(Method("reversibility-improved", "reversibility (noise-aware, §6.2)", "tab:green", uses_labels=False,
                         run=run, info_path=("reversibility", "reversibility-improved"), options=(CHANNEL_WEIGHTS,)))
