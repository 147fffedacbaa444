"""``reversibility-classifier``: a classifier of irreversibility learned from the log's own
reversals (self-supervised; docs/evaluate.md, issue 14).

Labels come from the reversibilities only, never from the collision flag: a reversibility
``(s_init, a_fwd, …, s_final)`` is *irreversible* when its ``d_rev > ε_rev`` (the faithful
model's distance and threshold: ``auto`` or ``--eps-rev``). A scikit-learn classifier over
``(s_init, one-hot a_fwd)`` — gradient boosting with Platt-calibrated probabilities
(:func:`revtool.evaluation.prequential.calibrated`) — then answers for *every* state,
also where no reversibility is within ε_orig (the model-free model has no prediction
there).

Online (prequential): a reversibility is a training sample from the row the online model
could use it (``available_from``, :mod:`revtool.reversibility.memory`); the classifier is
refitted on the schedule of :func:`~revtool.evaluation.prequential.refit_every` (every 500
steps, at most 20 fits). Pre-loaded (``--train`` or ``--model``): the prior's
reversibilities are samples from step 0 and the thresholds come from them. Prediction:
P(irreversible) > 0.5; value and score: that probability. Evaluation-only: the numpy
runtime has no classifier (it would need scikit-learn or a tree exporter).
"""

from __future__ import annotations

import numpy as np

from revtool.core.steptable import StepTable
from revtool.evaluation import prequential as pq
from revtool.evaluation.registry import Method, MethodContext, MethodOutput, register


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    from revtool.reversibility import ReversibilityModel
    from revtool.reversibility.online import online_reversibilities
    from revtool.reversibility.prepare import resolve_prepared

    params = context.reversibility_params()
    prior = context.priors.get("reversibility")
    if context.train is not None:
        prior = ReversibilityModel.fit(context.train, params, reverse_ids=context.reverse_ids)
    prep, threshold_rev, rev = online_reversibilities(table, params, prior, context.reverse_ids)
    resolved = resolve_prepared(prep, params, threshold_rev)
    d_rev = resolved.dist.rowwise(rev.s_final, rev.s_init)
    y = (d_rev > resolved.eps_rev).astype(np.int64)
    n_actions = len(prep.action_set.actions)
    x_train = pq.features(rev.s_init, rev.a_fwd, n_actions)
    x = pq.features(prep.before, table.action_id, n_actions)
    block = pq.refit_every(len(table))
    proba, fits = pq.prequential_proba(x_train, y, rev.available_from, x, block, pq.calibrated, context.seed,
                                       context.on_progress)
    info = {"classifier": "HistGradientBoostingClassifier, Platt-calibrated (3 folds), over (state, one-hot action)",
            "target": "d_rev > eps_rev of the log's reversals", "eps_rev": resolved.eps_rev,
            "samples": len(y), "irreversible_samples": int(y.sum()), "prior_samples": len(threshold_rev) if prior else 0,
            "refit_every": block, "fits": fits}
    return MethodOutput(pq.prediction_of(proba, table.action_id), proba, "p_irreversible", proba, info)


METHOD = register(Method("reversibility-classifier", "reversibility classifier (learned from the log's reversals)",
                         "tab:olive", uses_labels=False, run=run, default=False))
