"""Coverage metrics of one run (thesis §4.2, Fig. 4.12).

Covered cells: a cell counts as covered when the centre of the robot's round compartment
enters it (the thesis' definition, §4.2 "Technical Details"): the centre's path, a polyline
through every recorded centre position, must pass through the cell's open interior —
touching an edge or a corner does not count. The robot's body sweeping over a cell's centre
without its own centre entering the cell does not count either.

Object displacement: Euclidean distance between the object's final and initial positions
(m). Navigation time: simulated seconds from the first action's start to the last one's end.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from revtool.coverage.geometry import CoverageArea, segments_hit_box

_EPS = 1e-9  # open interior: shrink each cell by this much


def covered_cells(area: CoverageArea, path_xy: np.ndarray) -> np.ndarray:
    """(n_cells,) bool: cells whose interior the polyline ``path_xy`` (K, 2) enters."""
    p = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    out = np.zeros(area.n_cells, dtype=bool)
    if p.shape[0] == 0:
        return out
    if p.shape[0] == 1:
        p = np.vstack([p, p])
    p0, p1 = p[:-1], p[1:]
    # Only the cells near the path's bounding box can be hit.
    x0, y0 = area.origin
    lo = np.floor((p.min(axis=0) - (x0, y0)) / area.cell).astype(int) - 1
    hi = np.floor((p.max(axis=0) - (x0, y0)) / area.cell).astype(int) + 1
    cols = np.arange(max(lo[0], 0), min(hi[0], area.nx - 1) + 1)
    rows = np.arange(max(lo[1], 0), min(hi[1], area.ny - 1) + 1)
    if cols.size == 0 or rows.size == 0:
        return out
    cc, rr = np.meshgrid(cols, rows)
    idx = (rr * area.nx + cc).ravel()
    bx0 = x0 + cc.ravel() * area.cell + _EPS
    by0 = y0 + rr.ravel() * area.cell + _EPS
    box = (bx0[:, None], by0[:, None], bx0[:, None] + area.cell - 2 * _EPS, by0[:, None] + area.cell - 2 * _EPS)
    hit = segments_hit_box(p0[None, :, :], p1[None, :, :], box)  # (cells, segments)
    out[idx] = hit.any(axis=1)
    return out


def new_cells(area: CoverageArea, path_xy: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """Indices of cells the path enters that ``covered`` does not hold yet."""
    return np.flatnonzero(covered_cells(area, path_xy) & ~covered)


def displacement(start: Sequence[float], end: Sequence[float]) -> float:
    """Distance between the object's final and initial positions (m)."""
    return float(np.hypot(end[0] - start[0], end[1] - start[1]))


def summarize(values: np.ndarray) -> dict[str, float]:
    """Mean, sample standard deviation (ddof=1; 0 for one value), min and max."""
    v = np.asarray(values, dtype=np.float64)
    return {
        "mean": float(v.mean()),
        "sd": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "min": float(v.min()),
        "max": float(v.max()),
    }


__all__ = ["covered_cells", "displacement", "new_cells", "summarize"]
