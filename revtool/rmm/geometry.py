"""The scenario geometry the RMM needs: radii, room, action set, actuation noise.

Read from the simulator's scenario (``sim_logger.scenario.load_scenario``, the one source
of the geometry): the robot is modelled as its round compartment (a disc of
``robot.radius``; the Scitos G5's rear passive-wheel compartment is left out of the
analytic contact model, see docs/cycles.md), the object as a disc, the room as the
bounding rectangle of the scenario's interior polygon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from revtool.core.errors import ModelError
from revtool.core.steptable import Action, ActionSet
from revtool.rmm.dynamics import Room

DEFAULT_SCENARIO = "coverage-room-v1"


@dataclass(frozen=True)
class Geometry:
    """What the world model knows about a coverage scenario."""

    scenario: str
    robot_radius: float
    object_radius: float
    room: Room
    action_set: ActionSet
    # Per action: (relative std of the commanded magnitude, absolute std) — the scenario's
    # actuation noise, used by the nominal outcome model.
    trans_std: tuple[float, float] = (0.0, 0.0)
    rot_std: tuple[float, float] = (0.0, 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "robot_radius": self.robot_radius,
            "object_radius": self.object_radius,
            "room": [self.room.xmin, self.room.ymin, self.room.xmax, self.room.ymax],
            "action_set": self.action_set.to_dict(),
            "trans_std": list(self.trans_std),
            "rot_std": list(self.rot_std),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Geometry:
        try:
            room = Room(*(float(v) for v in d["room"]))
            return cls(
                scenario=str(d["scenario"]),
                robot_radius=float(d["robot_radius"]),
                object_radius=float(d["object_radius"]),
                room=room,
                action_set=ActionSet.from_dict(d["action_set"]),
                trans_std=(float(d["trans_std"][0]), float(d["trans_std"][1])),
                rot_std=(float(d["rot_std"][0]), float(d["rot_std"][1])),
            )
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise ModelError(f"geometry: malformed description ({err})") from err


def load_geometry(scenario: str | Path = DEFAULT_SCENARIO) -> Geometry:
    """The RMM geometry of a simulator scenario (id or TOML path)."""
    from sim_logger.errors import SimError
    from sim_logger.scenario import load_scenario

    try:
        scn = load_scenario(scenario)
    except SimError as err:
        raise ModelError(str(err)) from err
    if scn.object is None:
        raise ModelError(f"scenario {scn.id}: has no movable [object]; the RMM needs one")
    xs = [p[0] for p in scn.interior]
    ys = [p[1] for p in scn.interior]
    actions = ActionSet(tuple(Action(a.name, (float(a.trans), float(a.rot))) for a in scn.actions), dict(scn.reverse))
    for a in actions.actions:
        if a.vec[0] != 0.0 and a.vec[1] != 0.0:
            raise ModelError(f"scenario {scn.id}: action {a.name!r} both translates and rotates; the RMM needs pure actions")
    return Geometry(
        scenario=scn.id,
        robot_radius=float(scn.robot.radius),
        object_radius=float(scn.object.radius),
        room=Room(min(xs), min(ys), max(xs), max(ys)),
        action_set=actions,
        trans_std=(float(scn.noise.trans_std), float(scn.noise.trans_abs_std)),
        rot_std=(float(scn.noise.rot_std), float(scn.noise.rot_abs_std)),
    )


def rotation_order(action_set: ActionSet) -> int:
    """n such that every rotation is a multiple of 2π/n (the heading lattice), 1 without rotations."""
    rots = [abs(a.vec[1]) for a in action_set.actions if a.vec[1] != 0.0]
    if not rots:
        return 1
    base = min(rots)
    n = round(2.0 * math.pi / base)
    if n < 1 or abs(n * base - 2.0 * math.pi) > 1e-9 or any(abs(r / base - round(r / base)) > 1e-9 for r in rots):
        raise ModelError(f"rotations {sorted(rots)} rad are not multiples of 2π/n; the cycle search needs a heading lattice")
    return n


__all__ = ["DEFAULT_SCENARIO", "Geometry", "load_geometry", "rotation_order"]
