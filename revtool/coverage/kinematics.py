"""Ideal kinematics with quasi-static pushing: the benchmark's internal world model.

The thesis' governors predict the effect of an action with "the internal model of the
environment" (§4.2: obstacle avoidance "uses the same internal model ... to predict
collisions"). This module is that model for revtool: the robot footprint (a union of
discs) moves exactly as commanded in small sub-steps; a disc that overlaps the round object
pushes it out along the line of centres (no sliding after contact ends: floor friction
stops it at once); the robot stalls when the object or its own body would enter a wall.

:class:`KinematicWorld` wraps the model into a :class:`~revtool.coverage.world.CoverageWorld`
(optionally with seeded actuation noise). It runs ~100x faster than the physics simulator
and is what the unit tests drive (``revtool coverage --world kinematic`` runs it too);
the benchmark's reported numbers come from the physics simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from revtool.core.angles import wrap_angle
from revtool.coverage.geometry import Footprint
from revtool.coverage.setup import CoverageSetup
from revtool.coverage.world import StepRecord

# A stand-alone default: a Scitos-like round body with a rear compartment. The benchmark
# itself always takes the footprint from the scenario (revtool.coverage.setup).
SCITOS_FOOTPRINT = Footprint(discs=((0.0, 0.0, 0.27), (-0.3, 0.0, 0.2)))


@dataclass(frozen=True)
class Outcome:
    """Result of simulating one action in the kinematic model."""

    pose: tuple[float, float, float]
    object: tuple[float, float]
    collision: bool
    path: np.ndarray  # (K, 2) centre positions

    def object_moved(self, start: tuple[float, float], tol: float = 1e-3) -> bool:
        return math.hypot(self.object[0] - start[0], self.object[1] - start[1]) > tol


@dataclass(frozen=True)
class KinematicModel:
    """Quasi-static push model; ``walls`` = room interior ``(xmin, ymin, xmax, ymax)`` or None."""

    footprint: Footprint = SCITOS_FOOTPRINT
    object_radius: float = 0.15
    walls: tuple[float, float, float, float] | None = None
    step_trans: float = 0.01  # m per sub-step
    step_rot: float = math.radians(1.0)  # rad per sub-step

    def _discs_world(self, pose: np.ndarray) -> np.ndarray:
        d = self.footprint.array()
        c, s = math.cos(pose[2]), math.sin(pose[2])
        x = pose[0] + c * d[:, 0] - s * d[:, 1]
        y = pose[1] + s * d[:, 0] + c * d[:, 1]
        return np.stack([x, y, d[:, 2]], axis=1)

    def _robot_in_wall(self, discs: np.ndarray) -> bool:
        if self.walls is None:
            return False
        xmin, ymin, xmax, ymax = self.walls
        r = discs[:, 2]
        return bool(np.any((discs[:, 0] - r < xmin) | (discs[:, 0] + r > xmax) | (discs[:, 1] - r < ymin) | (discs[:, 1] + r > ymax)))

    def _object_in_wall(self, o: np.ndarray) -> bool:
        if self.walls is None:
            return False
        xmin, ymin, xmax, ymax = self.walls
        r = self.object_radius
        return bool(o[0] - r < xmin or o[0] + r > xmax or o[1] - r < ymin or o[1] + r > ymax)

    def _push(self, discs: np.ndarray, o: np.ndarray) -> np.ndarray:
        # Two passes so that contact with two discs at once is resolved.
        for _ in range(2):
            diff = o[None, :] - discs[:, :2]
            dist = np.hypot(diff[:, 0], diff[:, 1])
            need = discs[:, 2] + self.object_radius
            hit = dist < need
            if not hit.any():
                break
            k = int(np.argmax(np.where(hit, need - dist, -np.inf)))
            if dist[k] < 1e-12:  # degenerate: push straight ahead of the disc
                diff[k] = (1.0, 0.0)
                dist[k] = 1.0
            o = discs[k, :2] + diff[k] / dist[k] * need[k]
        return o

    def simulate(self, pose: tuple[float, float, float], obj: tuple[float, float], vec: tuple[float, float]) -> Outcome:
        """Execute motion ``vec = (m_trans, m_rot)`` from ``pose`` with the object at ``obj``."""
        p = np.asarray(pose, dtype=np.float64).copy()
        o = np.asarray(obj, dtype=np.float64).copy()
        trans, rot = float(vec[0]), float(vec[1])
        n = max(1, math.ceil(abs(trans) / self.step_trans), math.ceil(abs(rot) / self.step_rot))
        dt, dr = trans / n, rot / n
        path = [p[:2].copy()]
        collision = False
        for _ in range(n):
            q = p.copy()
            q[0] += dt * math.cos(q[2])
            q[1] += dt * math.sin(q[2])
            q[2] += dr
            discs = self._discs_world(q)
            o_new = self._push(discs, o)
            if self._robot_in_wall(discs) or self._object_in_wall(o_new):
                collision = True  # motors stall; the command times out (App. A §III)
                break
            p, o = q, o_new
            if dt != 0.0:
                path.append(p[:2].copy())
        p[2] = float(wrap_angle(p[2]))
        if len(path) == 1:
            path.append(p[:2].copy())
        return Outcome(pose=(float(p[0]), float(p[1]), float(p[2])), object=(float(o[0]), float(o[1])), collision=collision, path=np.asarray(path))

    def object_moves(self, pose: tuple[float, float, float], obj: tuple[float, float], vec: tuple[float, float], tol: float = 1e-3) -> bool:
        """Whether the action is predicted to move the object (walls ignored).

        An object already within reach at the start (the inflated object of a cautious
        prediction, closer than its margin) is first put where the body leaves it; only
        motion from there counts, so an action that moves away from it is not a push.
        """
        free = KinematicModel(self.footprint, self.object_radius, None, self.step_trans, self.step_rot)
        o = np.asarray(obj, dtype=np.float64)
        start = free._push(free._discs_world(np.asarray(pose, dtype=np.float64)), o)
        o0 = (float(start[0]), float(start[1]))
        return free.simulate(pose, o0, vec).object_moved(o0, tol)


class KinematicWorld:
    """A :class:`~revtool.coverage.world.CoverageWorld` on the kinematic model.

    Geometry, start pose, action set and speeds come from ``setup`` (the scenario).
    Durations follow velocity control at the nominal speed and turn rate (a stalled command
    still takes its full time: it times out). ``noise`` = relative std of the achieved
    translation/rotation (seeded by ``seed``); 0 gives exact motion.
    """

    def __init__(self, setup: CoverageSetup, object_xy: tuple[float, float], *, noise: float = 0.0, seed: int = 0) -> None:
        self.setup = setup
        self.scenario = f"{setup.scenario}/kinematic"
        self.area = setup.area
        self.room = setup.room
        self.model = KinematicModel(setup.footprint, setup.object_radius, setup.room)
        self.footprint = setup.footprint
        self.object_radius = setup.object_radius
        self.actions = dict(setup.actions)
        self._pose: tuple[float, float, float] = (float(setup.start[0]), float(setup.start[1]), float(setup.start[2]))
        self._obj = (float(object_xy[0]), float(object_xy[1]))
        self._t = 0
        self.noise = noise
        self._rng = np.random.default_rng(seed)

    def pose(self) -> tuple[float, float, float]:
        return self._pose

    def object_position(self) -> tuple[float, float]:
        return self._obj

    def time_ns(self) -> int:
        return self._t

    def step(self, action: str) -> StepRecord:
        trans, rot = self.actions[action]
        if self.noise > 0.0:
            trans *= 1.0 + self.noise * float(self._rng.standard_normal())
            rot *= 1.0 + self.noise * float(self._rng.standard_normal())
        before, obj_before = self._pose, self._obj
        out = self.model.simulate(before, obj_before, (trans, rot))
        cmd_t, cmd_r = self.actions[action]
        duration = abs(cmd_t) / self.setup.v + abs(cmd_r) / self.setup.w
        start = self._t
        self._t = start + round(duration * 1e9)
        self._pose, self._obj = out.pose, out.object
        return StepRecord(action, start, self._t, before, out.pose, obj_before, out.object, out.collision, out.path)


__all__ = ["SCITOS_FOOTPRINT", "KinematicModel", "KinematicWorld", "Outcome"]
