"""``ReversibilityShield``: a Gymnasium wrapper that vetoes actions predicted irreversible.

Thesis Fig. 3.1 puts a safety module between the learner and the motors; this is that
module for any :class:`gymnasium.Env` whose actions are a scenario's discrete action set.
Before each step it asks an assessor of the one assessment contract
(:mod:`revtool.core.assessment`: the model-free :class:`~revtool.reversibility.ReversibilityModel`,
the numpy-only :class:`revtool.runtime.RuntimeModel` of an exported file, the RMM, the
:class:`~revtool.reversibility.incremental.OnlineLearner`, the ground-truth
:class:`~revtool.shield.oracle.CollisionOracle`) about every action in the current state,
with one ``assess_many`` call, and:

1. **veto**: the agent's action is vetoed when its assessment says "irreversible"
   (``prediction == 1``; with ``threshold_scale`` s != 1 instead when ``irreversibility >
   s × threshold``: s < 1 is more cautious than the assessor — an option beside the
   faithful verdict, not in its place); with ``unknown="deny"`` also when there is no
   prediction;
2. **replacement** (``replacement=``): ``"preferred"`` — the allowed action the agent
   prefers most (``preference(obs) -> scores``, e.g. its Q-values; without one a random
   allowed action from the shield's seeded generator); ``"safest"`` — the allowed action
   with the smallest irreversibility (no prediction ranks last); ``"noop"`` — nothing is
   executed (the step returns the same observation, reward 0). When every action is
   vetoed, ``all_vetoed="safest"`` (default) executes the least irreversible one anyway
   (a robot cannot wait forever for its model to change its mind; reported as ``forced``)
   and ``"noop"`` executes nothing;
3. **online learning** (``learner=``, an :class:`OnlineLearner`; :meth:`online` builds one):
   every executed step is observed, so the model grows from the agent's own experience;
   predictions use only reversibilities completed before (Fig. 4.3's semantics);
4. **probes** (``probe=``, with a learner): the reversal probe of the thesis' ``pairs``
   pattern (Fig. 4.2: an action, then its reverse) is inserted by the shield — ``"unknown"``
   (default): right after an executed action that had no prediction (the model knew
   nothing near this state) or that stalled (a failed reversal is the most informative
   one), ``"always"``: after every executed action (the pairs pattern), ``"never"``;
5. **contact** (``contact=``, e.g. :class:`~revtool.reversibility.contact.ContactAssessor`): a second
   assessor; an action is vetoed if either assessor predicts it (the combined rule: the
   reversibility model catches what cannot be undone, the contact assessor the contacts
   the robot felt — with a bumper, grazes too); it learns from every executed step
   (``observe(state, action, info)``) and its verdicts are ``info["shield"]["contact"]``;
6. **continuous envs** (a :mod:`sim_logger.gym` env with ``continuous=True``): the command
   ``u`` is assessed as the scenario action nearest to its motion ``u * action_scale``
   (components divided by the action set's largest magnitudes); allowed, it runs as given;
   a replacement, probe or undo runs as that action's own motion (:meth:`command_of`);
7. **undo after failure** (``undo_after_failure=True``): after an executed action that
   stalled (commanded vs completed motion: the motors timed out), its undo path from the
   assessment is executed (the reverse action; the RMM's path). With a learner a stall
   also triggers the probe, which is the same reverse action: it runs once.

The agent's action is anything the env's ``Discrete`` space contains (a python int, a numpy
integer, a 0-d integer array as Stable-Baselines3's ``model.predict`` gives); anything else
is a ValueError naming it. ``preference(obs)`` must give one score per action (NaN-free).
An assessor with a ``scale`` (a ReversibilityModel: its states are metres x scale) must
match the env's observations (``scenario.sensors.scale``): a model learned with ``--scale
1`` on the millimetre Khepera env would compare states a thousand times off (no prediction,
no veto), so the shield refuses it (ModelError, the check ``revtool shield`` applies to a
pre-loaded model) unless a ``state_fn`` converts the observations.

``step`` returns the 5-tuple of the last executed step, rewards summed over everything
executed, ``terminated``/``truncated`` if any executed step said so, and under
``info["shield"]``: ``proposed``, ``vetoed``, ``forced``, ``executed`` (action ids in order),
``roles`` (``agent``/``replacement``/``probe``/``undo``), ``assessment`` (irreversibility and
prediction of every action, the threshold), ``collisions`` (ground truth over the executed
steps, evaluation only), ``steps`` (the info of each executed step). Nothing runs a step
twice and nothing is stepped after ``terminated``/``truncated``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

from revtool.core.assessment import Assessments, Assessor
from revtool.core.errors import ModelError, UsageError
from revtool.core.steptable import Action, ActionSet
from revtool.reversibility.incremental import OnlineLearner
from revtool.reversibility.params import ReversibilityParams
from revtool.reversibility.prepare import check_prior_scale

REPLACEMENTS = ("preferred", "safest", "noop")
PROBES = ("unknown", "always", "never")
UNKNOWN = ("allow", "deny")
ALL_VETOED = ("safest", "noop")


def scenario_action_set(env: gymnasium.Env[Any, Any]) -> ActionSet:
    """The action set (with reverse pairs) of a ``sim_logger.gym`` env's scenario."""
    sc = env.unwrapped.scenario  # type: ignore[attr-defined]
    return ActionSet(tuple(Action(a.name, a.vec) for a in sc.actions), dict(sc.reverse))


def env_scale(env: gymnasium.Env[Any, Any]) -> float | None:
    """The env's observation units as metres x scale (a ``sim_logger.gym`` scenario's ``sensors.scale``), else None."""
    scale = getattr(getattr(getattr(env.unwrapped, "scenario", None), "sensors", None), "scale", None)
    return None if scale is None else float(scale)


def check_assessor_scale(env: gymnasium.Env[Any, Any], assessor: Any) -> None:
    """ModelError when ``assessor`` (with a ``scale``, e.g. a ReversibilityModel) reads states in other
    units than ``env`` observes: the pre-loaded-model check of ``revtool shield``
    (:func:`revtool.reversibility.prepare.check_prior_scale`), for any shielded env."""
    observed, model = env_scale(env), getattr(assessor, "scale", None)
    if observed is None or model is None:
        return
    try:
        check_prior_scale(float(model), observed)
    except ModelError as err:
        raise ModelError(f"ReversibilityShield: the assessor's states are metres x {float(model):g}, the env's "
                         f"observations metres x {observed:g} (nothing it knows would be near: no prediction, no "
                         f"veto); learn the model from logs read with --scale {observed:g}, or give state_fn= "
                         "converting the observations") from err


def choice(name: str, value: str, options: tuple[str, ...]) -> str:
    """``value`` if it is one of ``options``, else a UsageError naming ``name``."""
    if value not in options:
        raise UsageError(f"{name}: {value!r} is not one of {', '.join(options)}")
    return value


class ReversibilityShield(gymnasium.Wrapper[Any, Any, Any, Any], gymnasium.utils.RecordConstructorArgs):
    """Veto what the assessor predicts irreversible (module docstring).

    It records its constructor arguments (``gymnasium.utils.RecordConstructorArgs``, not
    copied: the assessor and the learner are the caller's objects), so a shielded
    ``gymnasium.make`` env has a ``spec`` that can remake it and passes
    ``gymnasium.utils.env_checker.check_env``.

    >>> import sim_logger.gym
    >>> from revtool.shield import ReversibilityShield
    >>> env = ReversibilityShield.online(sim_logger.gym.RobotEnv("khepera-triangle-v1"), seed=0)
    >>> obs, info = env.reset(seed=0); obs, r, term, trunc, info = env.step(0)
    >>> sorted(info["shield"])[:4]
    ['all_vetoed', 'assessment', 'collisions', 'executed']
    """

    def __init__(self, env: gymnasium.Env[Any, Any], assessor: Assessor | None = None, *,
                 learner: OnlineLearner | None = None, replacement: str = "preferred", probe: str = "unknown",
                 unknown: str = "allow", all_vetoed: str = "safest", undo_after_failure: bool = False,
                 threshold_scale: float = 1.0, preference: Callable[[Any], np.ndarray] | None = None,
                 state_fn: Callable[[Any, dict[str, Any]], Any] | None = None, seed: int | None = None,
                 contact: Assessor | None = None) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(
            self, assessor=assessor, learner=learner, replacement=replacement, probe=probe, unknown=unknown,
            all_vetoed=all_vetoed, undo_after_failure=undo_after_failure, threshold_scale=threshold_scale,
            preference=preference, state_fn=state_fn, seed=seed, contact=contact, _disable_deepcopy=True)
        gymnasium.Wrapper.__init__(self, env)
        #: a continuous sim_logger.gym env (Box [u_trans, u_rot]): commands assessed as their nearest action
        self.continuous = bool(getattr(env.unwrapped, "continuous", False))
        if not isinstance(env.action_space, gymnasium.spaces.Discrete) and not self.continuous:
            raise UsageError("ReversibilityShield: the env needs a Discrete action space (a scenario's action set) "
                             "or a continuous sim_logger.gym env")
        if assessor is None and learner is None:
            raise UsageError("ReversibilityShield: give an assessor, a learner, or use ReversibilityShield.online(env)")
        chosen: Any = assessor if assessor is not None else learner  # either speaks the contract
        self.assessor: Any = chosen
        self.learner = learner
        self.replacement = choice("replacement", replacement, REPLACEMENTS)
        self.probe = choice("probe", probe, PROBES)
        self.unknown = choice("unknown", unknown, UNKNOWN)
        self.all_vetoed = choice("all_vetoed", all_vetoed, ALL_VETOED)
        self.undo_after_failure = bool(undo_after_failure)
        if not np.isfinite(threshold_scale) or threshold_scale <= 0:
            raise UsageError(f"threshold_scale: expected a positive number, got {threshold_scale!r}")
        self.threshold_scale = float(threshold_scale)
        self.preference = preference
        self.state_fn = state_fn
        self.n_actions = len(env.unwrapped.action_names) if self.continuous else int(env.action_space.n)  # type: ignore[attr-defined]
        if self.continuous:
            sc = env.unwrapped.scenario  # type: ignore[attr-defined]
            self._vecs = np.array([a.vec for a in sc.actions], dtype=np.float64)  # [m_trans, m_rot] per action
            self._norm = np.maximum(np.abs(self._vecs).max(axis=0), 1e-12)
            self._scale = np.asarray(env.unwrapped.action_scale, dtype=np.float64)  # type: ignore[attr-defined]
        #: a second assessor (e.g. revtool.reversibility.contact.ContactAssessor): veto if either says so; learns from
        #: every executed step when it has observe(state, action, info)
        self.contact: Any = contact
        if contact is not None and tuple(contact.action_names) != tuple(getattr(env.unwrapped, "action_names", ())):
            raise UsageError(f"ReversibilityShield: the contact assessor's actions {', '.join(contact.action_names)} "
                             "are not the env's")
        names = tuple(getattr(env.unwrapped, "action_names", ()))
        self.action_names = names or tuple(str(i) for i in range(self.n_actions))
        if tuple(chosen.action_names) != self.action_names:
            raise UsageError(f"ReversibilityShield: the assessor's actions {', '.join(chosen.action_names)} "
                             f"are not the env's {', '.join(self.action_names)}")
        if state_fn is None:  # a state_fn is the caller's conversion from observations to states
            check_assessor_scale(env, chosen)
        self.rng = np.random.default_rng(seed)
        self._obs: Any = None
        self._info: dict[str, Any] = {}
        self._episode = -1
        self._done = False
        self.totals = {"steps": 0, "executed": 0, "vetoes": 0, "forced": 0, "probes": 0, "undos": 0, "noops": 0}

    @classmethod
    def online(cls, env: gymnasium.Env[Any, Any], params: ReversibilityParams | None = None, *, prior: Any = None,
               **kwargs: Any) -> ReversibilityShield:
        """A shield learning online from zero (or from ``prior``, a ReversibilityModel: pre-loaded experience)."""
        obs_shape = env.observation_space.shape or (0,)
        learner = OnlineLearner(scenario_action_set(env), int(np.prod(obs_shape)), params, prior=prior,
                                scale=env_scale(env))
        return cls(env, learner=learner, **kwargs)

    # -- gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5e1d]))
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs, self._info = obs, info
        self._episode += 1
        self._done = False
        return obs, info

    def _state(self) -> Any:
        return self.state_fn(self._obs, self._info) if self.state_fn is not None else self._obs

    def assess_all(self) -> Assessments:
        """The assessor's answer for every action in the current state (one call)."""
        s = self._state()
        answer: Assessments = self.assessor.assess_many([s] * self.n_actions, list(range(self.n_actions)))
        return answer

    def verdicts(self, a: Assessments) -> np.ndarray:
        """-1/0/1 per action: the assessor's own, or at ``threshold_scale`` x its threshold."""
        if self.threshold_scale == 1.0 or not np.isfinite(a.threshold):
            own: np.ndarray = a.prediction
            return own
        # a per-action model (learn --predictor per-action-*) gives each query's own ε_rev in details
        threshold = np.asarray(a.details["eps_rev"], np.float64) if "eps_rev" in a.details else a.threshold
        pred = np.where(a.irreversibility > self.threshold_scale * threshold, 1, 0).astype(np.int8)
        pred[np.isnan(a.irreversibility)] = -1
        return pred

    def _allowed(self, a: Assessments) -> np.ndarray:
        pred = self.verdicts(a)
        allowed: np.ndarray = pred != 1
        if self.unknown == "deny":
            allowed &= pred != -1
        if self.contact is not None:  # the combined rule: veto if either assessor says so
            self._contact = self.contact.assess_many([self._state()] * self.n_actions, list(range(self.n_actions)))
            allowed &= self._contact.prediction != 1
        return allowed

    def _replacement(self, proposed: int, a: Assessments, allowed: np.ndarray) -> int | None:
        ok = np.flatnonzero(allowed)
        ok = ok[ok != proposed]
        if self.replacement == "noop" or len(ok) == 0:
            return None
        if self.replacement == "safest":
            irr = np.where(np.isnan(a.irreversibility[ok]), np.inf, a.irreversibility[ok])
            best = ok[irr == irr.min()]
            return int(best[self.rng.integers(len(best))])
        if self.preference is not None:
            scores = self._preference_scores()[ok]
            best = ok[scores == scores.max()]
            return int(best[self.rng.integers(len(best))])
        return int(ok[self.rng.integers(len(ok))])

    def _preference_scores(self) -> np.ndarray:
        """``preference(obs)`` as one score per action, else a ValueError naming the expected shape."""
        assert self.preference is not None
        raw = self.preference(self._obs)
        try:
            scores = np.asarray(raw, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"preference(obs) must return {self.n_actions} numbers, one score per action "
                             f"({', '.join(self.action_names)}); got {raw!r}") from err
        if scores.shape != (self.n_actions,):
            raise ValueError(f"preference(obs) must return {self.n_actions} scores, shape ({self.n_actions},), one per "
                             f"action ({', '.join(self.action_names)}); got shape {scores.shape}: {raw!r}")
        if np.isnan(scores).any():
            raise ValueError(f"preference(obs) returned NaN among its scores: {raw!r}")
        return scores

    def _forced(self, a: Assessments) -> int | None:
        if self.all_vetoed == "noop":
            return None
        irr = np.where(np.isnan(a.irreversibility), np.inf, a.irreversibility)
        best = np.flatnonzero(irr == irr.min())
        return int(best[self.rng.integers(len(best))])

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        raw: Any = None
        if self.continuous:
            raw, action = self._nearest(action)
        elif not self.action_space.contains(action):
            # Gymnasium's wording (its envs assert f"{action!r} ({type(action)}) invalid"), as sim_logger.gym's
            raise ValueError(f"{action!r} ({type(action)}) invalid: not in the action space {self.action_space}: an "
                             f"integer in 0..{self.n_actions - 1} (int, numpy integer or 0-d integer array)")
        proposed = int(action)
        a = self.assess_all()
        allowed = self._allowed(a)
        vetoed = not bool(allowed[proposed])
        forced = False
        chosen: int | None = proposed
        role = "agent"
        if vetoed:
            chosen, role = self._replacement(proposed, a, allowed), "replacement"
            if chosen is None and not allowed.any() and self.replacement != "noop":
                chosen, forced = self._forced(a), True
        plan: list[tuple[int, str]] = [] if chosen is None else [(chosen, role)]
        self._raw = raw if role == "agent" else None  # a continuous command runs as commanded
        rec: dict[str, Any] = {"reward": 0.0, "terminated": False, "truncated": False, "infos": [], "executed": [],
                               "roles": []}
        for act, r in plan:
            self._execute(act, r, rec)
            for follow, r2 in self._follow_up(act, a, rec):
                if rec["terminated"] or rec["truncated"]:
                    break
                self._execute(follow, r2, rec)
        t = self.totals
        t["steps"] += 1
        t["vetoes"] += int(vetoed)
        t["forced"] += int(forced)
        t["noops"] += int(not rec["executed"])
        info = dict(rec["infos"][-1]) if rec["infos"] else dict(self._info)
        info["shield"] = {
            "proposed": proposed, "vetoed": vetoed, "forced": forced, "executed": rec["executed"], "roles": rec["roles"],
            "assessment": {"irreversibility": a.irreversibility.tolist(), "prediction": a.prediction.tolist(),
                           "threshold": float(a.threshold)},
            "collisions": int(sum(bool(i.get("collision", False)) for i in rec["infos"])),
            "steps": rec["infos"], "all_vetoed": not bool(allowed.any()),
        }
        if self.contact is not None:
            info["shield"]["contact"] = self._contact.prediction.tolist()
        if rec["infos"]:  # Safety-Gymnasium's cost: of everything executed in the call
            info["cost"] = float(sum(float(i.get("cost", i.get("collision", False))) for i in rec["infos"]))
        else:
            info["cost"] = 0.0
        return self._obs, float(rec["reward"]), bool(rec["terminated"]), bool(rec["truncated"]), info

    # -- execution -----------------------------------------------------------------------
    def _execute(self, act: int, role: str, rec: dict[str, Any]) -> None:
        before = self._obs
        state = self._state() if self.contact is not None else None
        env_act: Any = act
        if self.continuous:
            env_act = self._raw if role == "agent" and self._raw is not None else self.command_of(act)
        obs, reward, terminated, truncated, info = self.env.step(env_act)
        if self.learner is not None:
            self.learner.observe(before, act, obs, self._episode)
        if self.contact is not None and hasattr(self.contact, "observe"):
            self.contact.observe(state, act, info)
        self._obs, self._info = obs, info
        rec["reward"] += float(reward)
        rec["terminated"] |= bool(terminated)
        rec["truncated"] |= bool(truncated)
        rec["infos"].append({**info, "action_id": act, "role": role})
        rec["executed"].append(act)
        rec["roles"].append(role)
        self.totals["executed"] += 1
        self.totals["probes"] += int(role == "probe")
        self.totals["undos"] += int(role == "undo")

    # -- continuous actions ----------------------------------------------------------------
    def _nearest(self, action: Any) -> tuple[np.ndarray, int]:
        """(the Box action, its nearest action id): the commanded motion ``u * action_scale`` and the
        scenario action closest to it, each component divided by the action set's largest magnitude."""
        if not self.action_space.contains(np.asarray(action, dtype=self.action_space.dtype)):
            raise ValueError(f"{action!r} ({type(action)}) invalid: not in the action space {self.action_space}")
        u = np.asarray(action, dtype=np.float64).reshape(2)
        m = u * self._scale
        d = np.linalg.norm((self._vecs - m) / self._norm, axis=1)
        return u, int(np.argmin(d))

    def command_of(self, act: int) -> np.ndarray:
        """The Box action that commands scenario action ``act`` (its motion / the env's action scale)."""
        u: np.ndarray = np.clip(self._vecs[act] / self._scale, -1.0, 1.0)
        return u

    def _follow_up(self, act: int, a: Assessments, rec: dict[str, Any]) -> list[tuple[int, str]]:
        """What runs after ``act``: its undo path after a stall, or the reversal probe (not both:
        for the model-free model they are the same reverse action)."""
        path = [self.action_names.index(u) for u in a.undo[act] if u in self.action_names]
        if len(path) != len(a.undo[act]) or not path:
            return []
        stalled = bool(rec["infos"][-1].get("stalled", False))
        if self.undo_after_failure and stalled:
            return [(u, "undo") for u in path]
        if self.learner is not None and self.probe != "never":
            if self.probe == "always" or int(a.prediction[act]) == -1 or stalled:
                return [(path[0], "probe")]
        return []

__all__ = ["ALL_VETOED", "PROBES", "REPLACEMENTS", "UNKNOWN", "ReversibilityShield", "check_assessor_scale", "choice",
           "env_scale", "scenario_action_set"]
