"""A synthetic laser for the pair analysis' examples, tests and benchmark: a robot in an empty
rectangular room, its ranges computed analytically (ray / wall intersections)."""

from __future__ import annotations

import numpy as np


def room_scans(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, *, width: float = 12.0, height: float = 10.0,
               beams: int = 421, fov_deg: float = 210.0) -> np.ndarray:
    """(M, beams) laser ranges over ±fov/2 from poses inside the room [0, width] x [0, height].

    >>> room_scans(np.array([6.0]), np.array([5.0]), np.array([0.0]), beams=3, fov_deg=180.0).round(3).tolist()
    [[5.0, 6.0, 5.0]]
    """
    ang = np.deg2rad(np.linspace(-fov_deg / 2, fov_deg / 2, beams))
    th = np.asarray(yaw, dtype=np.float64)[:, None] + ang[None, :]
    dx, dy = np.cos(th), np.sin(th)
    xs = np.asarray(x, dtype=np.float64)[:, None]
    ys = np.asarray(y, dtype=np.float64)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 1e-12, (width - xs) / dx, np.where(dx < -1e-12, -xs / dx, np.inf))
        ty = np.where(dy > 1e-12, (height - ys) / dy, np.where(dy < -1e-12, -ys / dy, np.inf))
    return np.minimum(tx, ty)


__all__ = ["room_scans"]
