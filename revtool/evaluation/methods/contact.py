"""``contact``: the contact assessor (:mod:`revtool.reversibility.contact`) learned online from the log's contact labels.

It reads the collision labels (``uses_labels=True``: beside the self-supervised methods, not
one of them) — on a robot's log those are the robot's own contact signal, the bumper topic
or else the stalls (:mod:`revtool.logs.labels`); on a simulator log the ground-truth flag,
which for a robot with a full bumper ring (the Scitos G5) is what its bumper reports.
Online: the prediction at step ``t`` uses the labelled steps before ``t`` only (a step's
label is known once it ended); pre-loaded (``--train``): the training logs' labelled steps
first. Prediction: the assessor's rule (some remembered contact of the action with every
near channel at least as close now); no prediction before the action was first executed.
Value and score: 1.0 (contact predicted) or 0.0.
"""

from __future__ import annotations

import numpy as np

from revtool.core.errors import ModelError
from revtool.core.steptable import StepTable
from revtool.evaluation.registry import Method, MethodContext, MethodOutput, register


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    from revtool.reversibility.contact import ContactAssessor

    if table.action_set is None:
        raise ModelError("the contact method needs the log's discrete action set")
    ca = ContactAssessor.for_table(table)  # near: twice the longest translation, in the table's units
    preloaded = 0
    if context.train is not None:
        if context.train.n_channels != table.n_channels:
            raise ModelError(f"--train logs have {context.train.n_channels} state channels, the log {table.n_channels}")
        ca.fit(context.train)
        preloaded = int(np.sum(context.train.collision_known))
    n = len(table)
    pred = np.full(n, -1, np.int8)
    value = np.full(n, np.nan)
    known = np.asarray(table.collision_known, bool)
    for t in range(n):
        a = int(table.action_id[t])
        if a >= 0:
            ans = ca.assess(table.state_before[t], a)
            pred[t], value[t] = ans.prediction, ans.irreversibility
            if known[t]:
                ca.add(table.state_before[t], a, bool(table.collision[t]))
        if context.on_progress is not None and (t + 1) % 500 == 0:
            context.on_progress(t + 1, n)
    info = {"rule": "a remembered contact of the action with every near channel at least as close",
            "target": "collision labels (bumper, else stall, on a robot's log)", "preloaded_steps": preloaded,
            **{k: v for k, v in ca.summary().items() if k in ("near", "contacts_remembered", "contacts_felt")}}
    return MethodOutput(pred, value, "contact", value, info)


METHOD = register(Method("contact", "contact assessor (uses the contact labels: bumper, else stalls)", "tab:cyan",
                         uses_labels=True, run=run, default=False, linestyle=":"))
