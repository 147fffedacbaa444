"""Robot-style recording (docs/collect.md, 'Robot-style logs'): a simulated run logged the way a ROS robot logs it.

``revtool collect --style robot`` (``sim_logger.run(..., style="robot")``) runs the same
scenario and movement pattern as a revtool log, but writes only what a robot's bag holds:

=====================  ===============================================  ===========================
topic                  type                                             rate
=====================  ===============================================  ===========================
``/cmd_vel``           ``geometry_msgs/msg/Twist``                      20 Hz, always (0 when still)
``/odom``, ``/tf``     ``nav_msgs/msg/Odometry``, ``tf2_msgs/msg/TFMessage``  50 Hz (odom -> base_link)
``/scan``              ``sensor_msgs/msg/LaserScan``                    10 Hz, asynchronous with the steps
``/hazard_detection``  ``irobot_create_msgs/msg/HazardDetectionVector`` 20 Hz (``bumper=True``)
``/ground_truth``      ``nav_msgs/msg/Odometry``                        10 Hz, simulator pose (map frame): for scoring only
``/tf_static``         ``tf2_msgs/msg/TFMessage``                       once: map -> odom, base_link -> scan frame, bump_*
=====================  ===============================================  ===========================

No ``/revtool/action`` and no ``/revtool/run`` topic: the run info (scenario, seed,
pattern, the commanded action set) is kept in the MCAP metadata record ``revtool`` only,
which revtool's reader does not use for steps. Time stamps are the simulation clock.

How a run is driven (physics at 100 Hz):

- **Velocity controller** (20 Hz): a discrete action ``[m_trans, m_rot]`` runs as a
  translation phase, then a rotation phase. Each control tick publishes
  ``v = sign · min(v_max, a (sqrt(T² + 2 r / a) - T), r / T)`` for the remaining odometry
  distance ``r`` (the fastest speed that can still brake to a stop within ``r``),
  changed by at most ``a · T`` per tick (acceleration limit ``a = v_max / accel_time_s``),
  until the odometry is within 0.5 % of the target. The controller gives up (``stalled``) when the
  odometry advanced less than ``stall_fraction`` of the commanded motion over the last
  ``stall_window_s``, or after ``timeout_factor`` × the nominal duration; it then commands
  0. Between actions the robot stands still for ``U[pause_s]`` seconds.
- **teleop** (pattern ``teleop``, robot style only): a joystick-like stream of segments:
  an arc (both ``v`` and ``w``), a pure translation or a pure rotation with speeds drawn
  uniformly up to ``teleop_speed`` of the maxima, held for ``U[teleop_s]`` seconds; after a
  segment the robot stops for a while with probability ``p_stop``, and the next segment is
  the previous one driven backwards (a reversal) with probability ``p_reverse``.
  Acceleration limits as above.
- **Wheel odometry with drift**: the odometry integrates the body's true motion at 100 Hz
  with a per-action scale error on distance and heading (``N(0, noise.trans_std)``,
  ``N(0, noise.rot_std)``: the scenario's actuation noise, which the controller then turns
  into an error of the true motion) and a heading error proportional to the distance
  (``N(0, odom_yaw_per_m)`` rad per metre). When the body is blocked the wheels stall
  (encoders stop: the thesis' robots stall before they slip), so the odometry stops too.
- **Scan noise**: the scenario's ``noise.range_std`` on every reading.
- **Bumper**: a full bumper ring (as on the Scitos G5). It is pressed in a physics step in
  which the robot touches an obstacle and its commanded motion drives the contact point into
  it (approach speed above ``bump_speed`` · max_speed; turning a round body on the spot along
  a wall does not press it); each 20 Hz ``/hazard_detection`` message (the periodic ``HazardDetectionVector``
  of the Create 3 / TurtleBot 4: empty when nothing is detected) carries one ``BUMP``
  detection per pressed sector since the previous message, ``header.frame_id`` naming the
  sector (``bump_front_center``, ``bump_front_left``, ``bump_left``, ``bump_back_left``,
  ``bump_back``, ``bump_back_right``, ``bump_right``, ``bump_front_right``).

Ground truth per commanded step (for scoring, never in the robot log): the world's
collision rule (an obstacle resisted the commanded motion: the solved velocity fell short
of the command by more than 5 % of the top speed, or the robot was pushed aside; or it drove
into the movable object). With ``reference_path`` the same run is also written as a
revtool log (``/revtool/run``, ``/revtool/action`` per commanded step with the collision
flag, ``/scan`` cast at each step's start and end, ``/odom`` and ``/ground_truth`` there):
the reference pipeline of ``benchmarks/bench_robot_logs.py`` reads it. Its scans draw their
noise from a generator of their own, so the robot log's bytes do not depend on it.

Seeding: ``SeedSequence(seed)`` spawns the pattern's generator first (as :mod:`sim_logger.run`
does, so ``pairs`` draws the same actions in both styles), then the odometry's, the scans',
the timing's (pauses, teleop segments) and the reference scans'.

This module must not import revtool.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import IO, Any

import numpy as np

from sim_logger import cdr
from sim_logger.errors import PatternError, SimError
from sim_logger.mcap_log import (
    BASE_FRAME,
    HAZARD_VECTOR,
    TIME_OFFSET_NS,
    RunLogWriter,
    StaticTransform,
    robot_static_transforms,
)
from sim_logger.patterns import PATTERNS, make_pattern
from sim_logger.scenario import Scenario
from sim_logger.world import RESIST_FRACTION, World, reward_appb, wrap_angle

TELEOP = "teleop"
STYLE_PATTERNS = (*PATTERNS, TELEOP)
HAZARD_TOPIC = "/hazard_detection"
BUMP = 1  # irobot_create_msgs/msg/HazardDetection.BUMP
SECTORS = ("bump_front_center", "bump_front_left", "bump_left", "bump_back_left",
           "bump_back", "bump_back_right", "bump_right", "bump_front_right")  # fmt: skip


def bumper_transforms(radius: float) -> tuple[StaticTransform, ...]:
    """``base_link -> bump_*``: each sector's frame on the body's edge, facing outwards (sector
    k at bearing k·45°), so the hazard detections' frames are in the TF tree."""
    return tuple(StaticTransform(BASE_FRAME, name, radius * math.cos(k * math.pi / 4), radius * math.sin(k * math.pi / 4),
                                 k * math.pi / 4 if k <= 4 else (k - 8) * math.pi / 4)
                 for k, name in enumerate(SECTORS))  # fmt: skip


@dataclass(frozen=True)
class RobotStyle:
    """Recording parameters of a robot-style run (see the module docstring)."""

    physics_hz: int = 100
    control_hz: int = 20  # /cmd_vel and /hazard_detection
    odom_hz: int = 50  # /odom, /tf
    ground_truth_hz: int = 10  # /ground_truth (scoring only)
    scan_hz: int = 10
    scan_phase: int = 3  # physics steps between a control tick and a scan: asynchronous
    accel_time_s: float = 0.25  # from standstill to the top speed
    pause_s: tuple[float, float] = (0.3, 0.8)
    stall_window_s: float = 0.3
    stall_fraction: float = 0.2
    timeout_factor: float = 2.0
    odom_yaw_per_m: float = 0.01  # rad of heading error per metre driven (std)
    bumper: bool = True
    bump_speed: float = 0.02  # x max_speed: approach speed at a contact that presses the bumper
    teleop_s: tuple[float, float] = (0.4, 2.0)
    teleop_speed: float = 0.8
    p_stop: float = 0.5
    p_reverse: float = 0.35

    def __post_init__(self) -> None:
        for name in ("control_hz", "odom_hz", "ground_truth_hz", "scan_hz"):
            hz = getattr(self, name)
            if hz <= 0 or self.physics_hz % hz:
                raise SimError(f"robot style: {name} = {hz} must divide physics_hz = {self.physics_hz}")

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


# -- the bumper message's CDR encoder (sim_logger.cdr's layouts; byte-equal to rosbags'
# serialize_cdr, checked in tests/test_robot_style.py); the others are RunLogWriter's --------

@lru_cache(maxsize=256)
def _hazard_layout(frames: tuple[str, ...]) -> tuple[struct.Struct, tuple[bytes, ...]]:
    lay = cdr.Layout()
    lay.values("iI")  # header.stamp
    lay.string("base_link")
    lay.values("I")  # detections: sequence length
    for frame in frames:
        lay.values("iI")  # detection header.stamp
        lay.string(frame)
        lay.values("B")  # type
    fmt, consts = lay.compile()
    return struct.Struct("<" + fmt), tuple(consts)


def encode_hazards(t_ns: int, frames: list[str], kind: int = BUMP) -> bytes:
    """irobot_create_msgs/HazardDetectionVector: one detection of ``kind`` per frame id."""
    layout, consts = _hazard_layout(tuple(frames))
    sec, nsec = divmod(int(t_ns) + TIME_OFFSET_NS, 1_000_000_000)
    args: list[Any] = [cdr.ENCAPSULATION, sec, nsec, consts[0], len(frames)]
    for c in consts[1:]:
        args += (sec, nsec, c, kind)
    return layout.pack(*args)


# -- the recorder ---------------------------------------------------------------------------


@dataclass
class _Truth:
    """One commanded step, as the simulator knows it."""

    action: str
    action_id: int
    command: tuple[float, float]
    start_tick: int
    end_tick: int
    pose_before: tuple[float, float, float]
    pose_after: tuple[float, float, float]
    odom_before: tuple[float, float, float]
    odom_after: tuple[float, float, float]
    collision: bool
    stalled: bool
    completed: float


class _Recorder:
    def __init__(self, scenario: Scenario, seed: int, log: RunLogWriter, style: RobotStyle,
                 reference: RunLogWriter | None) -> None:  # fmt: skip
        phys = replace(scenario.physics, dt=1.0 / style.physics_hz)
        self.sc = replace(scenario, physics=phys)
        self.style = style
        self.world = World(self.sc, seed=seed, record_cmd_vel=False)
        self.log = log
        self.reference = reference
        ss = np.random.SeedSequence(int(seed)).spawn(5)
        gens = [np.random.Generator(np.random.PCG64(s)) for s in ss]
        self.pattern_rng, self.odom_rng, self.scan_rng, self.timing_rng, self.ref_rng = gens
        self.dt = 1.0 / style.physics_hz
        self.dt_ns = round(self.dt * 1e9)
        self.per_control = style.physics_hz // style.control_hz
        self.per_odom = style.physics_hz // style.odom_hz
        self.per_scan = style.physics_hz // style.scan_hz
        self.per_truth = style.physics_hz // style.ground_truth_hz
        self.tick = 0
        self.odom = [0.0, 0.0, 0.0]  # x, y, yaw (unwrapped) in the odom frame
        self.odom_v = self.odom_w = 0.0
        self.scale_t = self.scale_r = 0.0  # per-action odometry scale errors
        self.yaw_per_m = 0.0
        self.cmd = (0.0, 0.0)
        self.resisted = False
        self.pressed: set[int] = set()
        spec = self.sc.robot
        self.resist_v = RESIST_FRACTION * spec.max_speed
        self.resist_w = RESIST_FRACTION * spec.max_turn_rate
        self.bump_speed = style.bump_speed * spec.max_speed
        self.truth: list[_Truth] = []
        self.scan_stats = [0, 0.0, math.inf, -math.inf, 0]  # finite count, sum, min, max, readings

    # -- sensing and the physics loop ------------------------------------------------------

    @property
    def t_ns(self) -> int:
        return self.tick * self.dt_ns

    def _new_action_noise(self) -> None:
        nz = self.sc.noise
        self.scale_t = float(self.odom_rng.normal(0.0, nz.trans_std)) if nz.trans_std > 0 else 0.0
        self.scale_r = float(self.odom_rng.normal(0.0, nz.rot_std)) if nz.rot_std > 0 else 0.0
        s = self.style.odom_yaw_per_m
        self.yaw_per_m = float(self.odom_rng.normal(0.0, s)) if s > 0 else 0.0

    def _ranges(self, rng: np.random.Generator) -> np.ndarray:
        w = self.world
        b = w.robot.body
        extra = None
        if w.object_body is not None and self.sc.object is not None:
            q = w.object_body.position
            extra = (float(q.x), float(q.y), self.sc.object.radius)
        return w.caster.cast(float(b.position.x), float(b.position.y), float(b.angle), extra, rng, self.sc.noise.range_std)

    def _scan(self, log: RunLogWriter, rng: np.random.Generator, stats: bool) -> None:
        se = self.sc.sensors
        r = self._ranges(rng)
        log.scan(self.t_ns, r, angle_min=se.angle_min, angle_increment=se.angle_increment,
                 range_min=se.range_min, range_max=se.range_max)
        if stats:
            fin = r[np.isfinite(r)]
            st = self.scan_stats
            st[4] += len(r)
            if fin.size:
                st[0] += fin.size
                st[1] += float(fin.sum())
                st[2] = min(st[2], float(fin.min()))
                st[3] = max(st[3], float(fin.max()))

    def _publish_odom(self) -> None:
        t = self.t_ns
        x, y, yaw = self.odom
        self.log.odom(t, x, y, yaw, v=self.odom_v, w=self.odom_w)
        self.log.tf(t, x, y, yaw)

    def _publish_truth(self) -> None:
        t = self.t_ns
        gx, gy, gyaw = self.world.pose
        b = self.world.robot.body
        c, s = math.cos(b.angle), math.sin(b.angle)
        self.log.odom(t, gx, gy, gyaw, topic="/ground_truth", v=b.velocity.x * c + b.velocity.y * s,
                      w=float(b.angular_velocity))

    def _physics_step(self) -> None:
        w = self.world
        body = w.robot.body
        v, om = self.cmd
        w.command(v, om)
        a0 = body.angle
        p0 = body.position
        c, s = math.cos(a0), math.sin(a0)
        w.space.step(self.dt)
        self.tick += 1
        p1 = body.position
        ds = (p1.x - p0.x) * c + (p1.y - p0.y) * s
        dth = body.angle - a0
        # The world's collision rule (sim_logger.world: an obstacle resisted the command).
        v1 = body.velocity
        a1 = body.angle
        c1, s1 = math.cos(a1), math.sin(a1)
        solved_v = v1.x * c1 + v1.y * s1
        lateral = abs(v1.y * c1 - v1.x * s1)
        if ((v != 0.0 and (v - solved_v) * math.copysign(1.0, v) > self.resist_v)
                or (om != 0.0 and (om - body.angular_velocity) * math.copysign(1.0, om) > self.resist_w)
                or ((v != 0.0 or om != 0.0) and lateral > self.resist_v)):  # fmt: skip
            self.resisted = True
        if w.take_object_contact():
            self.resisted = True
        if self.style.bumper:
            self._bumper()
        # Wheel odometry: the true motion with this action's scale errors and heading drift.
        ods = ds * (1.0 + self.scale_t)
        odth = dth * (1.0 + self.scale_r) + abs(ds) * self.yaw_per_m
        o = self.odom
        mid = o[2] + 0.5 * odth
        o[0] += ods * math.cos(mid)
        o[1] += ods * math.sin(mid)
        o[2] += odth
        self.odom_v = ods / self.dt
        self.odom_w = odth / self.dt
        if self.tick % self.per_odom == 0:
            self._publish_odom()
        if self.tick % self.per_truth == 0:
            self._publish_truth()
        if (self.tick - self.style.scan_phase) % self.per_scan == 0:
            self._scan(self.log, self.scan_rng, stats=True)

    def _bumper(self) -> None:
        """Sectors pressed in this physics step: a contact that the commanded motion drives into."""
        body = self.world.robot.body
        v, w = self.cmd
        if v == 0.0 and w == 0.0:
            return
        c, s = math.cos(body.angle), math.sin(body.angle)
        vx, vy = c * v, s * v
        bp = body.position
        eps = self.bump_speed
        pressed = self.pressed

        def visit(arb: Any) -> None:
            robot_is_a = arb.shapes[0].body is body
            n = arb.normal  # from shape a to shape b
            sign = 1.0 if robot_is_a else -1.0
            for p in arb.contact_point_set.points:
                q = p.point_a if robot_is_a else p.point_b
                rx, ry = q.x - bp.x, q.y - bp.y
                if sign * ((vx - w * ry) * n.x + (vy + w * rx) * n.y) > eps:
                    bearing = math.atan2(ry, rx) - body.angle
                    pressed.add(round(wrap_angle(bearing) / (math.pi / 4)) % 8)
                    return

        body.each_arbiter(visit)

    def control_tick(self, v: float, w: float) -> None:
        """Publish a command (and the hazards) now, then run one control period of physics."""
        self.cmd = (float(v), float(w))
        t = self.t_ns
        self.log.cmd_vel(t, self.cmd[0], self.cmd[1])
        if self.style.bumper:
            frames = [SECTORS[k] for k in sorted(self.pressed)]
            self.pressed.clear()
            self.log.write(HAZARD_TOPIC, HAZARD_VECTOR, t, encode_hazards(t, frames))
        for _ in range(self.per_control):
            self._physics_step()

    # -- executing the pattern ---------------------------------------------------------------

    def start(self) -> None:
        self._publish_odom()
        self._publish_truth()
        if self.style.scan_phase == 0:
            self._scan(self.log, self.scan_rng, stats=True)

    def pause(self, seconds: float) -> None:
        for _ in range(max(1, round(seconds * self.style.control_hz))):
            self.control_tick(0.0, 0.0)

    def _odom_progress(self, rotate: bool, start: tuple[float, float, float]) -> float:
        if rotate:
            return self.odom[2] - start[2]
        c, s = math.cos(start[2]), math.sin(start[2])
        return (self.odom[0] - start[0]) * c + (self.odom[1] - start[1]) * s

    def _phase(self, target: float, rotate: bool) -> tuple[bool, float]:
        """Drive one component to ``target`` by odometry; return (stalled, true progress)."""
        st = self.style
        spec = self.sc.robot
        vmax = spec.max_turn_rate if rotate else spec.max_speed
        acc = vmax / st.accel_time_s
        period = 1.0 / st.control_hz
        direction = 1.0 if target > 0 else -1.0
        o0 = (self.odom[0], self.odom[1], self.odom[2])
        b = self.world.robot.body
        g0 = (float(b.position.x), float(b.position.y), float(b.angle))
        tol = 0.005 * abs(target)
        nominal = abs(target) / vmax + st.accel_time_s + period
        limit = math.ceil(st.timeout_factor * nominal / period) + 1
        window = max(1, round(st.stall_window_s / period))
        commanded: list[float] = []
        progress: list[float] = []
        v = 0.0
        stalled = True
        for _ in range(limit):
            done = self._odom_progress(rotate, o0)
            rem = (target - done) * direction
            if rem <= tol:
                stalled = False
                break
            # The fastest speed from which braking at ``acc`` (one step per tick) still stops
            # within the remaining distance: v T + v^2 / (2 acc) <= rem.
            want = min(vmax, acc * (math.sqrt(period * period + 2.0 * rem / acc) - period), rem / period)
            v = min(want, v + acc * period) if want >= v else max(want, v - acc * period)
            self.control_tick(0.0 if rotate else direction * v, direction * v if rotate else 0.0)
            commanded.append(v * period)
            progress.append(abs(self._odom_progress(rotate, o0)))
            if len(commanded) > window:
                cmd_w = sum(commanded[-window:])
                moved = progress[-1] - progress[-window - 1]
                if cmd_w > 0 and moved < st.stall_fraction * cmd_w:
                    break  # the wheels stalled: give up
        self.control_tick(0.0, 0.0)  # stop
        if rotate:
            true = float(b.angle) - g0[2]
        else:
            c, s = math.cos(g0[2]), math.sin(g0[2])
            true = (float(b.position.x) - g0[0]) * c + (float(b.position.y) - g0[1]) * s
        return stalled, true

    def _begin(self) -> tuple[int, tuple[float, float, float], tuple[float, float, float]]:
        self.resisted = False
        self.world.take_object_contact()
        self._new_action_noise()
        if self.reference is not None:
            self._reference_boundary()
        o = self.odom
        return self.tick, self.world.pose, (o[0], o[1], wrap_angle(o[2]))

    def _end(self, name: str, aid: int, command: tuple[float, float], begun: tuple[int, Any, Any],
             stalled: bool, completed: float) -> None:  # fmt: skip
        tick0, pose0, odom0 = begun
        o = self.odom
        tr = _Truth(name, aid, command, tick0, self.tick, pose0, self.world.pose, odom0, (o[0], o[1], wrap_angle(o[2])),
                    self.resisted, stalled, completed)  # fmt: skip
        self.truth.append(tr)
        if self.reference is not None:
            self._reference_boundary()
            self._reference_action(tr, len(self.truth) - 1)

    def execute(self, action: str | tuple[float, float]) -> None:
        """One discrete (or vector) action by the velocity controller, then a pause."""
        sc = self.sc
        if isinstance(action, str):
            spec = sc.action(action)
            name, aid, trans, rot = spec.name, sc.action_names.index(spec.name), spec.trans, spec.rot
        else:
            name, aid, trans, rot = "", -1, float(action[0]), float(action[1])
        begun = self._begin()
        stalled = False
        fractions = []
        if trans != 0.0:
            st, true = self._phase(trans, rotate=False)
            stalled |= st
            fractions.append(true / trans)
        if rot != 0.0:
            st, true = self._phase(rot, rotate=True)
            stalled |= st
            fractions.append(true / rot)
        completed = min(max(min(fractions), 0.0), 1.0) if fractions else 1.0
        self._end(name, aid, (trans, rot), begun, stalled, completed)
        lo, hi = self.style.pause_s
        self.pause(float(self.timing_rng.uniform(lo, hi)))

    def teleop(self, steps: int, on_step: Callable[[int], None]) -> None:
        """``steps`` joystick segments (module docstring)."""
        st = self.style
        spec = self.sc.robot
        rng = self.timing_rng
        period = 1.0 / st.control_hz
        acc_v = spec.max_speed / st.accel_time_s * period
        acc_w = spec.max_turn_rate / st.accel_time_s * period
        v = w = 0.0
        prev: tuple[float, float, int] | None = None
        for i in range(steps):
            if prev is not None and rng.random() < st.p_reverse:
                tv, tw, ticks = -prev[0], -prev[1], prev[2]
                stop = True  # a reversal passes through standstill
            else:
                kind = rng.random()
                tv = float(rng.uniform(-1, 1)) * st.teleop_speed * spec.max_speed if kind >= 0.25 else 0.0
                tw = float(rng.uniform(-1, 1)) * st.teleop_speed * spec.max_turn_rate if kind < 0.25 or kind >= 0.5 else 0.0
                ticks = max(2, round(float(rng.uniform(*st.teleop_s)) / period))
                stop = bool(rng.random() < st.p_stop)
            if stop and (v != 0.0 or w != 0.0):
                while v != 0.0 or w != 0.0:  # ramp down, then stand still
                    v = math.copysign(max(abs(v) - acc_v, 0.0), v)
                    w = math.copysign(max(abs(w) - acc_w, 0.0), w)
                    self.control_tick(v, w)
                self.pause(float(rng.uniform(*st.pause_s)))
            begun = self._begin()
            cmd_t = cmd_r = 0.0
            for _ in range(ticks):
                v = min(tv, v + acc_v) if tv >= v else max(tv, v - acc_v)
                w = min(tw, w + acc_w) if tw >= w else max(tw, w - acc_w)
                self.control_tick(v, w)
                cmd_t += v * period
                cmd_r += w * period
            self._end("", -1, (cmd_t, cmd_r), begun, False, 1.0)
            prev = (tv, tw, ticks)
            on_step(i)
        while v != 0.0 or w != 0.0:
            v = math.copysign(max(abs(v) - acc_v, 0.0), v)
            w = math.copysign(max(abs(w) - acc_w, 0.0), w)
            self.control_tick(v, w)
        self.pause(0.5)

    # -- the reference log (the same run as a revtool log) --------------------------------------

    def _reference_boundary(self) -> None:
        assert self.reference is not None
        ref = self.reference
        t = self.t_ns
        if getattr(self, "_last_ref_t", None) == t:
            return
        self._last_ref_t = t
        self._scan(ref, self.ref_rng, stats=False)
        o = self.odom
        ref.odom(t, o[0], o[1], wrap_angle(o[2]))
        gx, gy, gyaw = self.world.pose
        ref.odom(t, gx, gy, gyaw, topic="/ground_truth")

    def _reference_action(self, tr: _Truth, index: int) -> None:
        assert self.reference is not None
        x0, y0, a0 = tr.pose_before
        x1, y1, a1 = tr.pose_after
        c, s = math.cos(a0), math.sin(a0)
        achieved = ((x1 - x0) * c + (y1 - y0) * s, wrap_angle(a1 - a0))
        ox0, oy0, oa0 = tr.odom_before
        ox1, oy1, oa1 = tr.odom_after
        oc, os_ = math.cos(oa0), math.sin(oa0)
        odom = ((ox1 - ox0) * oc + (oy1 - oy0) * os_, wrap_angle(oa1 - oa0))
        self.reference.action(
            tr.start_tick * self.dt_ns, tr.end_tick * self.dt_ns, episode=0, step=index, action=tr.action,
            action_id=tr.action_id, action_vec=tr.command, achieved_delta=achieved, odom_delta=odom,
            collision=tr.collision, stalled=tr.stalled, completed=tr.completed,
            reward=reward_appb(tr.collision, tr.completed),
        )  # fmt: skip


def record(scenario: Scenario, pattern: str, steps: int, seed: int, target: Path | IO[bytes], info: dict[str, Any], *,
           style: RobotStyle | None = None, reference: str | Path | IO[bytes] | None = None, model: Any = None,
           on_progress: Callable[[int, int], None] | None = None, progress_every: int = 100) -> dict[str, Any]:  # fmt: skip
    """Simulate ``steps`` actions (or teleop segments) and write the robot-style log to ``target``.

    ``info`` is the run info (kept as MCAP metadata); returns the run's statistics
    (collisions, stalls, physics steps, scan statistics, ...). ``reference``: also write the
    same run as a revtool log there (module docstring).
    """
    st = style or RobotStyle()
    if pattern not in STYLE_PATTERNS:
        raise PatternError(f"unknown pattern {pattern!r} (valid with --style robot: {', '.join(STYLE_PATTERNS)})")
    info = {**info, "style": "robot", "robot_style": st.to_dict(),
            "topics": {"cmd_vel": "/cmd_vel", "odom": "/odom", "scan": "/scan", "ground_truth": "/ground_truth",
                       "hazard": HAZARD_TOPIC if st.bumper else None},
            "commanded_actions": info.get("actions"), "commanded_reverse": info.get("reverse")}  # fmt: skip
    # A robot's bag has no action set: the commanded actions are kept under another key.
    info.pop("actions", None)
    info.pop("reverse", None)
    se = scenario.sensors
    ref_info = {**info, "actions": info["commanded_actions"], "reverse": info["commanded_reverse"], "style": "robot-reference"}
    frames = robot_static_transforms(scenario.start, se.frame_id, se.origin)  # the odometry starts at the start pose
    bumper = bumper_transforms(scenario.robot.radius) if st.bumper else ()
    with RunLogWriter(target, info, scan_frame=se.frame_id, run_topic=False, static_transforms=frames + bumper) as log:
        ref_log = RunLogWriter(reference, ref_info, scan_frame=se.frame_id, static_transforms=frames) if reference is not None else None
        try:
            rec = _Recorder(scenario, seed, log, st, ref_log)
            rec.start()
            rec.pause(1.0)  # standing still before the first command

            def tick(i: int) -> None:
                if on_progress is not None and ((i + 1) % progress_every == 0 or i + 1 == steps):
                    on_progress(i + 1, int(steps))

            if pattern == TELEOP:
                rec.teleop(int(steps), tick)
            else:
                pat = make_pattern(pattern, rec.sc, rec.pattern_rng, model=model, own_rng=True)
                for i in range(int(steps)):
                    rec.execute(pat.next_action(rec.world))
                    tick(i)
        except BaseException:
            if ref_log is not None:
                ref_log.abort()
            raise
        if ref_log is not None:
            ref_log.close()
    truth = rec.truth
    st_ = rec.scan_stats
    return {
        "collisions": sum(t.collision for t in truth),
        "stalls": sum(t.stalled for t in truth),
        "physics_steps": rec.tick,
        "sim_seconds": rec.tick * rec.dt,
        "scan_beams": len(se.angles),
        "scan_finite_fraction": st_[0] / st_[4] if st_[4] else 0.0,
        "scan_mean": st_[1] / st_[0] if st_[0] else math.nan,
        "scan_min": st_[2] if st_[0] else math.nan,
        "scan_max": st_[3] if st_[0] else math.nan,
    }


__all__ = ["HAZARD_TOPIC", "SECTORS", "STYLE_PATTERNS", "TELEOP", "RobotStyle", "bumper_transforms", "encode_hazards", "record"]
