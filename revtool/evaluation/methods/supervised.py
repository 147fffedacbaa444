"""``supervised``: the ceiling — a classifier trained on the collision labels themselves.

Not a competitor: it reads the ``collision`` column (``uses_labels=True``, labelled so in
every table), and shows how much of the collisions a learner over the same inputs can
predict at all. scikit-learn's HistGradientBoostingClassifier over ``(state before the
step, one-hot action)``; target: the step's collision flag (only steps whose ground truth
is known).

Online (prequential, :mod:`revtool.evaluation.prequential`): step ``i``'s label becomes
available after the step (from step ``i + 1``); the classifier is refitted every
:func:`~revtool.evaluation.prequential.refit_every` steps (500, at most 20 fits per log)
on the labels available at the block's start, so the prediction at step ``t`` is trained
only on steps before ``t``. Pre-loaded (``--train``): the training logs' labelled steps
are available from step 0 and the online refits add the evaluated log's steps to them.
Prediction: probability of a collision > 0.5; value and score: that probability (NaN
before both classes were seen: no prediction).
"""

from __future__ import annotations

import numpy as np

from revtool.core.errors import ModelError
from revtool.core.steptable import StepTable
from revtool.evaluation import prequential as pq
from revtool.evaluation.registry import Method, MethodContext, MethodOutput, register


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    n_actions = len(table.action_set.actions) if table.action_set else 0
    x = pq.features(table.state_before, table.action_id, n_actions)
    known = np.asarray(table.collision_known, bool)
    x_train, y_train, avail = x[known], table.collision[known].astype(np.int64), np.flatnonzero(known) + 1
    preloaded = 0
    if context.train is not None:
        train = context.train
        if train.n_channels != table.n_channels:
            raise ModelError(f"--train logs have {train.n_channels} state channels, the log {table.n_channels}")
        tk = np.asarray(train.collision_known, bool)
        xt = pq.features(train.state_before[tk], train.action_id[tk], n_actions)
        preloaded = len(xt)
        x_train = np.concatenate([xt, x_train])
        y_train = np.concatenate([train.collision[tk].astype(np.int64), y_train])
        avail = np.concatenate([np.zeros(len(xt), np.int64), avail])
    block = pq.refit_every(len(table))
    proba, fits = pq.prequential_proba(x_train, y_train, avail, x, block, lambda seed, y: pq.gradient_boosting(seed),
                                       context.seed, context.on_progress)
    pred = pq.prediction_of(proba, table.action_id)
    info = {"classifier": "HistGradientBoostingClassifier over (state, one-hot action)", "target": "collision labels",
            "refit_every": block, "fits": fits, "preloaded_steps": preloaded}
    return MethodOutput(pred, proba, "p_collision", proba, info)


METHOD = register(Method("supervised", "supervised ceiling (uses the collision labels)", "tab:purple",
                         uses_labels=True, run=run, default=False, linestyle=":"))
