"""``per-action-robust``: ``per-action-thresholds`` with another rule for an action whose
d_rev has no second mode: a robust cut of that action's own undo noise (median + 3 · 1.4826
· MAD, never below the global ε_rev) instead of the global ε_rev
(:mod:`revtool.reversibility.per_action`, ``unimodal="robust"``).

Why: on l-arena-v1 the 3 % rotation noise spreads the rotations' undo distances into one
wide mode, and the global ε_rev inside it made 41-58 % of the free rotations false alarms
(benchmarks/compare_methods.py --noise-ablation). Everything else is ``per-action-thresholds``'s (which keeps
its own rule): self-supervised, value and score ``v_rev``, thresholds ``auto``,
evaluation-only, pre-loaded from a model file or ``context.train``.
"""

from __future__ import annotations

from revtool.evaluation.methods.per_action_thresholds import run as run_per_action
from revtool.evaluation.registry import Method, MethodContext, MethodOutput, register
from revtool.steptable import StepTable


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    return run_per_action(table, context, unimodal="robust")


METHOD = register(Method("per-action-robust", "reversibility (per-action thresholds, robust noise cut)", "goldenrod",
                         uses_labels=False, run=run, default=False))
