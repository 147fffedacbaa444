"""Outputs of an evaluation: the predictions CSV and the plots (Figs. 4.4/4.5, confusion, ROC/PR).

Plots are drawn on matplotlib's object API (``matplotlib.figure.Figure``): no pyplot state,
and the caller's backend is never changed.

Every method of the :class:`~revtool.evaluation.runner.Evaluation` gets its columns, curve
and panel, with the label and colour it was registered with.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from revtool.core.atomic import atomic_path, check_writable
from revtool.evaluation import registry
from revtool.evaluation.registry import MethodOutput
from revtool.evaluation.scoring import confusion, correct

if TYPE_CHECKING:
    from revtool.core.steptable import StepTable
    from revtool.evaluation.runner import Evaluation

# Thesis result bands, drawn faintly on the plots: (x0, x1 or None = end, low, high, label).
THESIS_BANDS: dict[str, tuple[tuple[float, float | None, float, float, str], ...]] = {
    # §4.1.1 / App. B §4.1: "start at 20-40% and gradually reach 70-90% after 3900 steps".
    "simulated": ((0, 500, 0.20, 0.40, "thesis: 20–40 %"), (3900, None, 0.70, 0.90, "thesis: 70–90 %")),
    # App. B §4.3: pre-loaded experience, 65-70 % from the start, ~80 % after 900 steps.
    "preloaded": ((0, 300, 0.65, 0.70, "thesis: 65–70 %"), (900, None, 0.75, 0.85, "thesis: ~80 %")),
}


def _prediction_columns(table: StepTable, runs: Mapping[str, MethodOutput], *, scored: bool) -> list[tuple[str, np.ndarray]]:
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
        if run.value_exact is not None:  # e.g. v_rev certified within a bound where 0 (--exact: all exact)
            cols.append((f"{name}_{run.value_name}_exact", run.value_exact.astype(np.int8)))
        if scored:
            cols.append((f"{name}_correct", correct(run.prediction, table.collision).astype(np.int8)))
    return cols


def _csv_chunks(table: StepTable, runs: Mapping[str, MethodOutput], *, scored: bool, chunk: int = 50_000) -> Any:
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


def predictions_csv(table: StepTable, runs: Mapping[str, MethodOutput], *, scored: bool) -> str:
    """CSV text: one row per step (step, episode, action, collision, then per method
    prediction, value (``v_rev``, ``q``, ``p``; empty = none), ``<value>_exact`` when the method
    reports values that may be approximate (1: exact; 0: ``v_rev`` within the fast pass's
    certified bound — the decision is exact anyway; ``--exact`` makes every value exact and
    drops the column) and — when scored — correct).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run with collision ground truth
    >>> from revtool.evaluation import MethodContext, run_method
    >>> text = predictions_csv(table, {"trivial": run_method("trivial", table, MethodContext())}, scored=True)
    >>> text.splitlines()[:2]
    ['step,episode,action,collision,trivial_prediction,trivial_score,trivial_correct', '0,0,B,0,0,0,1']
    """
    return "".join(_csv_chunks(table, runs, scored=scored))


def write_predictions(path: Path | str, table: StepTable, runs: Mapping[str, MethodOutput], *, scored: bool,
                      force: bool = False) -> Path:
    """Write :func:`predictions_csv` atomically, streaming it in chunks.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run with collision ground truth
    >>> import tempfile, pathlib
    >>> from revtool.evaluation import MethodContext, run_method
    >>> runs = {"trivial": run_method("trivial", table, MethodContext())}
    >>> write_predictions(pathlib.Path(tempfile.mkdtemp()) / "p.csv", table, runs, scored=True).name
    'p.csv'
    """
    with atomic_path(path, force=force) as tmp, tmp.open("w", encoding="utf-8", newline="") as fh:
        for piece in _csv_chunks(table, runs, scored=scored):
            fh.write(piece)
    return Path(path)


def _figure(**kwargs: Any) -> Any:
    """A matplotlib ``Figure`` on its own Agg canvas: no pyplot, the caller's backend untouched."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def plot_rates(ev: Evaluation, path: Path | str, *, title: str = "", bands: str | None = "simulated", force: bool = False) -> Path:
    """Per-window success rates of every method, like thesis Figs. 4.4/4.5 (PNG).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run with collision ground truth
    >>> import tempfile, pathlib, revtool.evaluation as ev
    >>> plot_rates(ev.evaluate(table, methods=["trivial"]), pathlib.Path(tempfile.mkdtemp()) / "r.png").name
    'r.png'
    """
    fig = _figure(figsize=(8, 4.2), dpi=110)
    ax = fig.subplots()
    ends = ev.ends
    xmax = float(ends[-1]) if ends.size else float(ev.window)
    for name in ev.runs:
        rates = ev.rates(name)
        method = registry.get(name)
        ax.plot(ends, rates * 100, marker="." if len(rates) < 80 else None, lw=1.4, color=method.color, ls=method.linestyle,
                label=f"{method.label} (final {rates[-1] * 100:.0f} %)" if rates.size else name)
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
    """One confusion matrix per method (truth rows × prediction columns incl. "none"), PNG.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run with collision ground truth
    >>> import tempfile, pathlib
    >>> from revtool.evaluation import evaluate
    >>> result = evaluate(table, methods=["qlearning", "trivial"])
    >>> plot_confusion(result, pathlib.Path(tempfile.mkdtemp()) / "c.png").name
    'c.png'
    """
    k = len(ev.runs)
    fig = _figure(figsize=(3.6 * k, 3.2), dpi=110)
    axes = fig.subplots(1, k, squeeze=False)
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
        ax.set_title(registry.get(name).label, fontsize=9)
    fig.tight_layout()
    return _save_fig(fig, path, force)


def plot_roc(ev: Evaluation, path: Path | str, *, title: str = "", force: bool = False) -> Path:
    """ROC and precision–recall curves of every method's score, side by side (PNG).

    The legend gives each method's AUROC and average precision; a method that reads the
    collision labels is marked so. The trivial reference is the diagonal (ROC) and the
    collision rate (precision–recall); the dotted line marks 10 % false alarms.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> import tempfile, pathlib, revtool.evaluation as ev
    >>> result = ev.evaluate(khepera_like(300, seed=1), methods=["reversibility", "trivial"])
    >>> plot_roc(result, pathlib.Path(tempfile.mkdtemp()) / "roc.png").name
    'roc.png'
    """
    fig = _figure(figsize=(10, 4.4), dpi=110)
    roc, pr = fig.subplots(1, 2)
    base = float(ev.collision[ev.known].mean()) if ev.known is not None and ev.known.any() else float(ev.collision.mean())
    roc.plot([0, 1], [0, 1], color="0.6", lw=0.8, ls="--")
    roc.axvline(0.1, color="0.6", lw=0.8, ls=":")
    pr.axhline(base, color="0.6", lw=0.8, ls="--", label=f"collision rate {base:.2f}")
    for name in ev.runs:
        pts = ev.curves(name)
        if pts is None:
            continue
        method = registry.get(name)
        m = ev.metrics(name)
        tag = " [uses labels]" if method.uses_labels else ""
        roc.plot(pts["fpr"], pts["tpr"], color=method.color, ls=method.linestyle, lw=1.3,
                 label=f"{method.label}{tag}: AUROC {m['auroc']:.2f}")
        pr.step(pts["recall"], pts["precision"], where="post", color=method.color, ls=method.linestyle, lw=1.3,
                label=f"{name}: AP {m['average_precision']:.2f}")
    roc.set_xlabel("false-alarm rate (free steps predicted 'collision')")
    roc.set_ylabel("recall (collisions caught)")
    roc.set_title("ROC", fontsize=10)
    pr.set_xlabel("recall")
    pr.set_ylabel("precision")
    pr.set_title("precision–recall", fontsize=10)
    for ax in (roc, pr):
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right" if ax is roc else "upper right", fontsize=6.5)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save_fig(fig, path, force)


def _save_fig(fig: Any, path: Path | str, force: bool) -> Path:
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, format="png")
    return Path(path)


def plot_paths(folder: Path | str) -> dict[str, Path]:
    """The files ``--plots FOLDER`` writes: ``rates``, ``confusion`` and ``roc`` (ROC and
    precision–recall) PNGs.

    >>> {k: str(v) for k, v in plot_paths("figs").items()}
    {'rates': 'figs/success_rate.png', 'confusion': 'figs/confusion.png', 'roc': 'figs/roc_pr.png'}
    """
    folder = Path(folder)
    return {"rates": folder / "success_rate.png", "confusion": folder / "confusion.png", "roc": folder / "roc_pr.png"}


def check_outputs(paths: Sequence[Path | str | None], *, force: bool) -> None:
    """Fail before any work when an output exists (and --force is not given).

    >>> check_outputs(["no-such-file.csv", None], force=False)  # nothing in the way
    """
    for p in paths:
        if p is not None:
            check_writable(Path(p), force=force)


__all__ = [
    "THESIS_BANDS",
    "check_outputs",
    "plot_confusion",
    "plot_paths",
    "plot_rates",
    "plot_roc",
    "predictions_csv",
    "write_predictions",
]
