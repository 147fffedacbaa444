"""The benchmark's curves: collisions and task return over time, mean ± sd over seeds.

One PNG per scenario (matplotlib object API on an Agg canvas): a row per agent, columns
cumulative collisions, collisions per 1000 steps (per window), cumulative task return and
cumulative vetoes; a line per condition with a band of ± one standard deviation.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from revtool.shield.benchmark import RunTrace

COLORS = {"none": "#d62728", "online": "#1f77b4", "preloaded": "#2ca02c", "oracle": "#7f7f7f", "rmm": "#9467bd",
          "contact": "#8c564b", "combined": "#17becf", "combined-preloaded": "#bcbd22"}


def _band(ax: Any, x: np.ndarray, ys: np.ndarray, label: str, color: str) -> None:
    m = ys.mean(axis=0)
    sd = ys.std(axis=0, ddof=1) if len(ys) > 1 else np.zeros_like(m)
    ax.plot(x, m, color=color, label=label, linewidth=1.6)
    ax.fill_between(x, m - sd, m + sd, color=color, alpha=0.18, linewidth=0)


def plot_curves(traces: Sequence[RunTrace], scenario: str, path: Path, *, window: int = 100) -> None:
    """Curves of one scenario's runs into ``path`` (PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    mine = [t for t in traces if t.scenario == scenario]
    agents = list(dict.fromkeys(t.agent for t in mine))
    conditions = list(dict.fromkeys(t.condition for t in mine))
    fig = Figure(figsize=(15, 3.4 * len(agents)), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(agents), 4, squeeze=False)
    for i, agent in enumerate(agents):
        for cond in conditions:
            runs = [t for t in mine if t.agent == agent and t.condition == cond]
            if not runs:
                continue
            n = min(len(t.collision) for t in runs)
            steps = np.arange(1, n + 1)
            col = np.array([np.cumsum(t.collision[:n]) for t in runs], dtype=float)
            ret = np.array([np.cumsum(t.task_reward[:n]) for t in runs], dtype=float)
            nw = n // window
            per = np.array([t.collision[: nw * window].reshape(nw, window).mean(axis=1) * 1000 for t in runs])
            d = min(len(t.vetoed) for t in runs)
            vet = np.array([np.cumsum(t.vetoed[:d]) for t in runs], dtype=float)
            c = COLORS.get(cond, None) or "#000000"
            _band(axes[i, 0], steps, col, cond, c)
            _band(axes[i, 1], (np.arange(nw) + 1) * window, per, cond, c)
            _band(axes[i, 2], steps, ret, cond, c)
            _band(axes[i, 3], np.arange(1, d + 1), vet, cond, c)
        for j, (title, ylabel) in enumerate((("cumulative collisions", "collisions"),
                                             (f"collisions per 1000 steps (window {window})", "per 1000 steps"),
                                             ("cumulative task return (goals reached)", "return"),
                                             ("cumulative vetoes", "vetoes"))):
            ax = axes[i, j]
            ax.set_title(f"{agent}: {title}", fontsize=9)
            ax.set_xlabel("agent decisions" if j == 3 else "time step (executed actions)", fontsize=8)
            ax.set_ylabel(ylabel, fontsize=8)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        axes[i, 0].legend(fontsize=7, loc="upper left")
    n_seeds = len({t.seed for t in mine})
    fig.suptitle(f"safe exploration, {scenario}: mean ± sd over {n_seeds} seeds", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, format="png")


__all__ = ["COLORS", "plot_curves"]
