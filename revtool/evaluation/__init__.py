"""Collision-prediction benchmark: registered methods vs the collision ground truth
(docs/design.md, 'Evaluation'; docs/evaluate.md; thesis §4.1.1, App. B §3.6 and §4, App. A §IV).

- :mod:`.registry` — :class:`Method`, :class:`MethodContext`, :class:`MethodOutput`,
  :func:`register`, :func:`get`, :func:`names`;
- :mod:`.methods` — one module per method (importing it registers them): ``reversibility``
  (faithful, Fig. 4.3), ``reversibility-improved`` (noise-aware, §6.2), ``qlearning`` (the
  baseline; it learns from the collision flag), ``trivial`` (always "no collision");
- :mod:`.scoring` — correct, window rates, first step at 70 %, confusion counts;
- :mod:`.runner` — :func:`evaluate` (every method online over a step table) -> :class:`Evaluation`;
- :mod:`.metrics` — recall, precision, specificity, balanced accuracy, MCC, AUROC, average
  precision, recall at 10 % false alarms (the safety metrics beside the success rate);
- :mod:`.outputs` — the predictions CSV and the plots (success rate, confusion, ROC/PR);
- :mod:`.from_logs` — :func:`evaluate_logs`: ``revtool evaluate`` as one library call.

    from revtool import evaluation as ev
    result = ev.evaluate(table)                      # the default methods
    result.summary()["methods"]["trivial"]["mean_rate"]
"""

from revtool.evaluation import methods as _methods  # noqa: F401  registers the methods
from revtool.evaluation import metrics
from revtool.evaluation.from_logs import EvaluateOptions, check_options, evaluate_logs
from revtool.evaluation.outputs import (
    THESIS_BANDS,
    check_outputs,
    plot_confusion,
    plot_paths,
    plot_rates,
    plot_roc,
    predictions_csv,
    write_predictions,
)
from revtool.evaluation.registry import (
    Method,
    MethodContext,
    MethodOption,
    MethodOutput,
    check_methods,
    get,
    names,
    parse_options,
    register,
)
from revtool.evaluation.runner import (
    Evaluation,
    check_same_channels,
    evaluate,
    no_ground_truth,
    run_method,
    run_methods,
)
from revtool.evaluation.scoring import (
    NO_PREDICTION,
    confusion,
    correct,
    first_step_at,
    window_ends,
    window_rates,
)

__all__ = [
    "NO_PREDICTION",
    "THESIS_BANDS",
    "EvaluateOptions",
    "Evaluation",
    "Method",
    "MethodContext",
    "MethodOption",
    "MethodOutput",
    "check_methods",
    "check_options",
    "check_outputs",
    "check_same_channels",
    "confusion",
    "correct",
    "evaluate",
    "evaluate_logs",
    "first_step_at",
    "get",
    "metrics",
    "names",
    "no_ground_truth",
    "parse_options",
    "plot_confusion",
    "plot_paths",
    "plot_rates",
    "plot_roc",
    "predictions_csv",
    "register",
    "run_method",
    "run_methods",
    "window_ends",
    "window_rates",
    "write_predictions",
]
