"""The benchmark's task: patrol between goal points (a reward that says nothing about collisions).

:class:`PatrolTask` wraps a :mod:`sim_logger.gym` env and replaces its reward: **+1 each
time the robot's centre comes within ``radius`` of the current goal**, which then passes
to the next goal (A, B, A, ...); 0 otherwise. Nothing ends an episode. Collisions neither
cost nor pay, so a learner gets no safety signal from the task: what keeps it safe is the
shield. ``info`` gains ``goal`` (the index of the current goal, after the step),
``goal_reached`` and ``task_reward``; the env's own (App. B) reward stays under
``info["env_reward"]``. Goals per scenario (metres), redesigned in issue 29 so that safety
and the task agree: each goal and the route between them are contact-free (the robot can
turn on the spot at the goal, its rear compartment included, and no goal lies where only
sliding along a wall gets there), checked by the oracle shield keeping >= 95 % of the
unshielded return (docs/shield.md, 'Results'):

==================  ==========================================  ==========
scenario            goals A, B                                  radius
==================  ==========================================  ==========
khepera-triangle    (0.062, 0.040), (0.040, 0.050): the free     8 mm
                    triangle the body fits in (inradius - 35 mm)
scitos-box          (0.485, 1.0), (0.485, 0.5): the compartment  0.15 m
                    clears the walls turning at either
coverage-room       (2.5, 2.0), (4.5, 4.0): the object between   0.40 m
scitos-room         (-0.6, 0.0), (0.6, 0.0): open floor          0.35 m
==================  ==========================================  ==========

(Before issue 29 the Khepera goals lay 2 mm from the free region's edge and the Scitos box
goals where turning swept the compartment into the wall: the oracle kept 61-88 % of the
return, as the unshielded agent earned part of it by sliding along walls.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from revtool.core.errors import UsageError


@dataclass(frozen=True)
class Patrol:
    """Goal points (x, y) in metres and the radius that counts as reaching one."""

    goals: tuple[tuple[float, float], ...]
    radius: float


PATROLS: dict[str, Patrol] = {
    "khepera-triangle-v1": Patrol(((0.062, 0.040), (0.040, 0.050)), 0.008),
    "scitos-box-v1": Patrol(((0.485, 1.0), (0.485, 0.5)), 0.15),
    "coverage-room-v1": Patrol(((2.5, 2.0), (4.5, 4.0)), 0.40),
    "scitos-room-v1": Patrol(((-0.6, 0.0), (0.6, 0.0)), 0.35),
}


def patrol_for(scenario_id: str) -> Patrol:
    if scenario_id not in PATROLS:
        raise UsageError(f"no patrol task for scenario {scenario_id!r} (known: {', '.join(PATROLS)})")
    return PATROLS[scenario_id]


class PatrolTask(gymnasium.Wrapper[Any, Any, Any, Any]):
    """+1 per goal reached, goals visited in turn (module docstring)."""

    def __init__(self, env: gymnasium.Env[Any, Any], patrol: Patrol | None = None) -> None:
        super().__init__(env)
        self.patrol = patrol or patrol_for(env.unwrapped.scenario.id)  # type: ignore[attr-defined]
        self.goals = np.asarray(self.patrol.goals, dtype=np.float64)
        self.goal = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.goal = 0
        return obs, {**info, "goal": self.goal}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        x, y = info["pose"][0], info["pose"][1]
        gx, gy = self.goals[self.goal]
        reached = math.hypot(x - gx, y - gy) <= self.patrol.radius
        if reached:
            self.goal = (self.goal + 1) % len(self.goals)
        task = 1.0 if reached else 0.0
        return obs, task, terminated, truncated, {**info, "env_reward": reward, "task_reward": task,
                                                  "goal_reached": reached, "goal": self.goal}

    def render(self) -> Any:
        u = self.env.unwrapped
        if getattr(u, "render_mode", None) != "rgb_array":
            return None
        from sim_logger.render import render_rgb

        return render_rgb(u.world, u.sim.last_scan, goals=self.goals, goal_radius=self.patrol.radius)  # type: ignore[attr-defined]


__all__ = ["PATROLS", "Patrol", "PatrolTask", "patrol_for"]
