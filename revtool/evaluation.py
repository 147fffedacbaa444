"""Collision-prediction benchmark: the reversibility model vs Q-learning (SPEC §6;
thesis §4.1.1, App. B §3.6 and §4, App. A §IV).

One online pass over a step table: at every step each method predicts first (from what it
learned on the steps before, plus any pre-loaded experience), then learns from the step.
Predictions are int8: ``1`` collision (irreversible), ``0`` no collision, ``-1`` no
prediction. A prediction is correct when ``(prediction == 1) == collision``; "no
prediction" counts as wrong (thesis §4.1.1, "If no prediction is made, then it counts as
incorrect prediction").

Success rate per window: consecutive, non-overlapping windows of ``window`` steps (100 in
the thesis) starting at step 0; a trailing partial window is left out of the curve (a log
shorter than one window gives one window over all its steps). ``final_window_rate`` is the
last window's rate, ``mean_rate`` the fraction of all steps predicted correctly, and
``first_step_at_70`` the end step (number of steps seen) of the first window at >= 70 %.

Methods (names used by ``--methods``):

- ``reversibility``: the world-model-free model with the thesis' faithful predictor
  (Fig. 4.3; it never sees the collision flag);
- ``reversibility-improved``: the same model with the improved ``noise-aware`` predictor
  (thesis §6.2: per-channel noise-scaled distance, constant channels dropped);
- ``qlearning``: the baseline of :mod:`revtool.qlearning` (it learns from the collision flag).
"""

from __future__ import annotations

import csv
import io
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from revtool.atomic import atomic_path, check_writable
from revtool.errors import EvaluationError
from revtool.qlearning import QParams, QTable, check_compatible, online_qlearning
from revtool.steptable import StepTable

REVERSIBILITY_METHODS = {"reversibility": "faithful", "reversibility-improved": "noise-aware"}
METHODS = ("reversibility", "reversibility-improved", "qlearning")
LABELS = {
    "reversibility": "reversibility (faithful, Fig. 4.3)",
    "reversibility-improved": "reversibility (noise-aware, §6.2)",
    "qlearning": "Q-learning",
}
COLORS = {"reversibility": "tab:blue", "reversibility-improved": "tab:green", "qlearning": "tab:red"}
NO_PREDICTION = -1

# Thesis result bands, drawn faintly on the plots: (x0, x1 or None = end, low, high, label).
THESIS_BANDS: dict[str, tuple[tuple[float, float | None, float, float, str], ...]] = {
    # §4.1.1 / App. B §4.1: "start at 20-40% and gradually reach 70-90% after 3900 steps".
    "simulated": ((0, 500, 0.20, 0.40, "thesis: 20–40 %"), (3900, None, 0.70, 0.90, "thesis: 70–90 %")),
    # SPEC §6 / App. B §4.3: pre-loaded experience, 65-70 % from the start, ~80 % after 900 steps.
    "preloaded": ((0, 300, 0.65, 0.70, "thesis: 65–70 %"), (900, None, 0.75, 0.85, "thesis: ~80 %")),
}


def check_methods(methods: Sequence[str]) -> tuple[str, ...]:
    """Validate method names (unknown name -> EvaluationError); keep order, drop repeats."""
    out: list[str] = []
    for m in methods:
        for name in str(m).split(","):
            name = name.strip()
            if not name:
                continue
            if name not in METHODS:
                raise EvaluationError(f"unknown method {name!r} (methods: {', '.join(METHODS)})")
            if name not in out:
                out.append(name)
    if not out:
        raise EvaluationError(f"no method given (methods: {', '.join(METHODS)})")
    return tuple(out)


def correct(prediction: np.ndarray, collision: np.ndarray) -> np.ndarray:
    """(N,) bool: the prediction was made and matched the ground truth."""
    p = np.asarray(prediction)
    c = np.asarray(collision, dtype=bool)
    return (p != NO_PREDICTION) & ((p == 1) == c)


def window_rates(hits: np.ndarray, window: int) -> np.ndarray:
    """Success rate of each consecutive full window of ``window`` steps (see module docstring)."""
    hits = np.asarray(hits, dtype=np.float64)
    if window < 1:
        raise EvaluationError(f"window must be >= 1, got {window}")
    n = len(hits)
    if n == 0:
        return np.zeros(0)
    if n < window:
        return np.array([hits.mean()])
    k = n // window
    return hits[: k * window].reshape(k, window).mean(axis=1)


def window_ends(n: int, window: int) -> np.ndarray:
    """The end step (steps seen) of each window of :func:`window_rates`."""
    if n == 0:
        return np.zeros(0, np.int64)
    if n < window:
        return np.array([n], np.int64)
    return (np.arange(n // window, dtype=np.int64) + 1) * window


def first_step_at(rates: np.ndarray, ends: np.ndarray, level: float = 0.7) -> int | None:
    """End step of the first window whose rate reaches ``level``; None if none does."""
    hit = np.flatnonzero(np.asarray(rates) >= level - 1e-12)
    return int(ends[hit[0]]) if hit.size else None


def confusion(prediction: np.ndarray, collision: np.ndarray) -> dict[str, int]:
    """Counts of (truth, prediction) with truth in {collision, free}, prediction in {collision, free, none}."""
    p = np.asarray(prediction)
    c = np.asarray(collision, dtype=bool)
    out = {}
    for tname, tmask in (("collision", c), ("free", ~c)):
        for pname, pval in (("collision", 1), ("free", 0), ("none", NO_PREDICTION)):
            out[f"{tname}/{pname}"] = int(np.count_nonzero(tmask & (p == pval)))
    return out


@dataclass(frozen=True)
class MethodRun:
    """One method's online output: prediction per step and the value it came from."""

    name: str
    prediction: np.ndarray  # (N,) int8
    value: np.ndarray  # (N,) float64: v_rev (NaN = none) or Q before the step
    value_name: str  # "v_rev" or "q"


@dataclass(frozen=True)
class Evaluation:
    """The result of one online pass: ground truth, each method's predictions, scores."""

    window: int
    collision: np.ndarray
    action_id: np.ndarray
    action_names: tuple[str, ...]
    runs: Mapping[str, MethodRun]
    info: Mapping[str, Any] = field(default_factory=dict)
    q_table: QTable | None = None

    @property
    def steps(self) -> int:
        return len(self.collision)

    @property
    def ends(self) -> np.ndarray:
        return window_ends(self.steps, self.window)

    def hits(self, name: str) -> np.ndarray:
        return correct(self.runs[name].prediction, self.collision)

    def rates(self, name: str) -> np.ndarray:
        return window_rates(self.hits(name), self.window)

    def method_summary(self, name: str) -> dict[str, Any]:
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
        return {
            "label": LABELS.get(name, name),
            "final_window_rate": float(rates[-1]) if rates.size else None,
            "first_window_rate": float(rates[0]) if rates.size else None,
            "mean_rate": float(hits.mean()) if hits.size else None,
            "first_step_at_70": first_step_at(rates, self.ends, 0.7),
            "no_prediction": no_pred,
            "no_prediction_rate": no_pred / self.steps if self.steps else None,
            "confusion": confusion(run.prediction, self.collision),
            "per_action": per_action,
            "window_rates": rates.tolist(),
        }

    def summary(self) -> dict[str, Any]:
        return {
            "steps": self.steps,
            "window": self.window,
            "collisions": int(np.count_nonzero(self.collision)),
            "collision_rate": float(self.collision.mean()) if self.steps else None,
            "window_ends": self.ends.tolist(),
            **dict(self.info),
            "methods": {name: self.method_summary(name) for name in self.runs},
        }


def _ground_truth(table: StepTable, source: str) -> None:
    if len(table) == 0:
        raise EvaluationError(f"{source}: no steps to evaluate")
    if not table.has_ground_truth:
        known = int(np.count_nonzero(table.collision_known))
        raise EvaluationError(
            f"{source}: no ground-truth collisions ({known} of {len(table)} steps known, e.g. a real bag); "
            "scoring and the Q-learning baseline need them — for predictions only, use --model MODEL --predictions FILE"
        )


def check_same_channels(train: StepTable, test: StepTable) -> None:
    """Raise if pre-loaded (train) and evaluated (test) logs do not share channels and actions."""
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


def rescaled(table: StepTable, scale: float | None) -> StepTable:
    """``table`` with states as metres × ``scale`` (``None``: unchanged; the table's ``scale``
    says what its readings are: metres × table.scale)."""
    if scale is None or scale == table.scale:
        return table
    from dataclasses import replace

    f = float(scale) / table.scale if table.scale > 0 else 1.0
    return replace(table, state_before=table.state_before * f, state_after=table.state_after * f, scale=float(scale))


def reversibility_run(name: str, table: StepTable, rev_params: Any, prior: Any,
                      reverse_ids: np.ndarray | None = None,
                      on_progress: Callable[[int, int], None] | None = None) -> tuple[MethodRun, dict[str, Any]]:
    """One reversibility method's online pass (the predictor set by ``name``)."""
    from dataclasses import replace

    from revtool import reversibility

    predictor = REVERSIBILITY_METHODS[name]
    params = replace(rev_params, predictor=predictor)
    info: dict[str, Any] = {}
    if predictor != "faithful" and (params.eps_orig != "auto" or params.eps_rev != "auto"):
        # The noise-aware distance is in noise units: thresholds given for the faithful
        # predictor's distance mean nothing there, so this predictor derives its own.
        params = replace(params, eps_orig="auto", eps_rev="auto")
        info["note"] = "given ε apply to the faithful predictor; this one derives its thresholds (auto)"
    res = reversibility.online_assess(table, params, prior=prior, reverse_ids=reverse_ids, on_progress=on_progress)
    for key in ("eps_orig", "eps_rev", "thresholds"):
        val = getattr(res, key, None)
        if val is not None:
            info[key] = val
    return MethodRun(name, np.asarray(res.prediction, np.int8), np.asarray(res.v_rev, np.float64), "v_rev"), info


def evaluate(
    table: StepTable,
    *,
    methods: Sequence[str] = METHODS,
    rev_params: Any = None,
    q_params: QParams | None = None,
    prior_rev: Any = None,
    prior_q: QTable | None = None,
    window: int = 100,
    source: str = "log",
    reverse_ids: np.ndarray | None = None,
    state_scale: float | None = None,
    workers: int = 1,
    on_progress: Callable[[int, int], None] | None = None,
) -> Evaluation:
    """Run every method online over ``table`` and score it on the collision ground truth.

    ``rev_params`` is a :class:`revtool.reversibility.ReversibilityParams` (its predictor is
    set per method); ``prior_rev`` / ``prior_q`` pre-load experience from other logs;
    ``reverse_ids`` overrides the log's reverse pairs (reversibility methods);
    ``state_scale`` rescales the states of both methods to metres × ``state_scale`` (the
    Q-learning tile is then in those units); ``workers > 1`` runs the methods in threads
    (results are the same; the order of the methods is kept).
    """
    names = check_methods(methods)
    _ground_truth(table, source)
    if window < 1:
        raise EvaluationError(f"--window must be >= 1, got {window}")
    if prior_q is not None:
        check_compatible(prior_q, table, "pre-loaded Q table")
    runs: dict[str, MethodRun] = {}
    info: dict[str, Any] = {}
    q_table = None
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

    if rev_params is None and any(m in REVERSIBILITY_METHODS for m in names):
        from revtool.reversibility import ReversibilityParams

        rev_params = ReversibilityParams()
    if state_scale is not None and rev_params is not None:
        from dataclasses import replace

        rev_params = replace(rev_params, scale=float(state_scale))

    def run_one(i: int) -> tuple[MethodRun, dict[str, Any], QTable | None]:
        name = names[i]
        out: tuple[MethodRun, dict[str, Any], QTable | None]
        if name == "qlearning":
            res = online_qlearning(rescaled(table, state_scale), q_params, prior=prior_q)
            extra = {**res.table.params.to_dict(), "cells": len(res.table),
                     "preloaded_cells": len(prior_q) if prior_q is not None else 0}
            out = MethodRun(name, res.prediction, res.q_before, "q"), extra, res.table
        else:
            run, extra = reversibility_run(name, table, rev_params, prior_rev, reverse_ids,
                                           lambda d, t: report(i, d, t))
            out = run, extra, None
        report(i, 1, 1)
        return out

    report(0, 0, 1)
    if workers > 1 and len(names) > 1:
        # Methods are independent; the engines spend their time in numpy, which releases the GIL.
        with ThreadPoolExecutor(min(workers, len(names))) as pool:
            outs = list(pool.map(run_one, range(len(names))))
    else:
        outs = [run_one(i) for i in range(len(names))]
    for name, (run, extra, qt) in zip(names, outs, strict=True):
        runs[name] = run
        if name == "qlearning":
            info["qlearning"] = extra
            q_table = qt
        elif extra:
            info.setdefault("reversibility", {})[name] = extra
    names_tuple = table.action_set.names if table.action_set else ()
    return Evaluation(window, table.collision.copy(), table.action_id.copy(), names_tuple, runs, info, q_table)


# ----------------------------------------------------------------------------- outputs


def _prediction_columns(table: StepTable, runs: Mapping[str, MethodRun], *, scored: bool) -> list[tuple[str, np.ndarray]]:
    n = len(table)
    cols: list[tuple[str, np.ndarray]] = [
        ("step", np.arange(n)),
        ("episode", table.episode),
        ("action", table.action_names()),
        ("collision", table.collision.astype(np.int8) if scored else np.full(n, "", dtype=object)),
    ]
    for name, run in runs.items():
        cols.append((f"{name}_prediction", run.prediction))
        cols.append((f"{name}_{run.value_name}", run.value))
        if scored:
            cols.append((f"{name}_correct", correct(run.prediction, table.collision).astype(np.int8)))
    return cols


def _csv_chunks(table: StepTable, runs: Mapping[str, MethodRun], *, scored: bool, chunk: int = 50_000) -> Any:
    """CSV text in pieces of ``chunk`` rows (header first): bounded memory on 10^6 steps."""
    cols = _prediction_columns(table, runs, scored=scored)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([c for c, _ in cols])
    yield buf.getvalue()
    n = len(table)
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        text_cols = []
        for _, arr in cols:  # format column-wise with numpy
            part = arr[lo:hi]
            if part.dtype.kind == "f":
                txt = np.where(np.isnan(part), "", np.char.mod("%.10g", part))
            else:
                txt = part.astype(str)
            text_cols.append(txt.astype(object))
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(np.stack(text_cols, axis=1).tolist())
        yield buf.getvalue()


def predictions_csv(table: StepTable, runs: Mapping[str, MethodRun], *, scored: bool) -> str:
    """CSV text: one row per step (step, episode, action, collision, then per method
    prediction, value (``v_rev`` or ``q``; empty = none) and — when scored — correct)."""
    return "".join(_csv_chunks(table, runs, scored=scored))


def write_predictions(path: Path | str, table: StepTable, runs: Mapping[str, MethodRun], *, scored: bool,
                      force: bool = False) -> Path:
    """Write :func:`predictions_csv` atomically, streaming it in chunks."""
    with atomic_path(path, force=force) as tmp, tmp.open("w", encoding="utf-8", newline="") as fh:
        for piece in _csv_chunks(table, runs, scored=scored):
            fh.write(piece)
    return Path(path)


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plot_rates(ev: Evaluation, path: Path | str, *, title: str = "", bands: str | None = "simulated", force: bool = False) -> Path:
    """Per-window success rates of every method, like thesis Figs. 4.4/4.5 (PNG)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.2), dpi=110)
    ends = ev.ends
    xmax = float(ends[-1]) if ends.size else float(ev.window)
    for name in ev.runs:
        rates = ev.rates(name)
        ax.plot(ends, rates * 100, marker="." if len(rates) < 80 else None, lw=1.4, color=COLORS.get(name),
                label=f"{LABELS.get(name, name)} (final {rates[-1] * 100:.0f} %)" if rates.size else name)
    for x0, x1, lo, hi, label in THESIS_BANDS.get(bands or "", ()):
        right = xmax if x1 is None else min(float(x1), xmax)
        if right > x0:
            ax.fill_between([x0, right], lo * 100, hi * 100, color="0.5", alpha=0.12, linewidth=0)
            ax.text(x0 + 0.01 * xmax, hi * 100 + 1, label, fontsize=6.5, color="0.45")
    ax.set_ylim(0, 100)
    ax.set_xlim(0, xmax)
    ax.set_xlabel("step")
    ax.set_ylabel(f"correct predictions per {ev.window} steps (%)")
    ax.set_title(title or "Collision prediction success rate")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return _save_fig(fig, path, force)


def plot_confusion(ev: Evaluation, path: Path | str, *, force: bool = False) -> Path:
    """One confusion matrix per method (truth rows × prediction columns incl. "none"), PNG."""
    plt = _plt()
    k = len(ev.runs)
    fig, axes = plt.subplots(1, k, figsize=(3.6 * k, 3.2), dpi=110, squeeze=False)
    for ax, name in zip(axes[0], ev.runs, strict=True):
        c = confusion(ev.runs[name].prediction, ev.collision)
        m = np.array([[c[f"{t}/{p}"] for p in ("collision", "free", "none")] for t in ("collision", "free")])
        ax.imshow(m, cmap="Blues", vmin=0)
        for (i, j), v in np.ndenumerate(m):
            ax.text(j, i, str(v), ha="center", va="center", color="black" if v < m.max() * 0.6 else "white")
        ax.set_xticks(range(3), ["collision", "free", "none"])
        ax.set_yticks(range(2), ["collision", "free"])
        ax.set_xlabel("predicted")
        ax.set_ylabel("ground truth")
        ax.set_title(LABELS.get(name, name), fontsize=9)
    fig.tight_layout()
    return _save_fig(fig, path, force)


def _save_fig(fig: Any, path: Path | str, force: bool) -> Path:
    plt = _plt()
    try:
        with atomic_path(path, force=force) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    return Path(path)


def plot_paths(folder: Path | str) -> dict[str, Path]:
    folder = Path(folder)
    return {"rates": folder / "success_rate.png", "confusion": folder / "confusion.png"}


def check_outputs(paths: Sequence[Path | str | None], *, force: bool) -> None:
    """Fail before any work when an output exists (and --force is not given)."""
    for p in paths:
        if p is not None:
            check_writable(Path(p), force=force)


__all__ = [
    "LABELS",
    "METHODS",
    "REVERSIBILITY_METHODS",
    "THESIS_BANDS",
    "Evaluation",
    "MethodRun",
    "check_methods",
    "check_outputs",
    "check_same_channels",
    "confusion",
    "correct",
    "evaluate",
    "first_step_at",
    "plot_confusion",
    "plot_paths",
    "plot_rates",
    "predictions_csv",
    "rescaled",
    "reversibility_run",
    "window_ends",
    "window_rates",
    "write_predictions",
]
