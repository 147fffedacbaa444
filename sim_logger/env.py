"""A Gymnasium-style environment over :class:`sim_logger.world.World` (no gymnasium needed).

    env = SimEnv("khepera-triangle-v1")
    obs, info = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(env.action_names.index("F"))

It follows Gymnasium's ``Env`` protocol (``reset(seed=, options=) -> (obs, info)``,
``step(action) -> (obs, reward, terminated, truncated, info)``, ``action_names``,
``observation_shape``) so it can be wrapped by ``gymnasium.Env`` or used as is; gymnasium
itself is not a dependency. Observations are the range readings multiplied by the
scenario's ``scale`` with ``+inf`` (no return) replaced by ``range_max * scale`` and ``-inf``
(closer than range_min) by ``range_min * scale``, as revtool's log reader does; the reward
is the App. B reward; ``terminated`` is always False (collisions do not end an episode in
the thesis experiments); ``truncated`` becomes True after ``max_steps`` steps (if given).
``info`` carries the ground truth: ``collision``, ``stalled``, ``completed``, ``pose``
(after the step), ``pose_before``, ``command`` (commanded ``[m_trans, m_rot]``),
``odom_delta`` (what wheel odometry saw), ``achieved_delta`` (the completed motion) and, in
the coverage room, ``object``. :mod:`sim_logger.gym` has the registered ``gymnasium.Env``
classes built on this one.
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
        self.last_scan: np.ndarray | None = None

    def _obs(self) -> np.ndarray:
        s = self.scenario.sensors
        r = self.last_scan = self.world.scan()  # metres, REP 117 (kept for rendering)
        r = np.where(np.isposinf(r), s.range_max, np.where(np.isneginf(r), s.range_min, r))
        return np.asarray(r * s.scale, np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Restart at the start pose (``options``: ``pose``, ``object_position``); reseed if ``seed``."""
        opts = options or {}
        self.world.reset(seed=seed, pose=opts.get("pose"), object_position=opts.get("object_position"))
        self._t = 0
        return self._obs(), {"pose": self.world.pose, "object": self.world.object_position}

    def step(self, action: int | str | np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Execute an action (an index, a label, or a vector ``[m_trans, m_rot]``)."""
        r = self.world.execute(action)
        self._t += 1
        truncated = self.max_steps is not None and self._t >= self.max_steps
        info = {
            "collision": r.collision, "stalled": r.stalled, "completed": r.completed, "pose": r.pose_after,
            "pose_before": r.pose_before, "command": r.command, "odom_delta": r.odom_delta,
            "achieved_delta": r.achieved_delta, "action": r.action, "object": r.object_after,
        }
        return self._obs(), r.reward, False, truncated, info


__all__ = ["SimEnv"]
