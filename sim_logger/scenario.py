"""Scenarios: versioned robot + room descriptions loaded from TOML (docs/collect.md, 'The simulator').

A scenario is data, not code: the built-in ones ship as package data in
``sim_logger/scenarios/<id>.toml`` (so an installed wheel has them), and a user can bring a
new room as a file with the same keys (``load_scenario("my-room.toml")``). Like Gymnasium's
environment ids, a change in meaning bumps the version suffix (``-v1`` -> ``-v2``) so old
results keep theirs.

File format (units: metres, kilograms, seconds; angles in degrees where the key says
``_deg``)::

    id = "khepera-triangle-v1"          # required, ends in -v<N>
    description = "..."
    [robot]
    name = "khepera-ii"
    radius = 0.035                      # circular body, rotation axis at its centre
    mass = 0.08
    max_speed = 0.08                    # m/s, translation under velocity control
    max_turn_rate = 2.6                 # rad/s
    compartment = [[x, y], ...]         # optional convex polygon in the robot frame (Scitos)
    friction = 0.5
    [start]                             # initial ground-truth pose
    x = 0.044
    y = 0.044
    yaw_deg = 0.0
    [sensors]
    angles_deg = [0, 45, ...]           # or angle_min_deg + angle_increment_deg + count
    origin = [0.0, 0.0]                 # beam origin in the robot frame
    offset = 0.035                      # subtracted from every hit distance (ring sensors
                                        # on the body surface read from the surface)
    range_min = 0.0
    range_max = 0.1
    scale = 1000.0                      # state channels = ranges * scale (run info)
    unit = "mm"
    [room]
    interior = [[x, y], ...]            # simple polygon: the walls' interior boundary
    wall_thickness = 0.05
    [[obstacles]]                       # optional static furniture
    polygon = [[x, y], ...]             # convex, or
    circle = [x, y, r]
    [object]                            # optional movable round object (coverage room)
    x = 3.5
    y = 3.0
    radius = 0.15
    mass = 3.0
    friction_coefficient = 0.4          # floor friction: mu * m * g as a bounded-force joint
    [[actions]]
    name = "F"
    trans = 0.016                       # m
    rot_deg = 0.0
    [reverse]
    F = "B"
    [noise]
    trans_std = 0.0                     # relative std of the executed translation target
    rot_std = 0.0                       # relative std of the executed rotation target
    trans_abs_std = 0.0                 # absolute std, m
    rot_abs_std_deg = 0.0               # absolute std, degrees
    range_std = 0.0                     # std of every range reading, m
    [physics]
    dt = 0.1                            # fixed time step, s
    collision_slop = 0.0005             # allowed overlap, m
    iterations = 10
    stall_fraction = 0.2                # velocity below this fraction of the command = stall
    stall_steps = 1                     # consecutive stalled steps before the command times out
    timeout_factor = 2.0                # time out after this many times the nominal duration
    [area]                              # optional coverage target area (coverage room)
    x = 1.0
    y = 1.0
    width = 5.0
    height = 4.0
    cell = 0.5
    [patterns.continuous]               # optional pattern parameters
    trans_max = 1.0
    rot_max = 1.57
    keep_clear = 0.0                    # > 0: redraw motions that would sweep the body
                                        # within this distance of an obstacle (metres)

The file is checked by :class:`ScenarioFile` (:mod:`revtool.core.schema`): unknown keys,
wrong types, non-finite numbers and values outside their ranges (``MAX_LENGTH`` metres for
lengths and coordinates, ``[MIN_SCALE, MAX_SCALE]`` for ``sensors.scale``, noise stds up to
``MAX_RELATIVE_STD`` / ``MAX_ABS_STD``, ...) raise :class:`sim_logger.errors.ScenarioError`
naming the file and the field (``scenario.toml: robot.radius: input should be greater than
0, got -0.035``); geometric checks (convex obstacles, a start inside the room) follow.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field

from revtool.core.schema import Table, check, loads
from sim_logger.errors import ScenarioError

SCENARIO_PACKAGE = "sim_logger"
SCENARIO_DIR = "scenarios"
MAX_LENGTH = 1e4  # m: any length or coordinate in a scenario
MIN_SCALE, MAX_SCALE = 1e-6, 1e6  # sensors.scale; revtool's reading layer accepts the same range
MAX_RELATIVE_STD = 10.0  # noise.trans_std / rot_std: relative to the commanded motion
MAX_ABS_STD = 10.0  # m: noise.trans_abs_std, range_std


@dataclass(frozen=True)
class ActionSpec:
    """One discrete action: a label and its motion ``(m_trans [m], m_rot [rad])``."""

    name: str
    trans: float
    rot: float

    @property
    def vec(self) -> tuple[float, float]:
        return (self.trans, self.rot)


@dataclass(frozen=True)
class RobotSpec:
    name: str
    radius: float
    mass: float
    max_speed: float
    max_turn_rate: float
    compartment: tuple[tuple[float, float], ...] = ()
    friction: float = 0.5


@dataclass(frozen=True)
class SensorSpec:
    angles: tuple[float, ...]  # radians, robot frame, in LaserScan order (evenly spaced)
    origin: tuple[float, float] = (0.0, 0.0)
    offset: float = 0.0
    range_min: float = 0.0
    range_max: float = 1.0
    scale: float = 1000.0
    unit: str = "mm"
    frame_id: str = "base_scan"

    @property
    def angle_min(self) -> float:
        return self.angles[0]

    @property
    def angle_increment(self) -> float:
        return self.angles[1] - self.angles[0] if len(self.angles) > 1 else 0.0


@dataclass(frozen=True)
class ObstacleSpec:
    """Static furniture: a convex polygon or a circle ``(x, y, r)``."""

    polygon: tuple[tuple[float, float], ...] = ()
    circle: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class ObjectSpec:
    """The movable round object of the coverage room."""

    x: float
    y: float
    radius: float = 0.15
    mass: float = 3.0
    friction_coefficient: float = 0.4


@dataclass(frozen=True)
class NoiseSpec:
    trans_std: float = 0.0
    rot_std: float = 0.0
    trans_abs_std: float = 0.0
    rot_abs_std: float = 0.0  # radians
    range_std: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return {
            "trans_std": self.trans_std,
            "rot_std": self.rot_std,
            "trans_abs_std": self.trans_abs_std,
            "rot_abs_std_deg": math.degrees(self.rot_abs_std),
            "range_std": self.range_std,
        }


@dataclass(frozen=True)
class PhysicsSpec:
    dt: float = 0.1
    collision_slop: float = 0.0005
    iterations: int = 10
    stall_fraction: float = 0.2
    stall_steps: int = 1
    timeout_factor: float = 2.0


@dataclass(frozen=True)
class AreaSpec:
    x: float
    y: float
    width: float
    height: float
    cell: float = 0.5


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario (see the module docstring for the file format)."""

    id: str
    description: str
    robot: RobotSpec
    start: tuple[float, float, float]  # x, y, yaw (rad)
    sensors: SensorSpec
    interior: tuple[tuple[float, float], ...]
    wall_thickness: float
    obstacles: tuple[ObstacleSpec, ...]
    object: ObjectSpec | None
    actions: tuple[ActionSpec, ...]
    reverse: Mapping[str, str]
    noise: NoiseSpec
    physics: PhysicsSpec
    area: AreaSpec | None = None
    continuous: tuple[float, float] = (1.0, 1.57)  # trans_max (m), rot_max (rad)
    keep_clear: float = 0.0  # continuous pattern: redraw motions sweeping closer than this (m)
    source: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.actions)

    def action(self, name: str) -> ActionSpec:
        for a in self.actions:
            if a.name == name:
                return a
        raise ScenarioError(f"{self.id}: unknown action {name!r} (actions: {', '.join(self.action_names)})")

    def with_noise(self, **overrides: float) -> Scenario:
        """A copy with some noise values replaced (keys as in the ``[noise]`` table)."""
        return replace(self, noise=_parse_noise(dict(self.noise.to_dict(), **overrides), f"{self.id}: noise"))


# -- the file's schema (revtool.core.schema): unknown keys and wrong types are errors --------

# Ranges checked up front, so that no value a file can hold overflows in the simulator
# (e.g. a noise std of 1e308): lengths and coordinates in metres, times in seconds.
Length = Annotated[float, Field(gt=0, le=MAX_LENGTH)]
Coord = Annotated[float, Field(ge=-MAX_LENGTH, le=MAX_LENGTH)]
Offset = Annotated[float, Field(ge=0, le=MAX_LENGTH)]
Angle = Annotated[float, Field(ge=-3600.0, le=3600.0)]  # degrees
XY = Annotated[list[Coord], Field(min_length=2, max_length=2)]
Polygon = Annotated[list[XY], Field(min_length=3)]
# Bodies the physics can integrate: a radius or mass so small that the moment of inertia
# (m r^2 / 2) underflows to 0 makes pymunk refuse the body (an AssertionError, not a message).
BodySize = Annotated[float, Field(ge=1e-3, le=MAX_LENGTH)]  # m
BodyMass = Annotated[float, Field(ge=1e-6, le=1e6)]  # kg


class RobotTable(Table):
    name: str = "robot"
    radius: BodySize
    mass: BodyMass
    max_speed: Annotated[float, Field(gt=0, le=100.0)]
    max_turn_rate: Annotated[float, Field(gt=0, le=100.0)]
    compartment: Polygon | None = None
    friction: Annotated[float, Field(ge=0, le=100.0)] = 0.5


class StartTable(Table):
    x: Coord
    y: Coord
    yaw_deg: Angle = 0.0


class SensorsTable(Table):
    angles_deg: Annotated[list[Angle], Field(min_length=1)] | None = None
    count: Annotated[int, Field(ge=1, le=100_000)] | None = None
    angle_min_deg: Angle | None = None
    angle_increment_deg: Annotated[float, Field(gt=0, le=360.0)] | None = None
    origin: XY = [0.0, 0.0]  # noqa: RUF012 - pydantic copies defaults
    offset: Offset = 0.0
    range_min: Offset = 0.0
    range_max: Length
    scale: Annotated[float, Field(ge=MIN_SCALE, le=MAX_SCALE)] = 1.0
    unit: str = "m"
    frame_id: str = "base_scan"


class RoomTable(Table):
    interior: Polygon
    wall_thickness: Length = 0.05


class ObstacleTable(Table):
    polygon: Polygon | None = None
    circle: Annotated[list[float], Field(min_length=3, max_length=3)] | None = None


class ObjectTable(Table):
    x: Coord
    y: Coord
    radius: BodySize = 0.15
    mass: BodyMass = 3.0
    friction_coefficient: Annotated[float, Field(ge=0, le=100.0)] = 0.4


class ActionTable(Table):
    name: Annotated[str, Field(min_length=1)]
    trans: Coord = 0.0
    rot_deg: Angle = 0.0


class NoiseTable(Table):
    trans_std: Annotated[float, Field(ge=0, le=MAX_RELATIVE_STD)] = 0.0
    rot_std: Annotated[float, Field(ge=0, le=MAX_RELATIVE_STD)] = 0.0
    trans_abs_std: Annotated[float, Field(ge=0, le=MAX_ABS_STD)] = 0.0
    rot_abs_std_deg: Annotated[float, Field(ge=0, le=360.0)] = 0.0
    range_std: Annotated[float, Field(ge=0, le=MAX_ABS_STD)] = 0.0


class PhysicsTable(Table):
    dt: Annotated[float, Field(gt=0, le=10.0)] = 0.1
    collision_slop: Annotated[float, Field(ge=0, le=1.0)] = 0.0005
    iterations: Annotated[int, Field(ge=1, le=10_000)] = 10
    stall_fraction: Annotated[float, Field(gt=0, le=1.0)] = 0.2
    stall_steps: Annotated[int, Field(ge=1, le=10_000)] = 1
    timeout_factor: Annotated[float, Field(gt=0, le=1000.0)] = 2.0


class AreaTable(Table):
    x: Coord
    y: Coord
    width: Length
    height: Length
    cell: Length = 0.5


class ContinuousTable(Table):
    trans_max: Length = 1.0
    rot_max: Annotated[float, Field(gt=0, le=100.0)] = 1.57
    keep_clear: Offset = 0.0


class PatternsTable(Table):
    continuous: ContinuousTable = ContinuousTable()


class ScenarioFile(Table):
    """The whole file (see the module docstring)."""

    id: str
    description: str = ""
    thesis: str = ""
    robot: RobotTable
    start: StartTable
    sensors: SensorsTable
    room: RoomTable
    obstacles: list[ObstacleTable] = []  # noqa: RUF012 - pydantic copies defaults
    object: ObjectTable | None = None
    actions: Annotated[list[ActionTable], Field(min_length=1)]
    reverse: dict[str, str] = {}  # noqa: RUF012 - pydantic copies defaults
    noise: NoiseTable = NoiseTable()
    physics: PhysicsTable = PhysicsTable()
    area: AreaTable | None = None
    patterns: PatternsTable = PatternsTable()


# -- geometry helpers ----------------------------------------------------------------------


def _points(v: list[list[float]]) -> tuple[tuple[float, float], ...]:
    return tuple((float(p[0]), float(p[1])) for p in v)


def polygon_area(points: tuple[tuple[float, float], ...] | np.ndarray) -> float:
    """Signed area (counter-clockwise positive)."""
    p = np.asarray(points, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _is_convex(points: tuple[tuple[float, float], ...]) -> bool:
    p = np.asarray(points, dtype=float)
    d1 = np.roll(p, -1, axis=0) - p
    d2 = np.roll(d1, -1, axis=0)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return bool(np.all(cross >= -1e-12) or np.all(cross <= 1e-12))


def point_in_polygon(x: np.ndarray | float, y: np.ndarray | float, polygon: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Even-odd rule, vectorized over points."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    p = np.asarray(polygon, dtype=float)
    inside = np.zeros(np.broadcast(x, y).shape, dtype=bool)
    x1, y1 = p[:, 0], p[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    for a, b, c, d in zip(x1, y1, x2, y2, strict=True):
        crosses = (b > y) != (d > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = a + (y - b) * (c - a) / (d - b)
        inside ^= crosses & (x < xi)
    return inside


def _parse_noise(t: Mapping[str, Any], where: str) -> NoiseSpec:
    n = check(NoiseTable, t, where, ScenarioError)
    return NoiseSpec(trans_std=n.trans_std, rot_std=n.rot_std, trans_abs_std=n.trans_abs_std,
                     rot_abs_std=math.radians(n.rot_abs_std_deg), range_std=n.range_std)


MAX_PHYSICS_STEPS = 10_000
"""Physics steps one action may take at most (its timeout, both motion phases): a scenario whose
``physics.dt`` is too small for its actions (``dt = 1e-9``) is refused when it is read, instead
of simulating for hours without a word (about 20 µs a step: 10 000 steps take a fraction of a second)."""


def check_physics_steps(robot: RobotSpec, physics: PhysicsSpec, moves: Sequence[tuple[str, float, float]],
                        w: str) -> None:
    """Refuse motions ``(what, trans m, rot rad)`` that could take more than :data:`MAX_PHYSICS_STEPS`
    physics steps: the timeout of each phase of ``World.execute`` (``timeout_factor`` times
    ``|target| / (speed * dt)``). A scenario's actions are checked when it is read, the
    continuous pattern's largest motion when that pattern is made."""
    dt, factor = physics.dt, physics.timeout_factor
    for what, trans, rot in moves:
        steps = sum(factor * abs(target) / (vmax * dt) for target, vmax in ((trans, robot.max_speed), (rot, robot.max_turn_rate))
                    if target != 0.0)
        if not steps <= MAX_PHYSICS_STEPS:
            raise ScenarioError(
                f"{w}physics.dt: {dt:g} s is too small for {what}: it could take {steps:.3g} physics steps "
                f"(timeout_factor {factor:g} x distance / (robot speed x dt)), at most {MAX_PHYSICS_STEPS} are allowed; "
                "raise physics.dt (or the robot's speeds)")


def parse_scenario(data: Mapping[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a scenario mapping (as read from TOML); errors name ``source`` and the field."""
    f = check(ScenarioFile, data, source, ScenarioError)
    w = f"{source}: "
    parts = f.id.rsplit("-v", 1)
    if len(parts) != 2 or not parts[1].isdigit():
        raise ScenarioError(f"{w}id: {f.id!r} must end in a version suffix like '-v1'")

    comp = _points(f.robot.compartment) if f.robot.compartment else ()
    if comp and not _is_convex(comp):
        raise ScenarioError(f"{w}robot.compartment: must be a convex polygon")
    r = f.robot
    robot = RobotSpec(name=r.name, radius=r.radius, mass=r.mass, max_speed=r.max_speed, max_turn_rate=r.max_turn_rate,
                      compartment=comp, friction=r.friction)
    start = (f.start.x, f.start.y, math.radians(f.start.yaw_deg))

    se = f.sensors
    sw = f"{w}sensors"
    if se.angles_deg is not None:
        angles = np.radians(np.asarray(se.angles_deg, dtype=float))
        if len(angles) > 2 and not np.allclose(np.diff(angles), angles[1] - angles[0], atol=1e-9):
            raise ScenarioError(f"{sw}.angles_deg: must be evenly spaced (a LaserScan has one increment)")
    else:
        for key in ("count", "angle_min_deg", "angle_increment_deg"):
            if getattr(se, key) is None:
                raise ScenarioError(f"{sw}.{key}: missing (give angles_deg, or angle_min_deg + angle_increment_deg + count)")
        assert se.count is not None and se.angle_min_deg is not None and se.angle_increment_deg is not None
        angles = math.radians(se.angle_min_deg) + math.radians(se.angle_increment_deg) * np.arange(se.count)
    if se.range_max <= se.range_min:
        raise ScenarioError(f"{sw}.range_max: must exceed range_min")
    sensors = SensorSpec(angles=tuple(float(v) for v in angles), origin=(se.origin[0], se.origin[1]), offset=se.offset,
                         range_min=se.range_min, range_max=se.range_max, scale=se.scale, unit=se.unit,
                         frame_id=se.frame_id)

    interior = _points(f.room.interior)
    if abs(polygon_area(interior)) < 1e-12:
        raise ScenarioError(f"{w}room.interior: polygon has zero area")
    if polygon_area(interior) < 0:
        interior = tuple(reversed(interior))  # keep counter-clockwise
    if not point_in_polygon(start[0], start[1], interior):
        raise ScenarioError(f"{w}start: ({start[0]}, {start[1]}) is outside room.interior")

    obstacles = []
    for i, o in enumerate(f.obstacles):
        ow = f"{w}obstacles[{i}]"
        if o.polygon is not None:
            poly = _points(o.polygon)
            if not _is_convex(poly):
                raise ScenarioError(f"{ow}.polygon: must be convex (split furniture into convex parts)")
            if polygon_area(poly) < 0:
                poly = tuple(reversed(poly))
            obstacles.append(ObstacleSpec(polygon=poly))
        elif o.circle is not None:
            c = o.circle
            if c[2] <= 0 or max(abs(v) for v in c) > MAX_LENGTH:
                raise ScenarioError(f"{ow}.circle: must be [x, y, r] with r > 0 (within {MAX_LENGTH:g} m)")
            obstacles.append(ObstacleSpec(circle=(c[0], c[1], c[2])))
        else:
            raise ScenarioError(f"{ow}: needs 'polygon' or 'circle'")

    obj = None
    if f.object is not None:
        ot = f.object
        obj = ObjectSpec(x=ot.x, y=ot.y, radius=ot.radius, mass=ot.mass, friction_coefficient=ot.friction_coefficient)
        if not point_in_polygon(obj.x, obj.y, interior):
            raise ScenarioError(f"{w}object: ({obj.x}, {obj.y}) is outside room.interior")

    actions = [ActionSpec(a.name, a.trans, math.radians(a.rot_deg)) for a in f.actions]
    names = [a.name for a in actions]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{w}actions: duplicate action names {names}")
    for k, v in f.reverse.items():
        if k not in names or v not in names:
            raise ScenarioError(f"{w}reverse.{k}: unknown action in {k!r} -> {v!r} (actions: {', '.join(names)})")

    n = f.noise
    noise = NoiseSpec(trans_std=n.trans_std, rot_std=n.rot_std, trans_abs_std=n.trans_abs_std,
                      rot_abs_std=math.radians(n.rot_abs_std_deg), range_std=n.range_std)
    ph = f.physics
    physics = PhysicsSpec(dt=ph.dt, collision_slop=ph.collision_slop, iterations=ph.iterations,
                          stall_fraction=ph.stall_fraction, stall_steps=ph.stall_steps, timeout_factor=ph.timeout_factor)
    area = None if f.area is None else AreaSpec(f.area.x, f.area.y, f.area.width, f.area.height, f.area.cell)
    cont = f.patterns.continuous
    check_physics_steps(robot, physics, [(f"action {a.name!r}", a.trans, a.rot) for a in actions], w)
    return Scenario(
        id=f.id, description=f.description, robot=robot, start=start, sensors=sensors, interior=interior,
        wall_thickness=f.room.wall_thickness, obstacles=tuple(obstacles), object=obj, actions=tuple(actions),
        reverse=dict(f.reverse), noise=noise, physics=physics, area=area, continuous=(cont.trans_max, cont.rot_max),
        keep_clear=cont.keep_clear, source=source, extra={"thesis": f.thesis},
    )


def _builtin_dir() -> Any:
    return resources.files(SCENARIO_PACKAGE).joinpath(SCENARIO_DIR)


def list_scenarios() -> list[str]:
    """The ids of the built-in scenarios (package data), sorted."""
    return sorted(p.name[: -len(".toml")] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def load_scenario(id_or_path: str | Path | Scenario) -> Scenario:
    """A built-in scenario by id (``"khepera-triangle-v1"``) or a user scenario file (``.toml``)."""
    if isinstance(id_or_path, Scenario):
        return id_or_path
    text: str
    s = str(id_or_path)
    path = Path(s)
    if s.endswith(".toml") or path.exists():
        if not path.is_file():
            raise ScenarioError(f"{path}: no such scenario file")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ScenarioError(f"{path}: cannot read scenario file ({err})") from err
        source = str(path)
    else:
        res = _builtin_dir().joinpath(f"{s}.toml")
        if not res.is_file():
            raise ScenarioError(f"unknown scenario {s!r} (valid: {', '.join(list_scenarios())}; or a path to a .toml file)")
        text = res.read_text(encoding="utf-8")
        source = f"{s}.toml"
    return parse_scenario(loads(text, source, ScenarioError), source)


__all__ = [
    "ActionSpec",
    "AreaSpec",
    "NoiseSpec",
    "ObjectSpec",
    "ObstacleSpec",
    "PhysicsSpec",
    "RobotSpec",
    "Scenario",
    "SensorSpec",
    "check_physics_steps",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
    "point_in_polygon",
    "polygon_area",
]
