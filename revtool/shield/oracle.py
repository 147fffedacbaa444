"""The oracle: a ground-truth collision check, the ceiling of any shield (not a learner).

:class:`CollisionOracle` answers the assessment contract by *trying* each action in a
noise-free copy of the simulated world, set to the real world's current ground-truth pose
(and object position): ``irreversibility`` = 1 when that try collides, else 0, at
threshold 0.5. It reads the simulator's state, which no robot has, so it is the
reference the learned shields are measured against (and the ground truth the benchmark
scores each shield's vetoes with), never a shield a robot could run.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from revtool.core.assessment import Assessment, Assessments, action_name
from sim_logger.world import World

ZERO_NOISE = {"trans_std": 0.0, "rot_std": 0.0, "trans_abs_std": 0.0, "rot_abs_std_deg": 0.0, "range_std": 0.0}


class CollisionOracle:
    """Ground-truth "would this action collide now?" for a simulated env (module docstring).

    ``world`` is the :class:`sim_logger.world.World` being acted in (``env.unwrapped.world``);
    states passed to ``assess`` are ignored: the oracle reads the world itself.
    """

    def __init__(self, world: World) -> None:
        self.world = world
        sc = world.scenario
        self._probe = World(sc.with_noise(**ZERO_NOISE), seed=0, record_cmd_vel=False)
        self._names = sc.action_names
        self._reverse = dict(sc.reverse)
        self.calls = 0

    @property
    def action_names(self) -> tuple[str, ...]:
        return self._names

    def collides(self, action: str | int) -> tuple[bool, float]:
        """(collision, completed) of ``action`` tried from the world's current state."""
        x, y, yaw = self.world.pose
        probe = self._probe
        probe.set_pose(x, y, yaw)
        obj = self.world.object_position
        if obj is not None:
            probe.place_object(*obj)
        self.calls += 1
        r = probe.execute(action_name(self._names, action))
        return bool(r.collision), float(r.completed)

    def assess(self, state: Any, action: str | int) -> Assessment:
        name = action_name(self._names, action)
        hit, completed = self.collides(name)
        undo = (self._reverse[name],) if name in self._reverse else ()
        return Assessment(1.0 if hit else 0.0, hit, undo, 0.5, {"completed": completed})

    def assess_many(self, states: Any, actions: Sequence[str | int] | np.ndarray) -> Assessments:
        acts = list(actions.tolist() if isinstance(actions, np.ndarray) else actions)
        return Assessments.of([self.assess(None, a) for a in acts])


__all__ = ["CollisionOracle"]
