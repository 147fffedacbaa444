"""Differential-drive robots in pymunk, driven the way pymunk's top-down examples do.

The robot is a dynamic body (a circle, plus the Scitos G5's rear compartment polygon)
tied to a kinematic *control body* by a :class:`pymunk.PivotJoint` and a
:class:`pymunk.GearJoint`, both with ``max_bias = 0`` (no position correction) and a
bounded ``max_force``. The controller only sets the control body's velocity; the joints
drag the robot along with at most ``max_force``. In free space that force suffices to
reach the commanded velocity within one time step, so motion is exact; against a wall the
contact (a hard constraint) wins and the motors *stall* — the body never tunnels through
a wall, which setting the body's velocity directly would allow (App. A §III: "the motors
stall before the wheels slip").

The body's mass and moment are set explicitly, so its centre of gravity is the rotation
axis (the centre of the round body), as for both thesis robots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk

from sim_logger.scenario import RobotSpec

# Collision types and filter categories.
ROBOT = 1
WALL = 2
OBJECT = 3
CAT_ROBOT = 0b001
CAT_WORLD = 0b010
CAT_OBJECT = 0b100

# Headroom of the joints over what a full-speed start within one step needs. Much more
# would let the (iterative) solver's joints overpower wall contacts: a stronger pivot pushed
# the body into walls in tests. A rear compartment sweeping into a wall may therefore shove
# the robot aside a little (still a collision) instead of stalling the turn.
FORCE_HEADROOM = 1.5
GRIP_HEADROOM = 1.5


@dataclass
class Robot:
    body: pymunk.Body
    control: pymunk.Body
    shapes: tuple[pymunk.Shape, ...]
    pivot: pymunk.PivotJoint
    gear: pymunk.GearJoint
    spec: RobotSpec


def build_robot(space: pymunk.Space, spec: RobotSpec, pose: tuple[float, float, float], dt: float) -> Robot:
    """Add the robot, its control body and its drive joints to ``space`` at ``pose``."""
    moment = 0.5 * spec.mass * spec.radius**2
    body = pymunk.Body(mass=spec.mass, moment=moment)
    body.position = (pose[0], pose[1])
    body.angle = pose[2]
    shapes: list[pymunk.Shape] = [pymunk.Circle(body, spec.radius)]
    if spec.compartment:
        shapes.append(pymunk.Poly(body, list(spec.compartment)))
    for s in shapes:
        s.friction = spec.friction
        s.elasticity = 0.0
        s.collision_type = ROBOT
        s.filter = pymunk.ShapeFilter(categories=CAT_ROBOT)
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    control.position = body.position
    control.angle = body.angle
    pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
    pivot.max_bias = 0.0  # velocity control only: no position correction
    pivot.max_force = GRIP_HEADROOM * spec.mass * spec.max_speed / dt
    gear = pymunk.GearJoint(control, body, 0.0, 1.0)
    gear.max_bias = 0.0
    gear.max_force = FORCE_HEADROOM * moment * spec.max_turn_rate / dt
    space.add(body, *shapes, control, pivot, gear)
    return Robot(body, control, tuple(shapes), pivot, gear, spec)


def build_movable_object(space: pymunk.Space, x: float, y: float, radius: float, mass: float, mu: float
                         ) -> pymunk.Body:
    """A round object that slides with floor friction when pushed.

    As in pymunk's top-down examples, floor friction is a pivot joint (linear) and a gear
    joint (angular) to the static body with ``max_bias = 0`` and ``max_force`` = the
    Coulomb friction force ``mu * m * g`` (torque ``2/3 * mu * m * g * r`` for a disc).
    """
    moment = 0.5 * mass * radius**2
    body = pymunk.Body(mass=mass, moment=moment)
    body.position = (x, y)
    shape = pymunk.Circle(body, radius)
    shape.friction = 0.5
    shape.elasticity = 0.0
    shape.collision_type = OBJECT
    shape.filter = pymunk.ShapeFilter(categories=CAT_OBJECT)
    friction = mu * mass * 9.81
    pivot = pymunk.PivotJoint(space.static_body, body, (0.0, 0.0), (0.0, 0.0))
    pivot.max_bias = 0.0
    pivot.max_force = friction
    gear = pymunk.GearJoint(space.static_body, body, 0.0, 1.0)
    gear.max_bias = 0.0
    gear.max_force = 2.0 / 3.0 * friction * radius
    space.add(body, shape, pivot, gear)
    return body


def footprint_radius(spec: RobotSpec) -> float:
    """Distance from the rotation axis to the farthest point of the body."""
    far = max((math.hypot(x, y) for x, y in spec.compartment), default=0.0)
    return max(spec.radius, far)


__all__ = [
    "CAT_OBJECT",
    "CAT_ROBOT",
    "CAT_WORLD",
    "OBJECT",
    "ROBOT",
    "WALL",
    "Robot",
    "build_movable_object",
    "build_robot",
    "footprint_radius",
]
