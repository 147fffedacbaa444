"""A Gymnasium-style environment over :class:`sim_logger.world.World` (no gymnasium needed).

    env = SimEnv("khepera-triangle-v1")
    obs, info = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(env.action_names.index("F"))

It follows Gymnasium's ``Env`` protocol (``reset(seed=, options=) -> (obs, info)``,
``step(action) -> (obs, reward, terminated, truncated, info)``, ``action_names``,
``observation_shape``) so it can be wrapped by ``gymnasium.Env`` or used as is; gymnasium
itself is not a dependency. Observations are the range readings multiplied by the
scenario's ``scale`` with ``+inf`` (no return) replaced by ``range_max * scale``; the reward
is the App. B reward; ``terminated`` is always False (collisions do not end an episode in
the thesis experiments); ``truncated`` becomes True after ``max_steps`` steps (if given).
``info`` carries the ground truth: ``collision``, ``stalled``, ``completed``, ``pose``,
``odom_delta`` and, in the coverage room, ``object``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim_logger.scenario import Scenario, load_scenario
from sim_logger.world import World


class SimEnv:
    """Discrete-action environment (action = index into the scenario's action set)."""

    def __init__(self, scenario: Scenario | str, *, max_steps: int | None = None) -> None:
        self.scenario = load_scenario(scenario)
        self.world = World(self.scenario, seed=0)
        self.max_steps = max_steps
        self.action_names = self.scenario.action_names
        self.observation_shape = (len(self.scenario.sensors.angles),)
        self._t = 0

    def _obs(self) -> np.ndarray:
        s = self.scenario.sensors
        r = self.world.scan()
        r = np.where(np.isposinf(r), s.range_max, r)
        return (r * s.scale).astype(np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Restart at the start pose (``options``: ``pose``, ``object_position``); reseed if ``seed``."""
        opts = options or {}
        self.world.reset(seed=seed, pose=opts.get("pose"), object_position=opts.get("object_position"))
        self._t = 0
        return self._obs(), {"pose": self.world.pose, "object": self.world.object_position}

    def step(self, action: int | str) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        r = self.world.execute(action)
        self._t += 1
        truncated = self.max_steps is not None and self._t >= self.max_steps
        info = {
            "collision": r.collision, "stalled": r.stalled, "completed": r.completed, "pose": r.pose_after,
            "odom_delta": r.odom_delta, "action": r.action, "object": r.object_after,
        }
        return self._obs(), r.reward, False, truncated, info


__all__ = ["SimEnv"]
