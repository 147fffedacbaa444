"""The coverage benchmark's fixed setup, read from the simulator's scenario file.

:func:`coverage_setup` turns a ``sim_logger`` scenario (default ``coverage-room-v1``) into
what the planner, the governors and the kinematic model need: the target area, the robot
footprint as discs, the object radius, the room rectangle, the start pose, the action set
and the nominal speeds. The scenario stays the one source of the geometry.

The footprint: the round compartment (disc 0, its centre is the rotation axis and the point
that covers cells) plus the passive-wheel compartment, a convex polygon in the scenario,
covered by ``2 × 2`` discs over its bounding box — a slight over-approximation, which errs
on the safe side for predictions ("would this action touch the object?").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from revtool.coverage.errors import CoverageError
from revtool.coverage.geometry import CoverageArea, Footprint

DEFAULT_SCENARIO = "coverage-room-v1"


@dataclass(frozen=True)
class CoverageSetup:
    scenario: str
    area: CoverageArea
    footprint: Footprint
    object_radius: float
    room: tuple[float, float, float, float]  # (xmin, ymin, xmax, ymax) of the room interior
    start: tuple[float, float, float]
    actions: dict[str, tuple[float, float]]
    reverse: dict[str, str]
    v: float  # m/s nominal translation speed
    w: float  # rad/s nominal turn rate

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "area": self.area.to_dict(),
            "footprint": [list(d) for d in self.footprint.discs],
            "object_radius": self.object_radius,
            "room": list(self.room),
            "start": list(self.start),
            "actions": {k: list(v) for k, v in self.actions.items()},
        }


def _compartment_discs(poly: tuple[tuple[float, float], ...], k: int = 2) -> list[tuple[float, float, float]]:
    p = np.asarray(poly, dtype=np.float64)
    (x0, y0), (x1, y1) = p.min(axis=0), p.max(axis=0)
    hx, hy = (x1 - x0) / k, (y1 - y0) / k
    r = math.hypot(hx, hy) / 2.0
    return [(x0 + (i + 0.5) * hx, y0 + (j + 0.5) * hy, r) for i in range(k) for j in range(k)]


def coverage_setup(scenario: str | Path = DEFAULT_SCENARIO) -> CoverageSetup:
    """The setup of a coverage scenario (it must define an ``[object]`` and an ``[area]``)."""
    from sim_logger.errors import SimError
    from sim_logger.scenario import load_scenario

    try:
        scn = load_scenario(scenario)
    except SimError as err:
        raise CoverageError(str(err)) from err
    if scn.area is None or scn.object is None:
        raise CoverageError(f"scenario {scn.id}: not a coverage scenario (needs [area] and [object])")
    a = scn.area
    nx, ny = round(a.width / a.cell), round(a.height / a.cell)
    area = CoverageArea(origin=(a.x, a.y), nx=nx, ny=ny, cell=a.cell)
    discs = [(0.0, 0.0, scn.robot.radius)]
    if scn.robot.compartment:
        discs += _compartment_discs(scn.robot.compartment)
    interior = np.asarray(scn.interior, dtype=np.float64)
    room = (*interior.min(axis=0).tolist(), *interior.max(axis=0).tolist())
    return CoverageSetup(
        scenario=scn.id,
        area=area,
        footprint=Footprint(tuple(discs)),
        object_radius=scn.object.radius,
        room=(room[0], room[1], room[2], room[3]),
        start=scn.start,
        actions={s.name: (s.trans, s.rot) for s in scn.actions},
        reverse=dict(scn.reverse),
        v=scn.robot.max_speed,
        w=scn.robot.max_turn_rate,
    )


def random_object_position(setup: CoverageSetup, rng: np.random.Generator, clearance: float = 0.05) -> tuple[float, float]:
    """A uniformly random object position inside the area, clear of the robot's start footprint.

    The object's disc lies fully inside the area ("the object is placed randomly inside the
    desired area", §4.2) and at least ``clearance`` from every disc of the robot at its start.
    """
    x0, y0, x1, y1 = setup.area.bounds
    r = setup.object_radius
    sx, sy, syaw = setup.start
    d = setup.footprint.array()
    c, s = math.cos(syaw), math.sin(syaw)
    wx = sx + c * d[:, 0] - s * d[:, 1]
    wy = sy + s * d[:, 0] + c * d[:, 1]
    for _ in range(10_000):
        x = float(rng.uniform(x0 + r, x1 - r))
        y = float(rng.uniform(y0 + r, y1 - r))
        if np.all(np.hypot(wx - x, wy - y) >= d[:, 2] + r + clearance):
            return x, y
    raise CoverageError("cannot place the object in the area clear of the robot")  # pragma: no cover


__all__ = ["DEFAULT_SCENARIO", "CoverageSetup", "coverage_setup", "random_object_position"]
