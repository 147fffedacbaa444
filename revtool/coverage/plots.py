"""PNGs of the coverage benchmark (matplotlib's object API: no pyplot, the caller's backend is left alone).

- :func:`plot_metrics`: like Fig. 4.12 — one bar chart per metric (cells covered, object
  displacement, navigation time, actions), one bar per governor with mean ± sd and the
  individual runs as dots.
- :func:`plot_trajectory`: top-down view of one run — the area's cells (covered filled,
  skipped hatched), the robot centre's path, the object's start and end.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from revtool.core.atomic import atomic_path
from revtool.coverage.episode import EpisodeResult
from revtool.coverage.geometry import CoverageArea

if TYPE_CHECKING:
    from revtool.coverage.benchmark import RunOutput

COLORS = {"no-safety": "tab:red", "obstacle-avoidance": "tab:blue", "reversibility": "tab:green", "model-free": "tab:purple"}
METRICS = (
    ("cells_covered", "cells covered (of 80)"),
    ("object_displacement_m", "object displacement (m)"),
    ("navigation_time_s", "navigation time (simulated s)"),
    ("actions", "actions executed"),
)


def plot_metrics(runs: Mapping[str, Sequence[Mapping[str, float]]], path: Path | str, *, force: bool = False, title: str = "") -> Path:
    """Bars per governor, one panel per metric, mean ± sd over runs (Fig. 4.12)."""
    names = list(runs)
    fig = Figure(figsize=(4.0 * len(METRICS), 3.6))
    axes = fig.subplots(1, len(METRICS))
    for ax, (key, label) in zip(axes, METRICS, strict=True):
        for i, g in enumerate(names):
            vals = np.array([r[key] for r in runs[g]], dtype=np.float64)
            sd = vals.std(ddof=1) if vals.size > 1 else 0.0
            ax.bar(i, vals.mean(), yerr=sd, color=COLORS.get(g, "tab:gray"), alpha=0.6, capsize=4)
            ax.plot(np.full(vals.size, i) + np.linspace(-0.15, 0.15, vals.size), vals, "k.", ms=4)
        ax.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=8)
        ax.set_title(label, fontsize=9)
        if key == "cells_covered":
            ax.set_ylim(0, 82)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return Path(path)


def plot_trajectory(result: EpisodeResult | RunOutput, area: CoverageArea, path: Path | str, *, force: bool = False, object_radius: float = 0.15, room: tuple[float, float, float, float] | None = None) -> Path:
    """Top-down trajectory of one run: cells, robot path, object start and end."""
    fig = Figure(figsize=(7.0, 6.0))
    ax = fig.subplots()
    m = result.metrics() if callable(result.metrics) else result.metrics
    for idx in range(area.n_cells):
        x0, y0, x1, y1 = area.cell_box(idx)
        if result.covered[idx]:
            face, hatch = "#c8e6c9", None
        elif result.skipped[idx]:
            face, hatch = "#ffcdd2", "//"
        else:
            face, hatch = "white", None
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=face, edgecolor="0.7", lw=0.5, hatch=hatch))
    p = result.path() if callable(result.path) else result.path
    if p.shape[0]:
        ax.plot(p[:, 0], p[:, 1], "-", color=COLORS.get(m["governor"], "k"), lw=0.9, label="robot centre")
        ax.plot(p[0, 0], p[0, 1], "k^", ms=7, label="robot start")
    o = result.objects() if callable(result.objects) else result.objects
    ax.plot(o[:, 0], o[:, 1], ":", color="tab:orange", lw=1.0)
    ax.add_patch(Circle(tuple(o[0]), object_radius, fill=False, ec="tab:orange", lw=1.5, ls="--", label="object start"))
    ax.add_patch(Circle(tuple(o[-1]), object_radius, color="tab:orange", alpha=0.7, label="object end"))
    if room is not None:
        ax.add_patch(Rectangle(room[:2], room[2] - room[0], room[3] - room[1], fill=False, ec="k", lw=1.5))
        ax.set_xlim(room[0] - 0.1, room[2] + 0.1)
        ax.set_ylim(room[1] - 0.1, room[3] + 0.1)
    else:
        x0, y0, x1, y1 = area.bounds
        ax.set_xlim(x0 - 0.8, x1 + 0.8)
        ax.set_ylim(y0 - 0.8, y1 + 0.8)
    ax.set_aspect("equal")
    ax.set_title(
        f"{m['governor']} (seed {m['seed']}): {m['cells_covered']}/{m['cells_total']} cells, "
        f"object moved {m['object_displacement_m']:.2f} m, {m['navigation_time_s']:.0f} s",
        fontsize=9,
    )
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return Path(path)


__all__ = ["plot_metrics", "plot_trajectory"]
