"""Gymnasium environments for the simulator's scenarios (registered ids ``revtool/<scenario>``).

Importing this module registers, with :func:`gymnasium.register`::

    revtool/khepera-triangle-v1          Discrete(4)  F B L R    Box(8,)   mm (x1000), 0..100
    revtool/scitos-box-v1                Discrete(4)  F B L R    Box(4,)   mm (x1000), 0..5000
    revtool/scitos-room-v1               Discrete(4)  F B L R    Box(421,) m, 0.05..30
    revtool/coverage-room-v1             Discrete(6)  f F b B L R  Box(421,) m, 0.05..30
    revtool/l-arena-v1                   Discrete(4)  F B L R    Box(12,)  mm (x1000), 0..1500
    revtool/pentagon-pillar-v1           Discrete(4)  F B L R    Box(6,)   mm (x1000), 0..400
    revtool/<scenario>-continuous-v1     Box(-1, 1, (2,)) x [1 m, 1.57 rad]  (every scenario above)

so ``gymnasium.make("revtool/khepera-triangle-v1")`` works after ``import sim_logger.gym``,
or without the import as ``gymnasium.make("sim_logger.gym:revtool/khepera-triangle-v1")``
(Gymnasium imports the module named before the colon). Gymnasium 1.x loads no env plugins:
its ``gymnasium/envs/__init__.py`` registers only its own envs (checked on 1.4.0; 0.26-0.29
read the ``gymnasium.envs`` entry-point group, 1.0 dropped it), so an entry point in
``pyproject.toml`` would be dead metadata and the ``module:id`` form is the way
(``tests/test_gym.py`` runs it in a process that imports only gymnasium). A scenario file of your own: ``make_env("my-room.toml")``, or
``register_scenario("my-room.toml")`` -> ``"revtool/my-room-v1"`` for ``gymnasium.make``.

:class:`RobotEnv` is a :class:`gymnasium.Env` over :class:`sim_logger.env.SimEnv` (the same
physics, world and action execution as the logged runs):

- actions: ``Discrete(K)``, index into the scenario's action set (``env.action_names``):
  whatever the space contains (``env.action_space.contains(a)``: a python int, a numpy
  integer scalar, a 0-d integer array such as Stable-Baselines3's ``model.predict`` returns);
  anything else is refused with a ValueError naming the action (floats, bools... as
  Gymnasium's own spaces decide, e.g. ``3.0`` and ``np.array([3])`` are not members);
  or with ``continuous=True`` a ``Box(-1, 1, (2,))``: ``[u_trans, u_rot]`` scaled by the
  scenario's continuous-pattern limits to ``[m_trans, m_rot] = [u_trans * trans_max,
  u_rot * rot_max]`` (Gymnasium's advice: a symmetric, normalised space; ``info["command"]``
  has the motion in metres and radians; executed translation, then rotation);
- observations: ``Box`` of the range readings in the scenario's units (metres x
  ``sensors.scale``), ``+inf`` (no return, REP 117) as ``range_max``, ``-inf`` as
  ``range_min`` — the states revtool's log reader builds from the same scans;
- ``reset(seed=)`` seeds the environment's one :class:`numpy.random.Generator`
  (``self.np_random``), which the world draws all actuation and sensing noise from, so the
  same seed and actions give the same rollout (bit for bit) in any process; ``options``
  may give ``pose`` ``(x, y, yaw)`` (metres, metres, radians: finite, the robot inside the
  room, clear of walls and furniture) and, in the coverage room, ``object_position``
  ``(x, y)`` (finite, inside the room); anything else is a ValueError naming the option
  and the expected shape, raised before the world changes;
- ``step`` returns ``(obs, reward, terminated, truncated, info)``: reward = the App. B
  reward (completed fraction, negative on a collision); ``terminated`` is False by default
  (a collision does not end a thesis run; ``terminate_on_collision=True`` ends the episode
  there); registered ids truncate after
  ``max_episode_steps`` = 5200 (the thesis' run length) through Gymnasium's ``TimeLimit``;
- ``info``: ``collision`` (ground truth, for evaluation), ``stalled``, ``completed``,
  ``command`` (commanded motion), ``odom_delta`` (what wheel odometry saw),
  ``achieved_delta`` (completed motion), ``pose_before``, ``pose`` (x, y, yaw after),
  ``action`` (label) and, in the coverage room, ``object`` (x, y); ``cost``: 1.0 on a
  collision, else 0.0 (Safety-Gymnasium's per-step cost, for constrained RL; ground truth
  like ``collision``); ``bumper`` (robots with a bumper ring: the Scitos G5, or
  ``bumper=True``): the ring was pressed during the step — the robot's own contact sensing
  (a full ring reports every contact its commanded motion drives into, which is the
  simulator's collision rule: so it equals ``collision``); robots without one (the
  Khepera's IR ring, the small diff-drives) have no ``bumper`` key: a learner there has
  ``stalled`` (its motor controller timed out) as its own contact signal;
- ``terminate_on_collision=True`` (opt-in): ``terminated`` becomes True on a collision
  (default False: the thesis' runs go on after a contact);
- ``render_mode="rgb_array"``: a top-down picture (:func:`sim_logger.render.render_rgb`).

``noise`` replaces values of the scenario's ``[noise]`` table (same keys), e.g. a noisier
copy of the world for evaluating a model learned in the nominal one.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from sim_logger.env import SimEnv
from sim_logger.scenario import Scenario, list_scenarios, load_scenario, point_in_polygon

NAMESPACE = "revtool"
#: steps per episode of the registered ids (the thesis' 5200-step runs, Figs. 4.4, 4.5)
MAX_EPISODE_STEPS = 5200
ENTRY_POINT = "sim_logger.gym:RobotEnv"
#: robots with a bumper ring (``info["bumper"]``): the Scitos G5 (sim_logger.robot_style's bumper)
BUMPER_ROBOTS = frozenset({"scitos-g5"})


class RobotEnv(gymnasium.Env[np.ndarray, Any]):
    """A scenario of the simulator as a :class:`gymnasium.Env` (see the module docstring).

    >>> import gymnasium, sim_logger.gym
    >>> env = gymnasium.make("revtool/khepera-triangle-v1")
    >>> obs, info = env.reset(seed=1); env.unwrapped.action_names
    ('F', 'B', 'L', 'R')
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium.Env declares it so)

    def __init__(self, scenario: Scenario | str | Path = "khepera-triangle-v1", *, continuous: bool = False,
                 noise: Mapping[str, float] | None = None, render_mode: str | None = None,
                 terminate_on_collision: bool = False, bumper: bool | None = None) -> None:
        sc = load_scenario(scenario)
        if noise:
            sc = sc.with_noise(**dict(noise))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not supported (supported: rgb_array)")
        self.scenario = sc
        self.sim = SimEnv(sc)
        self.render_mode = render_mode
        self.continuous = bool(continuous)
        self.terminate_on_collision = bool(terminate_on_collision)
        #: the robot has a bumper ring (None: the scenario's robot decides, BUMPER_ROBOTS)
        self.bumper = sc.robot.name in BUMPER_ROBOTS if bumper is None else bool(bumper)
        self.action_names = sc.action_names
        s = sc.sensors
        n = len(s.angles)
        self.observation_space = spaces.Box(low=s.range_min * s.scale, high=s.range_max * s.scale, shape=(n,),
                                            dtype=np.float64)
        self.action_scale = np.array(sc.continuous, dtype=np.float64)  # [trans_max (m), rot_max (rad)]
        if self.continuous:
            self.action_space: spaces.Space[Any] = spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float64)
        else:
            self.action_space = spaces.Discrete(len(sc.actions))

    @property
    def world(self) -> Any:
        """The :class:`sim_logger.world.World` being simulated (ground truth)."""
        return self.sim.world

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = set(opts) - {"pose", "object_position"}
        if unknown:
            raise ValueError(f"reset options: unknown key(s) {', '.join(sorted(unknown))} (known: object_position, pose)")
        if opts.get("pose") is not None:
            opts["pose"] = self._pose_option(opts["pose"])
        if opts.get("object_position") is not None:
            opts["object_position"] = self._object_option(opts["object_position"])
        # The world draws its noise from the env's generator: one generator per env, seeded
        # by reset(seed=) exactly like World(seed) seeds its own (PCG64(SeedSequence(seed))).
        # (World.reset without a seed keeps the generator it has.)
        self.sim.world.rng = self.np_random
        obs, info = self.sim.reset(options=opts)
        return obs, self._clean(info)

    @staticmethod
    def _numbers(name: str, value: Any, n: int, shape: str) -> np.ndarray:
        """``value`` as ``n`` finite floats, else a ValueError naming the option and the shape."""
        try:
            a = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (n,) or isinstance(value, str | bytes):
            got = f"shape {a.shape}" if a is not None and not isinstance(value, str | bytes) else type(value).__name__
            raise ValueError(f"reset options: {name} must be {n} numbers {shape}; got {value!r} ({got})")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"reset options: {name} must be {n} finite numbers {shape}; got {value!r}")
        return a

    def _pose_option(self, value: Any) -> tuple[float, float, float]:
        sc = self.scenario
        x, y, yaw = (float(v) for v in self._numbers("pose", value, 3, "(x, y, yaw) in metres, metres, radians"))
        if not self.sim.world.inside((x, y, yaw)):
            raise ValueError(f"reset options: pose ({x:g}, {y:g}) is outside the room of {sc.id} or inside its "
                             "furniture (the robot's centre must be in the walls' interior)")
        # the same clearance World.reset asks of a start pose, checked before anything is rebuilt
        if self.sim.world.caster.clearance(x, y) < sc.robot.radius - sc.physics.collision_slop:
            raise ValueError(f"reset options: pose ({x:g}, {y:g}) puts the robot (radius {sc.robot.radius:g} m) "
                             f"into a wall or furniture of {sc.id}")
        return (x, y, yaw)

    def _object_option(self, value: Any) -> tuple[float, float]:
        sc = self.scenario
        if sc.object is None:
            raise ValueError(f"reset options: object_position: {sc.id} has no movable object (only the coverage room has one)")
        x, y = (float(v) for v in self._numbers("object_position", value, 2, "(x, y) in metres"))
        if not bool(point_in_polygon(x, y, sc.interior)):
            raise ValueError(f"reset options: object_position ({x:g}, {y:g}) is outside the room of {sc.id}")
        return (x, y)

    @staticmethod
    def _clean(info: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in info.items() if v is not None}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.continuous:
            a = np.asarray(action, dtype=np.float64).reshape(-1)
            if a.shape != (2,) or not np.all(np.isfinite(a)):
                raise ValueError(f"action must be [u_trans, u_rot] (two finite numbers in [-1, 1]), got {action!r}")
            obs, reward, terminated, truncated, info = self.sim.step(np.clip(a, -1.0, 1.0) * self.action_scale)
        else:
            if not self.action_space.contains(action):
                raise ValueError(invalid_action(action, self.action_space))
            obs, reward, terminated, truncated, info = self.sim.step(int(action))
        info = self._clean(info)
        hit = bool(info["collision"])
        info["cost"] = 1.0 if hit else 0.0  # Safety-Gymnasium's per-step cost
        if self.bumper:
            info["bumper"] = hit  # a full ring: pressed by every contact the command drives into
        if self.terminate_on_collision and hit:
            terminated = True
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from sim_logger.render import render_rgb

        return render_rgb(self.sim.world, self.sim.last_scan)


def invalid_action(action: Any, space: spaces.Space[Any]) -> str:
    """The message for an action ``space`` does not contain (Gymnasium's ``f"{action!r} ({type(action)}) invalid"``)."""
    what = f"{action!r} ({type(action)}) invalid"
    if isinstance(space, spaces.Discrete):
        lo, hi = int(space.start), int(space.start + space.n - 1)
        return (f"{what}: not in the action space {space}: an integer in {lo}..{hi} (int, numpy integer or 0-d "
                "integer array)")
    return f"{what}: not in the action space {space}"


def make_env(scenario: Scenario | str | Path, *, continuous: bool = False, noise: Mapping[str, float] | None = None,
             render_mode: str | None = None, max_episode_steps: int | None = None,
             terminate_on_collision: bool = False, bumper: bool | None = None) -> gymnasium.Env[np.ndarray, Any]:
    """A :class:`RobotEnv` for a built-in scenario id or a scenario ``.toml`` of your own.

    With ``max_episode_steps`` it is wrapped in :class:`gymnasium.wrappers.TimeLimit`.
    """
    env: gymnasium.Env[np.ndarray, Any] = RobotEnv(scenario, continuous=continuous, noise=noise,
                                                   render_mode=render_mode,
                                                   terminate_on_collision=terminate_on_collision, bumper=bumper)
    if max_episode_steps is not None:
        env = gymnasium.wrappers.TimeLimit(env, max_episode_steps=int(max_episode_steps))
    return env


def env_id(scenario_id: str, *, continuous: bool = False) -> str:
    """``"revtool/<scenario>"`` (continuous: ``revtool/<name>-continuous-v<N>``)."""
    if continuous:
        name, version = scenario_id.rsplit("-v", 1)
        return f"{NAMESPACE}/{name}-continuous-v{version}"
    return f"{NAMESPACE}/{scenario_id}"


def register_scenario(scenario: str | Path, *, continuous: bool = False,
                      max_episode_steps: int | None = MAX_EPISODE_STEPS) -> str:
    """Register a scenario (built-in id or ``.toml`` path) with Gymnasium; return its id."""
    sc = load_scenario(scenario)
    eid = env_id(sc.id, continuous=continuous)
    source = str(scenario) if str(scenario).endswith(".toml") or Path(str(scenario)).is_file() else sc.id
    kwargs: dict[str, Any] = {"scenario": source}
    if continuous:
        kwargs["continuous"] = True
    if eid in gymnasium.registry:
        del gymnasium.registry[eid]  # re-registering the same file (e.g. after editing it)
    gymnasium.register(id=eid, entry_point=ENTRY_POINT, kwargs=kwargs, max_episode_steps=max_episode_steps)
    return eid


def registered_ids() -> tuple[str, ...]:
    """The ids this module registers for the built-in scenarios (discrete, then continuous)."""
    return (*(env_id(s) for s in list_scenarios()), *(env_id(s, continuous=True) for s in list_scenarios()))


def _register_builtin() -> None:
    for s in list_scenarios():
        for cont in (False, True):
            if env_id(s, continuous=cont) not in gymnasium.registry:
                register_scenario(s, continuous=cont)


_register_builtin()

__all__ = ["BUMPER_ROBOTS", "MAX_EPISODE_STEPS", "NAMESPACE", "RobotEnv", "env_id", "invalid_action", "make_env", "register_scenario",
           "registered_ids"]
