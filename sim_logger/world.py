"""The simulated world: one scenario in a pymunk space, stepped at a fixed time step.

:class:`World` executes discrete actions ``[m_trans, m_rot]`` the way the thesis robots
did (App. A §III; docs/design.md, 'Data contract'): velocity control until the target delta is reached; when the
body is blocked the motors stall, the command *times out and reports success*, and the
wheel odometry advances as if the motion had completed. The ground-truth collision flag is
for evaluation only.

Execution of one action:

1. Actuation noise turns the command into the executed target (``odom_delta``): each
   non-zero component ``c`` becomes ``c * (1 + N(0, rel_std)) + N(0, abs_std)``.
2. Translation, then rotation (a combined action runs its two phases in that order).
   Each time step the controller sets the control body's velocity to
   ``min(max_speed, remaining / dt)`` along the robot's heading (or the turn rate), so the
   motion lands on the target; progress is measured like wheel encoders, along the heading.
3. A step whose solved velocity is below ``stall_fraction`` of the command is a stalled
   step; ``stall_steps`` of them in a row, or ``timeout_factor`` times the nominal duration,
   end the phase as timed out ("stalled").
4. ``collision`` is set when an obstacle (wall, furniture or the movable object) pushed
   back on the robot while the robot's commanded motion drove into it — touching a wall
   while backing away or turning on the spot (Khepera) is not a collision.

Determinism: one :class:`numpy.random.Generator` per world, seeded by
``numpy.random.SeedSequence(seed)``, draws all actuation and sensing noise in a fixed
order; the space is rebuilt on every :meth:`World.reset`. The same seed and calls give
bit-identical results in any process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pymunk

from sim_logger.errors import SimError
from sim_logger.robots import (
    CAT_ROBOT,
    OBJECT,
    ROBOT,
    WALL,
    Robot,
    build_movable_object,
    build_robot,
    footprint_radius,
)
from sim_logger.scenario import ActionSpec, Scenario, load_scenario, point_in_polygon
from sim_logger.sensors import RayCaster, scan_pymunk

NS = 1_000_000_000
_TOL = 1e-12
# A solved velocity short of the command by more than this fraction of the top speed means
# an obstacle resisted the motion (free motion tracks the command exactly).
RESIST_FRACTION = 0.05
# At most this many zero-command steps after a motion to settle contacts.
SETTLE_STEPS = 3
# An overlap deeper than this many collision slops after a motion means the body hit something.
OVERLAP_FACTOR = 2.0

Pose = tuple[float, float, float]


def wrap_angle(a: float) -> float:
    """Angle in (-pi, pi] (the simulator's own: sim_logger imports no revtool model code, whose own
    vectorised one is ``revtool.core.angles.wrap_angle``; the logs' bytes depend on this form)."""
    return math.atan2(math.sin(a), math.cos(a))


def reward_appb(collision: bool, completed: float) -> float:
    """App. B reward: +completed fraction without collision; on a collision negative,
    proportional to the unfinished part of the motion (at least 0.05, so every collision
    is penalised)."""
    if not collision:
        return float(completed)
    return -max(1.0 - float(completed), 0.05)


REWARD_DEFINITIONS: dict[str, str] = {
    "appB": "App. B §3.6 (logged in ActionStep.reward): +completed fraction of the commanded motion "
            "without collision; with a collision -max(1 - completed, 0.05), i.e. negative and proportional "
            "to the unfinished part of the motion",
    "appA": "App. A §III: (|w1| + |w2|)/100 without collision (w1, w2 = wheel travel of the step), -5 with a "
            "collision; computable from ActionStep.odom_delta and collision",
}


@dataclass(frozen=True)
class StepResult:
    """What one executed action did (ground truth and what the robot's odometry saw)."""

    action: str  # action label ("" for a continuous motion)
    action_id: int  # index into the scenario's actions (-1 for a continuous motion)
    command: tuple[float, float]  # commanded [m_trans (m), m_rot (rad)]
    odom_delta: tuple[float, float]  # wheel odometry: the executed target, also on a stall
    achieved_delta: tuple[float, float]  # ground truth in the start pose's frame
    pose_before: Pose  # ground truth (x, y, yaw)
    pose_after: Pose
    collision: bool
    stalled: bool
    completed: float  # fraction of the executed target achieved, 0..1
    reward: float  # App. B reward (see reward_appb)
    t_start_ns: int  # simulation clock
    t_end_ns: int
    physics_steps: int
    object_before: tuple[float, float] | None = None
    object_after: tuple[float, float] | None = None
    cmd_vel: tuple[tuple[int, float, float], ...] = field(default=())  # (t_ns, v, w) at each change

    @property
    def object_displacement(self) -> float:
        if self.object_before is None or self.object_after is None:
            return 0.0
        return math.hypot(self.object_after[0] - self.object_before[0], self.object_after[1] - self.object_before[1])


class World:
    """A scenario's world. ``World("khepera-triangle-v1", seed=1)``.

    Attributes after construction: ``scenario``, ``t_ns`` (simulation clock), ``pose``,
    ``odom_pose``, ``object_position``; methods :meth:`reset`, :meth:`execute`,
    :meth:`scan`, :meth:`place_object`, :meth:`set_pose`.
    """

    def __init__(self, scenario: Scenario | str, seed: int = 0, *, record_cmd_vel: bool = True) -> None:
        self.scenario = load_scenario(scenario)
        self.caster = RayCaster(self.scenario)
        self._footprint = footprint_radius(self.scenario.robot)
        self._action_ids = {a.name: i for i, a in enumerate(self.scenario.actions)}
        self.record_cmd_vel = record_cmd_vel
        self.dt = self.scenario.physics.dt
        self.dt_ns = round(self.dt * NS)
        self.reset(seed)

    # -- construction -------------------------------------------------------------

    def reset(self, seed: int | None = None, *, pose: Pose | None = None,
              object_position: tuple[float, float] | None = None) -> None:
        """Rebuild the world at the start pose (or ``pose``); reseed when ``seed`` is given."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
                raise SimError(f"seed: must be a non-negative integer, got {seed!r}")
            self.seed = int(seed)
            self.rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed)))
        sc = self.scenario
        ph = sc.physics
        space = pymunk.Space()
        space.iterations = ph.iterations
        space.collision_slop = ph.collision_slop
        # Resolve 90 % of an overlap per time step (pymunk's default is 10 % per 1/60 s):
        # with large time steps a stalled body would otherwise rest inside the wall.
        space.collision_bias = 0.1 ** (1.0 / self.dt)
        space.gravity = (0.0, 0.0)
        self.space = space
        self._add_walls()
        start = pose if pose is not None else sc.start
        if self.caster.clearance(start[0], start[1]) < sc.robot.radius - ph.collision_slop:
            raise SimError(f"{sc.id}: start pose ({start[0]}, {start[1]}) puts the robot into a wall or furniture")
        self.robot: Robot = build_robot(space, sc.robot, start, self.dt)
        self.object_body: pymunk.Body | None = None
        if sc.object is not None:
            o = sc.object
            x, y = object_position if object_position is not None else (o.x, o.y)
            self.object_body = build_movable_object(space, x, y, o.radius, o.mass, o.friction_coefficient)
        # Walls and furniture are static: that they resisted the command shows in the solved
        # velocity (see _phase). The movable object gives way, so its contacts are watched.
        space.on_collision(ROBOT, OBJECT, post_solve=self._on_contact)
        self._scan_filter = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ CAT_ROBOT)
        self._impulse_eps = 1e-3 * sc.robot.mass * sc.robot.max_speed * self.dt
        self._cmd_v = 0.0
        self._cmd_w = 0.0
        self._collided = False
        self.t_ns = 0
        self.odom_pose: Pose = (0.0, 0.0, 0.0)
        self._cmd_changes: list[tuple[int, float, float]] = []
        self._last_cmd = (0.0, 0.0)

    def _add_walls(self) -> None:
        """Wall slabs outside the interior polygon (CCW) plus static furniture."""
        sc = self.scenario
        sb = self.space.static_body
        pts = np.asarray(sc.interior, dtype=float)
        n = len(pts)
        th = sc.wall_thickness
        shapes: list[pymunk.Shape] = []
        for i in range(n):
            a, b = pts[i], pts[(i + 1) % n]
            e = b - a
            length = float(np.hypot(*e))
            eh = e / length
            out = np.array([eh[1], -eh[0]])  # right of a CCW edge = outside
            prev_e = pts[i] - pts[i - 1]
            next_e = pts[(i + 2) % n] - pts[(i + 1) % n]
            # Extend the slab past convex corners so neighbouring slabs overlap (no gaps).
            ext_a = th if (prev_e[0] * e[1] - prev_e[1] * e[0]) >= 0 else 0.0
            ext_b = th if (e[0] * next_e[1] - e[1] * next_e[0]) >= 0 else 0.0
            a2, b2 = a - eh * ext_a, b + eh * ext_b
            quad = [tuple(a2), tuple(b2), tuple(b2 + out * th), tuple(a2 + out * th)]
            shapes.append(pymunk.Poly(sb, quad))
        for o in sc.obstacles:
            if o.polygon:
                shapes.append(pymunk.Poly(sb, list(o.polygon)))
            elif o.circle is not None:
                shapes.append(pymunk.Circle(sb, o.circle[2], (o.circle[0], o.circle[1])))
        for s in shapes:
            s.friction = 0.5
            s.elasticity = 0.0
            s.collision_type = WALL
        self.space.add(*shapes)

    # -- contact -------------------------------------------------------------------

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        """Robot touching the movable object: a collision when it drove into the object."""
        v, w = self._cmd_v, self._cmd_w
        if self._collided or (v == 0.0 and w == 0.0):
            return
        sa, sb = arbiter.shapes
        robot_is_a = sa.collision_type == ROBOT
        own = sa if robot_is_a else sb
        if v == 0.0 and own is self.robot.shapes[0]:
            return  # the round body turning on the spot only slides along what it touches
        if arbiter.total_impulse.length <= self._impulse_eps:
            return
        n = arbiter.normal  # from shape a to shape b
        sign = 1.0 if robot_is_a else -1.0
        body = self.robot.body
        c, s = math.cos(body.angle), math.sin(body.angle)
        vx, vy = c * v, s * v
        if w == 0.0:
            if sign * (vx * n.x + vy * n.y) > 1e-12:
                self._collided = True
            return
        bp = body.position
        for p in arbiter.contact_point_set.points:
            q = p.point_a if robot_is_a else p.point_b
            rx, ry = q.x - bp.x, q.y - bp.y
            if sign * ((vx - w * ry) * n.x + (vy + w * rx) * n.y) > 1e-12:
                self._collided = True
                return

    def _near_something(self) -> bool:
        p = self.robot.body.position
        extra = None
        if self.object_body is not None and self.scenario.object is not None:
            q = self.object_body.position
            extra = (q.x, q.y, self.scenario.object.radius)
        return self.caster.clearance(p.x, p.y, extra) <= self._footprint + 4 * self.scenario.physics.collision_slop

    def _penetration(self) -> float:
        """Deepest overlap of the robot with anything it touches (0 when apart)."""
        depth = [0.0]

        def visit(arb: pymunk.Arbiter) -> None:
            for p in arb.contact_point_set.points:
                if -p.distance > depth[0]:
                    depth[0] = -p.distance

        self.robot.body.each_arbiter(visit)
        return depth[0]

    # -- state ---------------------------------------------------------------------

    @property
    def pose(self) -> Pose:
        """Ground-truth pose (x, y, yaw in (-pi, pi])."""
        b = self.robot.body
        p = b.position  # one read: each makes a Vec2d through cffi
        return (float(p.x), float(p.y), wrap_angle(float(b.angle)))

    @property
    def object_position(self) -> tuple[float, float] | None:
        if self.object_body is None:
            return None
        p = self.object_body.position
        return (float(p.x), float(p.y))

    def inside(self, pose: Pose | None = None) -> bool:
        """Whether the robot's centre is in the walls' interior and outside all furniture."""
        x, y, _ = self.pose if pose is None else pose
        if not bool(point_in_polygon(x, y, self.scenario.interior)):
            return False
        for o in self.scenario.obstacles:
            if o.polygon and bool(point_in_polygon(x, y, o.polygon)):
                return False
            if o.circle is not None and math.hypot(x - o.circle[0], y - o.circle[1]) < o.circle[2]:
                return False
        return True

    def place_object(self, x: float, y: float) -> None:
        """Move the movable object to ``(x, y)`` (at rest). Scenarios without one raise SimError."""
        if self.object_body is None:
            raise SimError(f"{self.scenario.id}: has no movable object")
        if not bool(point_in_polygon(x, y, self.scenario.interior)):
            raise SimError(f"object position ({x}, {y}) is outside the room of {self.scenario.id}")
        self.object_body.position = (x, y)
        self.object_body.velocity = (0.0, 0.0)
        self.object_body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.object_body)

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Teleport the robot (at rest) to a ground-truth pose."""
        for b in (self.robot.body, self.robot.control):
            b.position = (x, y)
            b.angle = yaw
            b.velocity = (0.0, 0.0)
            b.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.robot.body)

    # -- sensing -------------------------------------------------------------------

    def true_distances(self) -> np.ndarray:
        x, y, yaw = self.pose
        extra = None
        if self.object_body is not None and self.scenario.object is not None:
            p = self.object_body.position
            extra = (float(p.x), float(p.y), self.scenario.object.radius)
        return self.caster.distances(x, y, yaw, extra)

    def scan(self, *, noise: bool = True) -> np.ndarray:
        """Range readings in metres (REP 117: +inf = no return), with sensing noise."""
        b = self.robot.body
        p = b.position
        extra = None
        if self.object_body is not None and self.scenario.object is not None:
            q = self.object_body.position
            extra = (float(q.x), float(q.y), self.scenario.object.radius)
        return self.caster.cast(float(p.x), float(p.y), float(b.angle), extra,
                                self.rng if noise else None, self.scenario.noise.range_std)

    def scan_reference(self) -> np.ndarray:
        """Noise-free readings by pymunk segment queries (the reference for :meth:`scan`)."""
        x, y, yaw = self.pose
        d = scan_pymunk(self.space, self.scenario, x, y, yaw, self._scan_filter)
        return self.caster.ranges(d)

    # -- acting --------------------------------------------------------------------

    def _resolve(self, action: str | int | ActionSpec | tuple[float, float] | np.ndarray) -> tuple[str, int, float, float]:
        sc = self.scenario
        if isinstance(action, str) and action in self._action_ids:
            i = self._action_ids[action]
            a = sc.actions[i]
            return a.name, i, a.trans, a.rot
        if isinstance(action, ActionSpec):
            return action.name, sc.action_names.index(action.name), action.trans, action.rot
        if isinstance(action, str):
            a = sc.action(action)  # raises, naming the valid actions
            return a.name, sc.action_names.index(a.name), a.trans, a.rot
        if isinstance(action, int | np.integer) and not isinstance(action, bool):
            if not 0 <= int(action) < len(sc.actions):
                raise SimError(f"action id {action} out of range 0..{len(sc.actions) - 1}")
            a = sc.actions[int(action)]
            return a.name, int(action), a.trans, a.rot
        vec = np.asarray(action, dtype=float).reshape(-1)
        if vec.shape != (2,) or not np.all(np.isfinite(vec)):
            raise SimError(f"action vector must be [m_trans, m_rot] (finite), got {action!r}")
        return "", -1, float(vec[0]), float(vec[1])

    def _set_cmd(self, v: float, w: float, c: float, s: float) -> None:
        """Command body velocity ``v`` along heading ``(c, s)`` and turn rate ``w``."""
        self.robot.control.velocity = (c * v, s * v)
        self.robot.control.angular_velocity = w
        self._cmd_v, self._cmd_w = v, w
        if self.record_cmd_vel and (v, w) != self._last_cmd:
            self._cmd_changes.append((self.t_ns, v, w))
            self._last_cmd = (v, w)

    def command(self, v: float, w: float) -> None:
        """Command speed ``v`` (m/s along the current heading) and turn rate ``w`` (rad/s).

        For callers that run their own control loop and step :attr:`space` themselves (the
        robot-style recorder, :mod:`sim_logger.robot_style`); :meth:`execute` does not use it.
        """
        a = self.robot.body.angle
        self._set_cmd(v, w, math.cos(a), math.sin(a))

    def take_object_contact(self) -> bool:
        """Whether the robot drove into the movable object since the last call (then cleared)."""
        hit = self._collided
        self._collided = False
        return hit

    def _phase(self, target: float, rotate: bool) -> tuple[float, bool, int]:
        """Drive one component to ``target``; return (progress, timed_out, physics steps).

        Chipmunk integrates positions with the velocity solved in the previous step, so the
        motion of the coming step (``inflight``) is already known when the command is chosen;
        the command covers the rest, which makes free motion land exactly on the target.
        """
        spec = self.scenario.robot
        ph = self.scenario.physics
        dt = self.dt
        dt_ns = self.dt_ns
        space = self.space
        vmax = spec.max_turn_rate if rotate else spec.max_speed
        nominal = math.ceil(abs(target) / (vmax * dt)) + 1
        limit = math.ceil(nominal * ph.timeout_factor) + 1
        stall_v = ph.stall_fraction
        stall_steps = ph.stall_steps
        body = self.robot.body
        tol = _TOL * max(1.0, abs(target))
        progress = 0.0
        stalls = 0
        steps = 0
        timed_out = True
        direction = 1.0 if target > 0.0 else -1.0
        resist_tol = RESIST_FRACTION * vmax
        push_tol = RESIST_FRACTION * spec.max_speed
        for _ in range(limit):
            a0 = body.angle
            c, s = math.cos(a0), math.sin(a0)
            if rotate:
                inflight = body.angular_velocity * dt
            else:
                vel = body.velocity
                inflight = (vel.x * c + vel.y * s) * dt
                p0 = body.position
            rem = target - (progress + inflight)
            cmd = 0.0 if abs(rem) <= tol else math.copysign(min(vmax, abs(rem) / dt), rem)
            if rotate:
                self._set_cmd(0.0, cmd, c, s)
            else:
                self._set_cmd(cmd, 0.0, c, s)
            space.step(dt)
            self.t_ns += dt_ns
            steps += 1
            v1 = body.velocity
            if rotate:
                progress += body.angle - a0
                solved = body.angular_velocity
                # Pushed off the spot while turning (the compartment swept into something).
                pushed = v1.x * v1.x + v1.y * v1.y > push_tol * push_tol
            else:
                p1 = body.position
                progress += (p1.x - p0.x) * c + (p1.y - p0.y) * s
                a1 = body.angle
                c1, s1 = math.cos(a1), math.sin(a1)
                solved = v1.x * c1 + v1.y * s1
                pushed = abs(v1.y * c1 - v1.x * s1) > push_tol
            # An obstacle resisted the commanded motion: a collision (ground truth).
            if pushed or (cmd - solved) * direction > resist_tol:
                self._collided = True
            if cmd == 0.0:
                timed_out = False
                break
            if (solved if cmd > 0.0 else -solved) < stall_v * abs(cmd):
                stalls += 1
                if stalls >= stall_steps:
                    break
            else:
                stalls = 0
        # Stop, and let contacts push the body out of any overlap the last step left
        # (free motion ends at rest already: no extra step then).
        still_v = 1e-6 * spec.max_speed
        still_w = 1e-6 * spec.max_turn_rate
        deep = OVERLAP_FACTOR * self.scenario.physics.collision_slop + 1e-9
        for _ in range(SETTLE_STEPS):
            # Chipmunk pushes overlaps apart through bias velocities that body.velocity does
            # not show, so look at the contacts themselves (only when something is near).
            overlap = self._penetration() if self._near_something() else 0.0
            if overlap > deep:
                self._collided = True  # the last step drove the body into something
            v1 = body.velocity
            if (overlap <= deep and v1.x * v1.x + v1.y * v1.y <= still_v * still_v
                    and abs(body.angular_velocity) <= still_w):
                break
            a0 = body.angle
            p0 = body.position
            c, s = math.cos(a0), math.sin(a0)
            self._set_cmd(0.0, 0.0, c, s)
            space.step(dt)
            self.t_ns += dt_ns
            steps += 1
            if rotate:
                progress += body.angle - a0
            else:
                p1 = body.position
                progress += (p1.x - p0.x) * c + (p1.y - p0.y) * s
        return progress, timed_out, steps

    def _noisy(self, value: float, rel: float, absolute: float) -> float:
        if value == 0.0:
            return 0.0
        if rel > 0.0:
            value *= 1.0 + float(self.rng.normal(0.0, rel))
        if absolute > 0.0:
            value += float(self.rng.normal(0.0, absolute))
        return value

    def execute(self, action: str | int | ActionSpec | tuple[float, float] | np.ndarray) -> StepResult:
        """Execute one action (a label, an index, or a vector ``[m_trans, m_rot]``)."""
        name, aid, m_trans, m_rot = self._resolve(action)
        nz = self.scenario.noise
        exec_t = self._noisy(m_trans, nz.trans_std, nz.trans_abs_std)
        exec_r = self._noisy(m_rot, nz.rot_std, nz.rot_abs_std)
        body = self.robot.body
        t0 = self.t_ns
        x0, y0, a0 = float(body.position.x), float(body.position.y), float(body.angle)
        obj0 = self.object_position
        self._collided = False
        self._cmd_changes = []
        steps = 0
        stalled = False
        done_t = done_r = 0.0
        if exec_t != 0.0:
            done_t, to, n = self._phase(exec_t, rotate=False)
            stalled |= to
            steps += n
        if exec_r != 0.0:
            done_r, to, n = self._phase(exec_r, rotate=True)
            stalled |= to
            steps += n
        if steps == 0:  # a zero action still takes one time step
            self._set_cmd(0.0, 0.0, 1.0, 0.0)
            self.space.step(self.dt)
            self.t_ns += self.dt_ns
            steps = 1
        x1, y1, a1 = float(body.position.x), float(body.position.y), float(body.angle)
        h0 = (math.cos(a0), math.sin(a0))
        achieved = ((x1 - x0) * h0[0] + (y1 - y0) * h0[1], a1 - a0)
        fractions = [d / e for d, e in ((done_t, exec_t), (done_r, exec_r)) if e != 0.0]
        completed = min(max(min(fractions), 0.0), 1.0) if fractions else 1.0
        collision = self._collided
        # Wheel odometry: the executed target, "as if the command had completed".
        ox, oy, oyaw = self.odom_pose
        ox += exec_t * math.cos(oyaw)
        oy += exec_t * math.sin(oyaw)
        self.odom_pose = (ox, oy, wrap_angle(oyaw + exec_r))
        return StepResult(
            action=name,
            action_id=aid,
            command=(m_trans, m_rot),
            odom_delta=(exec_t, exec_r),
            achieved_delta=achieved,
            pose_before=(x0, y0, wrap_angle(a0)),
            pose_after=(x1, y1, wrap_angle(a1)),
            collision=collision,
            stalled=stalled,
            completed=completed,
            reward=reward_appb(collision, completed),
            t_start_ns=t0,
            t_end_ns=self.t_ns,
            physics_steps=steps,
            object_before=obj0,
            object_after=self.object_position,
            cmd_vel=tuple(self._cmd_changes),
        )


__all__ = ["REWARD_DEFINITIONS", "StepResult", "World", "reward_appb", "wrap_angle"]
