"""The online comparison: every registered method over one step table, scored on the
collision ground truth (docs/design.md, 'Evaluation'; thesis §4.1.1, App. B §3.6 and §4, App. A §IV).

One online pass per method: at every step the method predicts first (from what it learned
on the steps before, plus any pre-loaded experience), then learns from the step. Scoring
is :mod:`revtool.evaluation.scoring`; ``final_window_rate`` is the last window's rate,
``mean_rate`` the fraction of all steps predicted correctly, and ``first_step_at_70`` the
end step (number of steps seen) of the first window at >= 70 %. Beside them every method
gets the safety metrics of :mod:`revtool.evaluation.metrics` (recall, precision,
specificity, balanced accuracy, MCC, AUROC, average precision, recall at 10 % false
alarms) over the steps whose ground truth is known, and the summary warns about every
method whose balanced accuracy does not beat the trivial reference's (0.5).

A method that fails on the log (a :class:`~revtool.core.errors.ModelError`) is reported under
``methods.<name>.error``; the others run. When every method fails, :func:`evaluate` raises.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from revtool.core.errors import EvaluationError, ModelError
from revtool.core.steptable import StepTable
from revtool.evaluation import metrics, registry
from revtool.evaluation.registry import MethodContext, MethodOutput
from revtool.evaluation.scoring import (
    NO_PREDICTION,
    confusion,
    correct,
    first_step_at,
    window_ends,
    window_rates,
)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The result of one online pass: ground truth, each method's output, scores."""

    window: int
    collision: np.ndarray
    action_id: np.ndarray
    action_names: tuple[str, ...]
    runs: Mapping[str, MethodOutput]  # the methods that ran, in the order asked for
    info: dict[str, Any] = field(default_factory=dict)  # top-level JSON keys (callers may add)
    failed: Mapping[str, str] = field(default_factory=dict)  # method -> its error message
    order: tuple[str, ...] = ()  # every method asked for (ran or failed)
    known: np.ndarray | None = None  # (N,) bool: ground truth known there (None: everywhere); metrics use only those

    @property
    def names(self) -> tuple[str, ...]:
        return self.order or tuple(self.runs)

    @property
    def steps(self) -> int:
        return len(self.collision)

    @property
    def ends(self) -> np.ndarray:
        return window_ends(self.steps, self.window)

    def artefact(self, kind: str) -> Any:
        """The artefact of kind ``kind`` a method left (``"qtable"``: ``--save-qtable``), else None."""
        return next((r.artefacts[kind] for r in self.runs.values() if kind in r.artefacts), None)

    @property
    def q_table(self) -> Any:
        """The Q table a method left as its ``qtable`` artefact (``--save-qtable``), else None."""
        return self.artefact("qtable")

    def hits(self, name: str) -> np.ndarray:
        return correct(self.runs[name].prediction, self.collision)

    def rates(self, name: str) -> np.ndarray:
        return window_rates(self.hits(name), self.window)

    def metrics(self, name: str) -> dict[str, Any]:
        """The safety metrics of one method (:func:`revtool.evaluation.metrics.metrics`)."""
        run = self.runs[name]
        return metrics.metrics(run.prediction, run.score, self.collision, self.known)

    def curves(self, name: str) -> dict[str, np.ndarray] | None:
        """ROC and precision–recall points of one method's score (None: one class only)."""
        return metrics.curves(self.runs[name].score, self.collision, self.known)

    def warnings(self) -> list[str]:
        """One line per method that does not beat the trivial reference on balanced accuracy."""
        out = []
        for name in self.runs:
            if registry.get(name).reference:  # the reference itself (trivial)
                continue
            ba = self.metrics(name)["balanced_accuracy"]
            if metrics.beats_reference(ba) is False:
                out.append(f"{name}: balanced accuracy {ba:.3f} does not beat the trivial reference "
                           f"'always no collision' ({metrics.REFERENCE_BALANCED_ACCURACY:.3f})")
        return out

    def method_summary(self, name: str) -> dict[str, Any]:
        method = registry.get(name)
        head = {"label": method.label, "uses_labels": method.uses_labels}
        if name in self.failed:
            return {**head, "error": self.failed[name]}
        run = self.runs[name]
        hits = self.hits(name)
        rates = window_rates(hits, self.window)
        no_pred = int(np.count_nonzero(run.prediction == NO_PREDICTION))
        per_action: dict[str, dict[str, Any]] = {}
        for aid in np.unique(self.action_id):
            mask = self.action_id == aid
            label = self.action_names[aid] if 0 <= aid < len(self.action_names) else "(continuous)"
            per_action[label] = {
                "steps": int(mask.sum()),
                "collisions": int(np.count_nonzero(self.collision[mask])),
                "rate": float(hits[mask].mean()),
                "no_prediction": int(np.count_nonzero(run.prediction[mask] == NO_PREDICTION)),
            }
        out = {
            **head,
            "final_window_rate": float(rates[-1]) if rates.size else None,
            "first_window_rate": float(rates[0]) if rates.size else None,
            "mean_rate": float(hits.mean()) if hits.size else None,
            "first_step_at_70": first_step_at(rates, self.ends, 0.7),
            "no_prediction": no_pred,
            "no_prediction_rate": no_pred / self.steps if self.steps else None,
            "confusion": confusion(run.prediction, self.collision),
            **{k: v for k, v in self.metrics(name).items() if k not in ("no_prediction", "no_prediction_rate")},
            "per_action": per_action,
            "window_rates": rates.tolist(),
        }
        if run.info and not method.info_path:
            out["info"] = dict(run.info)
        return out

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "steps": self.steps,
            "window": self.window,
            "collisions": int(np.count_nonzero(self.collision)),
            "collision_rate": float(self.collision.mean()) if self.steps else None,
            "window_ends": self.ends.tolist(),
            **self.info,
        }
        for name, run in self.runs.items():  # methods that keep their info at a top-level place
            path = registry.get(name).info_path
            if path and run.info:
                node = out
                for key in path[:-1]:
                    node = node.setdefault(key, {})
                node[path[-1]] = dict(run.info)
        out["methods"] = {name: self.method_summary(name) for name in self.names}
        warn = self.warnings()
        if warn:
            out["warnings"] = warn
        return out


def no_ground_truth(table: StepTable, source: str) -> EvaluationError:
    """The error for a log without (complete) collision ground truth.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> t = khepera_like(10, seed=1)
    >>> str(no_ground_truth(t.select(np.arange(0)), "k.mcap"))[:40]
    'k.mcap: no collision labels (0 of 0 step'
    """
    known = int(np.count_nonzero(table.collision_known))
    labels = table.meta.get("collision_labels")
    return EvaluationError(
        f"{source}: no collision labels ({known} of {len(table)} steps known"
        + (f"; derived labels: {labels}" if labels else ", e.g. a real bag")
        + "); scoring and the Q-learning baseline need them — for predictions only, use --model MODEL --predictions FILE"
    )


def _ground_truth(table: StepTable, source: str) -> None:
    if len(table) == 0:
        raise EvaluationError(f"{source}: no steps to evaluate")
    if not table.has_ground_truth:
        raise no_ground_truth(table, source)


def check_same_channels(train: StepTable, test: StepTable) -> None:
    """Raise if pre-loaded (train) and evaluated (test) logs do not share channels and actions.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run with collision ground truth
    >>> check_same_channels(table, table)  # same channels and actions: no error
    """
    if train.channels != test.channels:
        raise EvaluationError(
            f"--train logs have {len(train.channels)} state channels ({_short(train.channels)}), "
            f"the evaluated logs {len(test.channels)} ({_short(test.channels)}): they must match"
        )
    a = train.action_set.names if train.action_set else ()
    b = test.action_set.names if test.action_set else ()
    if a != b:
        raise EvaluationError(f"--train logs have actions {list(a)}, the evaluated logs {list(b)}: they must match")
    if train.scale != test.scale:
        raise EvaluationError(f"--train logs have state scale {train.scale}, the evaluated logs {test.scale}: they must match")


def _short(ch: Sequence[str]) -> str:
    return ",".join(ch[:4]) + (",..." if len(ch) > 4 else "")


def run_method(name: str, table: StepTable, context: MethodContext) -> MethodOutput:
    """One method's online pass (no ground truth needed unless the method reads labels).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run with collision ground truth
    >>> out = run_method("trivial", table, MethodContext())
    >>> out.prediction[:3].tolist(), out.value_name
    ([0, 0, 0], 'score')
    """
    out = registry.get(name).run(table, context)
    if len(out.prediction) != len(table):
        raise EvaluationError(f"method {name!r} gave {len(out.prediction)} predictions for {len(table)} steps")
    return out


def run_methods(names: Sequence[str], table: StepTable, context: MethodContext, *, workers: int = 1,
                on_progress: Callable[[int, int], None] | None = None) -> tuple[dict[str, MethodOutput], dict[str, str]]:
    """Run ``names`` over ``table``: ``(outputs of the methods that ran, errors of those that
    failed)``, both in the order of ``names``. A :class:`~revtool.core.errors.ModelError` (the
    method cannot learn from this log) fails that method only; ``workers > 1``: threads.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run with collision ground truth
    >>> outputs, errors = run_methods(["trivial", "reversibility"], table, MethodContext())
    >>> sorted(outputs), errors
    (['reversibility', 'trivial'], {})
    """
    n = max(len(table), 1)
    total = len(names) * n  # progress in steps over all methods
    progress = [0] * len(names)
    lock = threading.Lock()

    def report(i: int, d: int, t: int) -> None:
        if on_progress is None:
            return
        with lock:
            progress[i] = max(progress[i], int(d * n / max(t, 1)))
            on_progress(sum(progress), total)

    def run_one(i: int) -> MethodOutput | str:
        ctx = replace(context, on_progress=lambda d, t: report(i, d, t))
        try:
            out: MethodOutput | str = run_method(names[i], table, ctx)
        except ModelError as err:  # the method cannot learn from this log: the others still run
            out = str(err)
        report(i, 1, 1)
        return out

    report(0, 0, 1)
    if workers > 1 and len(names) > 1:
        # Methods are independent; the engines spend their time in numpy, which releases the GIL.
        with ThreadPoolExecutor(min(workers, len(names))) as pool:
            outs = list(pool.map(run_one, range(len(names))))
    else:
        outs = [run_one(i) for i in range(len(names))]
    runs = {name: o for name, o in zip(names, outs, strict=True) if isinstance(o, MethodOutput)}
    failed = {name: o for name, o in zip(names, outs, strict=True) if isinstance(o, str)}
    return runs, failed


def evaluate(
    table: StepTable,
    *,
    methods: Sequence[str] | None = None,
    context: MethodContext | None = None,
    rev_params: Any = None,
    q_params: Any = None,
    train: StepTable | None = None,
    prior_rev: Any = None,
    prior_q: Any = None,
    reverse_ids: np.ndarray | None = None,
    window: int = 100,
    source: str = "log",
    workers: int = 1,
    on_progress: Callable[[int, int], None] | None = None,
) -> Evaluation:
    """Run every method online over ``table`` and score it on the collision ground truth.

    ``methods``: names of the registry (default: its default set). ``context``: the
    :class:`MethodContext` — or its fields as keywords: ``rev_params``, ``q_params``,
    ``train`` (pre-loaded experience: each method fits its prior from it), ``prior_rev`` /
    ``prior_q`` (loaded priors, the context's ``priors``), ``reverse_ids``. States are as the
    reading layer scaled them (``--scale``): nothing here rescales them.
    ``workers > 1`` runs the methods in threads (results are the same; the order of the
    methods is kept).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run with collision ground truth
    >>> result = evaluate(table, methods=["reversibility", "trivial"])
    >>> {name: round(m["mean_rate"], 3) for name, m in result.summary()["methods"].items()}
    {'reversibility': 0.647, 'trivial': 0.697}
    """
    names = registry.check_methods(methods if methods is not None else registry.names(default_only=True))
    fields = {"rev_params": rev_params, "q_params": q_params, "train": train, "prior_rev": prior_rev, "prior_q": prior_q,
              "reverse_ids": reverse_ids}
    if context is None:
        priors = {k: v for k, v in (("reversibility", prior_rev), ("qtable", prior_q)) if v is not None}
        context = MethodContext(rev_params, q_params, train, priors, reverse_ids)
    elif any(v is not None for v in fields.values()):
        given = ", ".join(k for k, v in fields.items() if v is not None)
        raise EvaluationError(f"evaluate: give a context or its fields ({given}), not both")
    _ground_truth(table, source)
    if window < 1:
        raise EvaluationError(f"--window must be >= 1, got {window}")
    runs, failed = run_methods(names, table, context, workers=workers, on_progress=on_progress)
    if not runs:
        raise EvaluationError("; ".join(f"{name}: {msg}" for name, msg in failed.items()))
    action_names = table.action_set.names if table.action_set else ()
    return Evaluation(window, table.collision.copy(), table.action_id.copy(), action_names, runs, {}, failed, names,
                      table.collision_known.copy())


__all__ = ["Evaluation", "check_same_channels", "evaluate", "no_ground_truth", "run_method", "run_methods"]
