"""Safety metrics of a collision predictor beside its success rate (docs/evaluate.md, issue 14).

A success rate on a log with 24 % collisions starts at 76 % for "always no collision";
these metrics say what a predictor does about the collisions themselves. Pure functions of
``prediction`` (int8: 1 collision, 0 no collision, −1 no prediction), ``score`` (larger =
more likely a collision, NaN = none), the ground truth ``collision`` and the mask ``known``
of steps whose ground truth is known (robot logs with derived labels: only those are
scored; default: every step).

Thresholded metrics count **"no prediction" as predicting "no collision"** (a safety
module that says nothing lets the action through); how often that happened is reported
separately (``no_prediction``, ``no_prediction_rate``). With tp, fp, tn, fn over the known
steps:

- ``recall`` = tp / (tp + fn) — collisions caught; ``precision`` = tp / (tp + fp) —
  alarms that were collisions; ``specificity`` = tn / (tn + fp);
- ``balanced_accuracy`` = (recall + specificity) / 2 — 0.5 for any constant predictor;
- ``mcc`` — Matthews' correlation, 0 for a constant predictor (the usual convention when a
  marginal is empty), 1 perfect, −1 inverted.

Undefined values are ``None`` (no collision in the log: no recall; nothing predicted as a
collision: no precision). Threshold-free metrics come from the score (scikit-learn's
``roc_auc_score``, ``average_precision_score``, ``roc_curve``): ``auroc``,
``average_precision``, and ``recall_at_fpr`` — the largest recall of any threshold whose
false-alarm rate (fp / (fp + tn)) is at most 10 %, read off the ROC curve's points (no
interpolation). A NaN score ranks **below every scored step** (the method had nothing to
say: it is the last to raise an alarm); all NaN steps tie.

The trivial reference ("always no collision", constant score) has recall 0, specificity 1,
balanced accuracy 0.5, MCC 0 and AUROC 0.5: :func:`beats_reference` tells whether a method
does better on balanced accuracy.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from revtool.core.assessment import NO_PREDICTION

FALSE_ALARM_RATE = 0.10
REFERENCE_BALANCED_ACCURACY = 0.5  # any constant predictor, e.g. "always no collision"
THRESHOLDED = ("recall", "precision", "specificity", "balanced_accuracy", "mcc")
RANKED = ("auroc", "average_precision", "recall_at_fpr")


def _scored(collision: np.ndarray, known: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(collision, dtype=bool).reshape(-1)
    k = np.ones(len(c), dtype=bool) if known is None else np.asarray(known, dtype=bool).reshape(-1)
    if len(k) != len(c):
        raise ValueError(f"known mask has {len(k)} entries for {len(c)} steps")
    return c, k


def counts(prediction: np.ndarray, collision: np.ndarray, known: np.ndarray | None = None) -> dict[str, int]:
    """tp, fp, tn, fn over the known steps ("no prediction" = "no collision"), and ``none``
    (how many known steps had no prediction).

    >>> counts([1, 1, 0, -1, 0], [True, False, True, True, False])
    {'tp': 1, 'fp': 1, 'tn': 1, 'fn': 2, 'none': 1}
    """
    c, k = _scored(collision, known)
    p = np.asarray(prediction).reshape(-1)[k]
    c = c[k]
    alarm = p == 1
    return {"tp": int(np.count_nonzero(alarm & c)), "fp": int(np.count_nonzero(alarm & ~c)),
            "tn": int(np.count_nonzero(~alarm & ~c)), "fn": int(np.count_nonzero(~alarm & c)),
            "none": int(np.count_nonzero(p == NO_PREDICTION))}


def _ratio(a: float, b: float) -> float | None:
    return a / b if b > 0 else None


def thresholded(prediction: np.ndarray, collision: np.ndarray, known: np.ndarray | None = None) -> dict[str, Any]:
    """Recall, precision, specificity, balanced accuracy and MCC of ``prediction`` (module docstring).

    Worked example: 5 steps, 3 collisions; predictions 1, 1, 0, −1, 0 give tp 1, fp 1, tn 1,
    fn 2 (the −1 counts as "no collision"): recall 1/3, precision 1/2, specificity 1/2,
    balanced accuracy 5/12, MCC (1·1 − 1·2)/√(2·3·2·3) = −1/6.

    >>> m = thresholded([1, 1, 0, -1, 0], [True, False, True, True, False])
    >>> [round(m[k], 4) for k in ("recall", "precision", "specificity", "balanced_accuracy", "mcc")]
    [0.3333, 0.5, 0.5, 0.4167, -0.1667]
    >>> m["no_prediction"], m["no_prediction_rate"]
    (1, 0.2)
    >>> thresholded([0, 0, 0, 0], [True, False, False, False])["balanced_accuracy"]   # constant: 0.5
    0.5
    """
    n = counts(prediction, collision, known)
    tp, fp, tn, fn = n["tp"], n["fp"], n["tn"], n["fn"]
    total = tp + fp + tn + fn
    recall = _ratio(tp, tp + fn)
    specificity = _ratio(tn, tn + fp)
    denom = (tp + fp) * (tp + fn) * (tn + fp) * (tn + fn)
    mcc = (tp * tn - fp * fn) / math.sqrt(denom) if denom > 0 else (0.0 if total else None)
    return {
        "recall": recall,
        "precision": _ratio(tp, tp + fp),
        "specificity": specificity,
        "balanced_accuracy": (recall + specificity) / 2 if recall is not None and specificity is not None else None,
        "mcc": mcc,
        "no_prediction": n["none"],
        "no_prediction_rate": _ratio(n["none"], total),
        "scored_steps": total,
        "counts": {k: n[k] for k in ("tp", "fp", "tn", "fn")},
    }


def ranked_score(score: np.ndarray) -> np.ndarray:
    """``score`` with NaN (and −inf) below every finite score, +inf above (none finite: 0 / 1).

    >>> ranked_score(np.array([0.5, np.nan, 2.0])).tolist()
    [0.5, -0.5, 2.0]
    """
    s = np.asarray(score, dtype=np.float64).reshape(-1).copy()
    fin = np.isfinite(s)
    lo, hi = (float(s[fin].min()), float(s[fin].max())) if fin.any() else (0.0, 0.0)
    s[np.isposinf(s)] = hi + max(1.0, abs(hi)) if fin.any() else 1.0
    low = np.isnan(s) | np.isneginf(s)
    s[low] = lo - max(1.0, abs(lo)) if fin.any() else 0.0
    return s


def ranked(score: np.ndarray, collision: np.ndarray, known: np.ndarray | None = None,
           false_alarm_rate: float = FALSE_ALARM_RATE) -> dict[str, Any]:
    """AUROC, average precision and recall at ``false_alarm_rate`` from ``score`` (None when the
    known steps hold only one class).

    Worked example: scores 0.9, 0.8, 0.3, NaN for collision, free, collision, free. The NaN
    ranks last, so the order is c, f, c, f: of the 4 (collision, free) pairs 3 are ordered
    right, AUROC 3/4; precision at the two recalls is 1 and 2/3, AP = (1 + 2/3)/2; at ≤ 10 %
    false alarms only the first collision is caught: recall 1/2.

    >>> m = ranked(np.array([0.9, 0.8, 0.3, np.nan]), [True, False, True, False])
    >>> round(m["auroc"], 4), round(m["average_precision"], 4), m["recall_at_fpr"]
    (0.75, 0.8333, 0.5)
    """
    from sklearn.metrics import average_precision_score, roc_auc_score, roc_curve

    c, k = _scored(collision, known)
    s = ranked_score(np.asarray(score, dtype=np.float64).reshape(-1)[k])
    c = c[k]
    out: dict[str, Any] = {"auroc": None, "average_precision": None, "recall_at_fpr": None,
                           "false_alarm_rate": false_alarm_rate}
    if len(c) == 0 or c.all() or not c.any():
        return out
    fpr, tpr, _ = roc_curve(c, s)
    out["auroc"] = float(roc_auc_score(c, s))
    out["average_precision"] = float(average_precision_score(c, s))
    out["recall_at_fpr"] = float(tpr[fpr <= false_alarm_rate + 1e-12].max())
    return out


def curves(score: np.ndarray, collision: np.ndarray, known: np.ndarray | None = None) -> dict[str, np.ndarray] | None:
    """ROC (``fpr``, ``tpr``) and precision–recall (``recall``, ``precision``) points of ``score``
    (the plots); None when the known steps hold only one class."""
    from sklearn.metrics import precision_recall_curve, roc_curve

    c, k = _scored(collision, known)
    s = ranked_score(np.asarray(score, dtype=np.float64).reshape(-1)[k])
    c = c[k]
    if len(c) == 0 or c.all() or not c.any():
        return None
    fpr, tpr, _ = roc_curve(c, s)
    precision, recall, _ = precision_recall_curve(c, s)
    return {"fpr": fpr, "tpr": tpr, "recall": recall, "precision": precision, "base_rate": np.array([c.mean()])}


def metrics(prediction: np.ndarray, score: np.ndarray, collision: np.ndarray,
            known: np.ndarray | None = None) -> dict[str, Any]:
    """:func:`thresholded` and :func:`ranked` together (the ``--json`` keys of a method).

    >>> m = metrics([0, 0, 0, 0], np.zeros(4), [True, False, False, False])   # the trivial reference
    >>> m["recall"], m["specificity"], m["balanced_accuracy"], m["mcc"], m["auroc"], m["precision"]
    (0.0, 1.0, 0.5, 0.0, 0.5, None)
    """
    return {**thresholded(prediction, collision, known), **ranked(score, collision, known)}


def beats_reference(balanced_accuracy: float | None, reference: float = REFERENCE_BALANCED_ACCURACY) -> bool | None:
    """Whether a balanced accuracy is above the trivial reference's (None: undefined).

    >>> beats_reference(0.5), beats_reference(0.73), beats_reference(None)
    (False, True, None)
    """
    if balanced_accuracy is None:
        return None
    return bool(balanced_accuracy > reference + 1e-12)


__all__ = [
    "FALSE_ALARM_RATE",
    "RANKED",
    "REFERENCE_BALANCED_ACCURACY",
    "THRESHOLDED",
    "beats_reference",
    "counts",
    "curves",
    "metrics",
    "ranked",
    "ranked_score",
    "thresholded",
]
