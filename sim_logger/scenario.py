"""Scenarios: versioned robot + room descriptions loaded from TOML (SPEC §4).

A scenario is data, not code: the four built-in ones ship as package data in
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

Every malformed value raises :class:`sim_logger.errors.ScenarioError` naming the file and
the field (``scenario.toml: robot.radius: must be a positive number``).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from sim_logger.errors import ScenarioError

SCENARIO_PACKAGE = "sim_logger"
SCENARIO_DIR = "scenarios"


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


# -- parsing helpers -----------------------------------------------------------------


def _num(table: Mapping[str, Any], key: str, where: str, default: float | None = None, *, positive: bool = False,
         nonneg: bool = False) -> float:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}.{key}: missing (a number is required)")
        return float(default)
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        raise ScenarioError(f"{where}.{key}: must be a finite number, got {v!r}")
    v = float(v)
    if positive and v <= 0:
        raise ScenarioError(f"{where}.{key}: must be a positive number, got {v!r}")
    if nonneg and v < 0:
        raise ScenarioError(f"{where}.{key}: must be >= 0, got {v!r}")
    return v


def _table(data: Mapping[str, Any], key: str, where: str, *, required: bool = True) -> dict[str, Any]:
    if key not in data:
        if required:
            raise ScenarioError(f"{where}{key}: missing table [{key}]")
        return {}
    v = data[key]
    if not isinstance(v, dict):
        raise ScenarioError(f"{where}{key}: must be a table, got {type(v).__name__}")
    return v


def _points(v: Any, where: str, *, min_len: int = 3) -> tuple[tuple[float, float], ...]:
    if not isinstance(v, list) or len(v) < min_len:
        raise ScenarioError(f"{where}: must be a list of at least {min_len} [x, y] points")
    out = []
    for i, p in enumerate(v):
        if (not isinstance(p, list) or len(p) != 2
                or not all(isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c) for c in p)):
            raise ScenarioError(f"{where}[{i}]: must be a point [x, y] of two finite numbers, got {p!r}")
        out.append((float(p[0]), float(p[1])))
    return tuple(out)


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
    known = {"trans_std", "rot_std", "trans_abs_std", "rot_abs_std_deg", "range_std"}
    for k in t:
        if k not in known:
            raise ScenarioError(f"{where}.{k}: unknown noise key (known: {', '.join(sorted(known))})")
    return NoiseSpec(
        trans_std=_num(t, "trans_std", where, 0.0, nonneg=True),
        rot_std=_num(t, "rot_std", where, 0.0, nonneg=True),
        trans_abs_std=_num(t, "trans_abs_std", where, 0.0, nonneg=True),
        rot_abs_std=math.radians(_num(t, "rot_abs_std_deg", where, 0.0, nonneg=True)),
        range_std=_num(t, "range_std", where, 0.0, nonneg=True),
    )


def parse_scenario(data: Mapping[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a scenario mapping (as read from TOML); errors name ``source`` and the field."""
    w = f"{source}: "
    try:
        return _parse(data, w, source)
    except ScenarioError:
        raise
    except (TypeError, ValueError, KeyError, IndexError) as err:  # a shape we did not foresee
        raise ScenarioError(f"{w}malformed scenario ({type(err).__name__}: {err})") from err


def _parse(data: Mapping[str, Any], w: str, source: str) -> Scenario:
    sid = data.get("id")
    if not isinstance(sid, str) or not sid:
        raise ScenarioError(f"{w}id: missing or not a string")
    parts = sid.rsplit("-v", 1)
    if len(parts) != 2 or not parts[1].isdigit():
        raise ScenarioError(f"{w}id: {sid!r} must end in a version suffix like '-v1'")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioError(f"{w}description: must be a string")

    r = _table(data, "robot", w)
    rw = f"{w}robot"
    comp = _points(r["compartment"], f"{rw}.compartment") if "compartment" in r else ()
    if comp and not _is_convex(comp):
        raise ScenarioError(f"{rw}.compartment: must be a convex polygon")
    robot = RobotSpec(
        name=str(r.get("name", "robot")),
        radius=_num(r, "radius", rw, positive=True),
        mass=_num(r, "mass", rw, positive=True),
        max_speed=_num(r, "max_speed", rw, positive=True),
        max_turn_rate=_num(r, "max_turn_rate", rw, positive=True),
        compartment=comp,
        friction=_num(r, "friction", rw, 0.5, nonneg=True),
    )

    s = _table(data, "start", w)
    start = (_num(s, "x", f"{w}start"), _num(s, "y", f"{w}start"), math.radians(_num(s, "yaw_deg", f"{w}start", 0.0)))

    se = _table(data, "sensors", w)
    sw = f"{w}sensors"
    if "angles_deg" in se:
        a = se["angles_deg"]
        if not isinstance(a, list) or not a or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in a):
            raise ScenarioError(f"{sw}.angles_deg: must be a non-empty list of numbers")
        angles = np.radians(np.asarray(a, dtype=float))
        if len(angles) > 2 and not np.allclose(np.diff(angles), angles[1] - angles[0], atol=1e-9):
            raise ScenarioError(f"{sw}.angles_deg: must be evenly spaced (a LaserScan has one increment)")
    else:
        count = _num(se, "count", sw, positive=True)
        if count != int(count):
            raise ScenarioError(f"{sw}.count: must be an integer")
        a0 = math.radians(_num(se, "angle_min_deg", sw))
        inc = math.radians(_num(se, "angle_increment_deg", sw, positive=True))
        angles = a0 + inc * np.arange(int(count))
    origin = (0.0, 0.0)
    if "origin" in se:
        origin = _points([se["origin"]], f"{sw}.origin", min_len=1)[0]
    range_min = _num(se, "range_min", sw, 0.0, nonneg=True)
    range_max = _num(se, "range_max", sw, positive=True)
    if range_max <= range_min:
        raise ScenarioError(f"{sw}.range_max: must exceed range_min")
    sensors = SensorSpec(
        angles=tuple(float(v) for v in angles),
        origin=origin,
        offset=_num(se, "offset", sw, 0.0, nonneg=True),
        range_min=range_min,
        range_max=range_max,
        scale=_num(se, "scale", sw, 1.0, positive=True),
        unit=str(se.get("unit", "m")),
        frame_id=str(se.get("frame_id", "base_scan")),
    )

    room = _table(data, "room", w)
    interior = _points(room.get("interior"), f"{w}room.interior")
    if abs(polygon_area(interior)) < 1e-12:
        raise ScenarioError(f"{w}room.interior: polygon has zero area")
    if polygon_area(interior) < 0:
        interior = tuple(reversed(interior))  # keep counter-clockwise
    thickness = _num(room, "wall_thickness", f"{w}room", 0.05, positive=True)
    if not point_in_polygon(start[0], start[1], interior):
        raise ScenarioError(f"{w}start: ({start[0]}, {start[1]}) is outside room.interior")

    obstacles = []
    obs = data.get("obstacles", [])
    if not isinstance(obs, list):
        raise ScenarioError(f"{w}obstacles: must be an array of tables [[obstacles]]")
    for i, o in enumerate(obs):
        ow = f"{w}obstacles[{i}]"
        if not isinstance(o, dict):
            raise ScenarioError(f"{ow}: must be a table")
        if "polygon" in o:
            poly = _points(o["polygon"], f"{ow}.polygon")
            if not _is_convex(poly):
                raise ScenarioError(f"{ow}.polygon: must be convex (split furniture into convex parts)")
            if polygon_area(poly) < 0:
                poly = tuple(reversed(poly))
            obstacles.append(ObstacleSpec(polygon=poly))
        elif "circle" in o:
            c = o["circle"]
            if not isinstance(c, list) or len(c) != 3 or not all(isinstance(v, int | float) for v in c) or c[2] <= 0:
                raise ScenarioError(f"{ow}.circle: must be [x, y, r] with r > 0")
            obstacles.append(ObstacleSpec(circle=(float(c[0]), float(c[1]), float(c[2]))))
        else:
            raise ScenarioError(f"{ow}: needs 'polygon' or 'circle'")

    obj = None
    if "object" in data:
        ot = _table(data, "object", w)
        obw = f"{w}object"
        obj = ObjectSpec(
            x=_num(ot, "x", obw),
            y=_num(ot, "y", obw),
            radius=_num(ot, "radius", obw, 0.15, positive=True),
            mass=_num(ot, "mass", obw, 3.0, positive=True),
            friction_coefficient=_num(ot, "friction_coefficient", obw, 0.4, nonneg=True),
        )
        if not point_in_polygon(obj.x, obj.y, interior):
            raise ScenarioError(f"{obw}: ({obj.x}, {obj.y}) is outside room.interior")

    acts = data.get("actions")
    if not isinstance(acts, list) or not acts:
        raise ScenarioError(f"{w}actions: missing (an array of tables [[actions]] with name, trans, rot_deg)")
    actions = []
    for i, a in enumerate(acts):
        aw = f"{w}actions[{i}]"
        if not isinstance(a, dict):
            raise ScenarioError(f"{aw}: must be a table")
        name = a.get("name")
        if not isinstance(name, str) or not name:
            raise ScenarioError(f"{aw}.name: missing or not a string")
        actions.append(ActionSpec(name, _num(a, "trans", aw, 0.0), math.radians(_num(a, "rot_deg", aw, 0.0))))
    names = [a.name for a in actions]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{w}actions: duplicate action names {names}")
    rev = _table(data, "reverse", w, required=False)
    for k, v in rev.items():
        if k not in names or v not in names:
            raise ScenarioError(f"{w}reverse.{k}: unknown action in {k!r} -> {v!r} (actions: {', '.join(names)})")

    noise = _parse_noise(_table(data, "noise", w, required=False), f"{w}noise")
    ph = _table(data, "physics", w, required=False)
    pw = f"{w}physics"
    physics = PhysicsSpec(
        dt=_num(ph, "dt", pw, 0.1, positive=True),
        collision_slop=_num(ph, "collision_slop", pw, 0.0005, nonneg=True),
        iterations=int(_num(ph, "iterations", pw, 10, positive=True)),
        stall_fraction=_num(ph, "stall_fraction", pw, 0.2, positive=True),
        stall_steps=int(_num(ph, "stall_steps", pw, 1, positive=True)),
        timeout_factor=_num(ph, "timeout_factor", pw, 2.0, positive=True),
    )
    area = None
    if "area" in data:
        at = _table(data, "area", w)
        aw = f"{w}area"
        area = AreaSpec(_num(at, "x", aw), _num(at, "y", aw), _num(at, "width", aw, positive=True),
                        _num(at, "height", aw, positive=True), _num(at, "cell", aw, 0.5, positive=True))
    pats = _table(data, "patterns", w, required=False)
    cont = _table(pats, "continuous", f"{w}patterns.", required=False) if pats else {}
    cw = f"{w}patterns.continuous"
    continuous = (_num(cont, "trans_max", cw, 1.0, positive=True), _num(cont, "rot_max", cw, 1.57, positive=True))
    for k in cont:
        if k not in ("trans_max", "rot_max", "keep_clear"):
            raise ScenarioError(f"{cw}.{k}: unknown key (known: keep_clear, rot_max, trans_max)")
    keep_clear = _num(cont, "keep_clear", cw, 0.0, nonneg=True)
    known = {"id", "description", "thesis", "robot", "start", "sensors", "room", "obstacles", "object", "actions",
             "reverse", "noise", "physics", "area", "patterns"}
    for k in data:
        if k not in known:
            raise ScenarioError(f"{w}{k}: unknown key (known: {', '.join(sorted(known))})")
    return Scenario(
        id=sid, description=desc, robot=robot, start=start, sensors=sensors, interior=interior,
        wall_thickness=thickness, obstacles=tuple(obstacles), object=obj, actions=tuple(actions),
        reverse=dict(rev), noise=noise, physics=physics, area=area, continuous=continuous, keep_clear=keep_clear, source=source,
        extra={"thesis": data.get("thesis", "")},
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
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not valid TOML ({err})") from err
    return parse_scenario(data, source)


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
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
    "point_in_polygon",
    "polygon_area",
]
