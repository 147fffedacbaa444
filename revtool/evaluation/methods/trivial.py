"""``trivial``: the reference "always predict no collision" (prediction 0 at every step).

Its success rate is the fraction of steps without a collision — what a predictor must beat
to be worth anything; its score is a constant (AUROC 0.5). It reads nothing, not even the
labels, so it also runs on logs without ground truth.
"""

from __future__ import annotations

import numpy as np

from revtool.core.steptable import StepTable
from revtool.evaluation.registry import Method, MethodContext, MethodOutput, register


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    n = len(table)
    return MethodOutput(np.zeros(n, np.int8), np.zeros(n), "score", np.zeros(n))


METHOD = register(Method("trivial", "trivial reference: always 'no collision'", "0.35", uses_labels=False, run=run,
                         linestyle="--", reference=True))
