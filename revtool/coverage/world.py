"""What the coverage benchmark needs from a world: the pose, the object, one action at a time.

:class:`CoverageWorld` is the protocol the episode loop drives. Two implementations:
:class:`revtool.coverage.kinematics.KinematicWorld` (ideal kinematics with quasi-static
pushing, the benchmark's internal model, also used by fast tests) and
:class:`revtool.coverage.simworld.SimWorld` (the ``coverage-room-v1`` physics simulator of
:mod:`sim_logger`, the one the benchmark reports).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from revtool.coverage.geometry import CoverageArea, Footprint
from revtool.coverage.setup import CoverageSetup


@dataclass(frozen=True)
class StepRecord:
    """One executed action: what the episode loop records and logs."""

    action: str
    start_ns: int
    end_ns: int
    pose_before: tuple[float, float, float]
    pose_after: tuple[float, float, float]
    object_before: tuple[float, float]
    object_after: tuple[float, float]
    collision: bool = False
    # Robot-centre positions passed during the step (K, 2), first = before, last = after.
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    # World-specific details for the run log (simulator: scan, odometry, stall flags).
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9


class CoverageWorld(Protocol):
    """A world the coverage benchmark can drive."""

    scenario: str
    setup: CoverageSetup
    area: CoverageArea
    footprint: Footprint
    object_radius: float
    actions: dict[str, tuple[float, float]]

    def pose(self) -> tuple[float, float, float]: ...

    def object_position(self) -> tuple[float, float]: ...

    def time_ns(self) -> int: ...

    def step(self, action: str) -> StepRecord: ...


__all__ = ["CoverageWorld", "StepRecord"]
