"""Angles: the one ``wrap_angle`` of revtool.

All revtool code (the RMM's dynamics and cycle search, the coverage kinematics, the safety
module's bearing predicate) wraps angles with :func:`wrap_angle`, vectorised, into
[-π, π). The simulator has its own scalar ``sim_logger.world.wrap_angle`` (``atan2`` form,
(-π, π]) because sim_logger keeps its own angle code and its logs' bytes depend on that form;
revtool code that writes simulator-style logs (``revtool.coverage.runlog``) uses the
simulator's, so its logs match the simulator's.

>>> import numpy as np
>>> wrap_angle(np.array([0.0, 3 * np.pi / 2, -np.pi, np.pi])).round(6).tolist()
[0.0, -1.570796, -3.141593, -3.141593]
"""

from __future__ import annotations

import numpy as np


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angle(s) wrapped to [-π, π)."""
    return (np.asarray(a, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi


__all__ = ["wrap_angle"]
