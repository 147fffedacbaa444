"""The safe-exploration benchmark (``revtool shield``): agents learning a task, with and without a shield.

For each scenario, agent and seed, one run of ``steps`` time steps of the patrol task
(:mod:`.tasks`) in a **noisier copy of the world** (every actuation and sensing noise std of
the scenario × ``noise_factor``, 2 by default: "reality" for a model learned in
"simulation") under each condition:

- ``none`` — no shield (the reference);
- ``online`` — :meth:`ReversibilityShield.online` from zero: the model-free model learned
  from the agent's own steps, reversal probes on the ``unknown`` schedule, ``auto``
  thresholds from the past;
- ``preloaded`` — the same shield starting from a model learned (``revtool learn``
  defaults) on a ``pairs`` log of the nominal simulator (App. B test 3's "pre-loaded
  experience"; it keeps learning online);
- ``contact`` — :class:`~.contact.ContactAssessor` alone, learning online from zero from
  the robot's bumper (Scitos G5), else its stalls (Khepera);
- ``combined`` — ``online`` and ``contact`` together: vetoed if either assessor says so;
- ``combined-preloaded`` — ``preloaded`` and a contact assessor pre-loaded in the nominal
  world (the same ``pairs`` pattern, ``train_steps`` steps, its own bumper/stall signal);
  both keep learning;
- ``oracle`` — :class:`~.oracle.CollisionOracle`, the ground-truth collision check (the
  ceiling; a robot does not have it);
- ``rmm`` — scenarios with a movable object (the coverage room): the world-model-based
  RMM (:class:`revtool.rmm.RMM` on the nominal outcome model with a cycle table of paths
  of up to ``rmm_depth`` actions) decides from the ground-truth robot pose and object
  position; vetoed when ``C(s, a) < C_rev``.

A time step is one executed action (the agent's, a replacement, a probe or an undo) or
one no-op; every condition gets the same number. Per time step the run records the
ground-truth collision, whether it stalled, the task reward and what the shield did; per
agent decision, the shield's veto and the oracle's verdict on the proposed action (so
vetoes are scored as predictions: recall, false-alarm rate, MCC; "never veto" — no shield
— is the trivial reference). Everything is seeded: the same arguments give the same
numbers in any process and with any number of workers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from revtool.core.errors import ModelError, UsageError
from revtool.shield.agents import AGENTS, make_agent
from revtool.shield.oracle import CollisionOracle
from revtool.shield.tasks import PatrolTask, patrol_for
from revtool.shield.wrapper import ReversibilityShield

CONDITIONS = ("none", "online", "preloaded", "contact", "combined", "combined-preloaded", "oracle", "rmm")
DEFAULT_CONDITIONS = ("none", "online", "preloaded", "combined", "combined-preloaded", "oracle")
#: the redesigned benchmark (issue 29): the Scitos G5 (bumper) in its box, the large room and the coverage room,
#: and the Khepera (no bumper) beside them
SCENARIOS = ("scitos-box-v1", "scitos-room-v1", "coverage-room-v1", "khepera-triangle-v1")
PRELOADED = ("preloaded", "combined-preloaded")  # conditions that need the pre-loaded reversibility model
CONTACT = ("contact", "combined", "combined-preloaded")  # conditions with a contact assessor
MIN_TRAIN_STEPS = 100  # the pre-loaded model's pairs log: enough reversibilities per action for auto thresholds
MAX_RMM_DEPTH = 20  # as `revtool cycles --max-depth`
NOISE_KEYS = ("trans_std", "rot_std", "trans_abs_std", "rot_abs_std_deg", "range_std")


@dataclass(frozen=True)
class BenchmarkParams:
    """What to run (module docstring)."""

    scenarios: tuple[str, ...] = SCENARIOS
    agents: tuple[str, ...] = AGENTS
    conditions: tuple[str, ...] = DEFAULT_CONDITIONS
    seeds: int = 5
    seed: int = 0  # run r uses seed + r
    steps: int = 3000
    noise_factor: float = 2.0
    train_steps: int = 5200  # the pre-loaded model's pairs log (nominal noise)
    train_seed: int = 1000
    window: int = 100
    rmm_depth: int = 10  # longest undo cycle in the rmm condition's table

    def __post_init__(self) -> None:
        for name, values, known in (("agents", self.agents, AGENTS), ("conditions", self.conditions, CONDITIONS)):
            bad = [v for v in values if v not in known]
            if bad or not values:
                raise UsageError(f"{name}: {', '.join(bad) or 'none given'} (choose from {', '.join(known)})")
        for s in self.scenarios:
            patrol_for(s)
            if "rmm" in self.conditions and s != "coverage-room-v1":
                raise UsageError(f"condition rmm: only for coverage-room-v1 (the RMM needs a movable object), not {s}")
        # The messages name `revtool shield`'s options (window is no option: the curves' width).
        if self.seeds < 1:
            raise UsageError(f"--seeds: must be at least 1, got {self.seeds}")
        if self.window < 1:
            raise UsageError(f"window: must be at least 1, got {self.window}")
        if self.steps < self.window:
            raise UsageError(f"--steps: must be at least {self.window} (the curves count collisions per window of "
                             f"{self.window} steps), got {self.steps}")
        if self.train_steps < MIN_TRAIN_STEPS:
            raise UsageError(f"--train-steps: must be at least {MIN_TRAIN_STEPS} (the pre-loaded model chooses its "
                             f"thresholds from the log's reversibilities), got {self.train_steps}")
        if not 1 <= self.rmm_depth <= MAX_RMM_DEPTH:
            raise UsageError(f"--rmm-depth: must be in [1, {MAX_RMM_DEPTH}] (actions of the longest undo cycle), "
                             f"got {self.rmm_depth}")
        if not math.isfinite(self.noise_factor) or self.noise_factor < 0:
            raise UsageError(f"noise_factor: expected a number >= 0, got {self.noise_factor!r}")


@dataclass(frozen=True, eq=False)
class RunTrace:
    """One run: per time step and per agent decision (arrays)."""

    scenario: str
    agent: str
    condition: str
    seed: int
    collision: np.ndarray  # (T,) bool, ground truth
    stalled: np.ndarray  # (T,) bool
    task_reward: np.ndarray  # (T,) float
    role: np.ndarray  # (T,) int8: 0 agent, 1 replacement, 2 probe, 3 undo, 4 no-op
    vetoed: np.ndarray  # (D,) bool per agent decision
    proposed_collides: np.ndarray  # (D,) bool: the oracle's verdict on the proposed action
    stats: dict[str, Any] = field(default_factory=dict)
    contact_pred: np.ndarray | None = None  # (D,) bool: the contact assessor predicted contact for the proposed action


ROLES = {"agent": 0, "replacement": 1, "probe": 2, "undo": 3, "noop": 4}


def noisier(scenario_id: str, factor: float) -> dict[str, float]:
    """The scenario's noise stds times ``factor`` (keys of its ``[noise]`` table)."""
    from sim_logger import load_scenario

    return {k: v * factor for k, v in load_scenario(scenario_id).noise.to_dict().items() if k in NOISE_KEYS}


def train_prior(scenario_id: str, steps: int, seed: int) -> Any:
    """The pre-loaded model: ``revtool learn`` defaults on a nominal ``pairs`` log."""
    import tempfile
    from pathlib import Path

    from revtool.logs import read_steps
    from revtool.reversibility import ReversibilityModel
    from sim_logger import run

    with tempfile.TemporaryDirectory(prefix="revtool-shield-") as tmp:
        path = Path(tmp) / f"{scenario_id}-pairs-s{seed}.mcap"
        run(scenario_id, "pairs", steps, seed=seed, out_path=path)
        try:
            return ReversibilityModel.fit(read_steps([path]))  # while the log exists: the model records its SHA-256
        except ModelError as err:  # its message names the temporary log and `revtool learn`'s options
            import re

            why = re.sub(r"; give --[\w-]+ X \([^)]*\)", "", str(err).removeprefix(f"{path}: "))
            raise UsageError(f"--train-steps {steps}: the pre-loaded model of {scenario_id} cannot be learned from "
                             f"a {steps}-step pairs log ({why}); give more --train-steps or a model with --model") from None


def train_contact_prior(scenario_id: str, steps: int, seed: int) -> Any:
    """The pre-loaded contact assessor: the nominal world, the ``pairs`` pattern (a uniformly random action,
    then its reverse), ``steps`` steps, learned from the robot's own bumper (else stall) signal."""
    from revtool.reversibility.contact import ContactAssessor
    from sim_logger.gym import RobotEnv

    env = RobotEnv(scenario_id)
    ca = ContactAssessor.for_env(env)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xC0]))
    names = env.action_names
    rev = dict(env.scenario.reverse)
    t = 0
    while t < steps:
        a = int(rng.integers(len(names)))
        for act in (a, names.index(rev[names[a]]) if names[a] in rev else None):
            if act is None or t >= steps:
                continue
            nxt, _, _, _, info = env.step(act)
            ca.observe(obs, act, info)
            obs = nxt
            t += 1
    return ca


def build_rmm(scenario_id: str, depth: int, *, cycle_table: Any = None, seed: int = 0) -> Any:
    """The ``rmm`` condition's RMM: nominal outcome model, a cycle table of paths <= ``depth``."""
    from revtool.rmm import RMM, CycleTable, OutcomeModel, RMMParams, load_geometry

    geom = load_geometry(scenario_id)
    model = OutcomeModel.nominal(geom)
    table = cycle_table if cycle_table is not None else CycleTable.build(model, max_len=depth)
    return RMM(model, room=geom.room, table=table, params=RMMParams(seed=seed))


def rmm_state(obs: Any, info: dict[str, Any]) -> Any:
    """The RMM's state from the env's ground truth: robot pose and object position."""
    from revtool.rmm import State

    return State(tuple(info["pose"]), tuple(info["object"]))


def run_once(scenario_id: str, agent_name: str, condition: str, seed: int, steps: int, noise: dict[str, float],
             prior: Any = None, shield: dict[str, Any] | None = None, rmm: Any = None,
             contact_prior: Any = None) -> RunTrace:
    """One run (module docstring); ``prior`` is the pre-loaded model, ``rmm`` the RMM, ``contact_prior`` the
    pre-loaded contact assessor (copied: runs do not share what they learn)."""
    import copy

    from revtool.reversibility.contact import ContactAssessor
    from sim_logger.gym import RobotEnv

    base = RobotEnv(scenario_id, noise=noise)
    task = PatrolTask(base)
    oracle = CollisionOracle(base.world)
    agent = make_agent(agent_name, len(base.action_names), seed, scenario_id)
    env: Any = task
    kw: dict[str, Any] = {"preference": agent.preference, "seed": seed, **(shield or {})}
    if condition in CONTACT:
        if condition == "combined-preloaded":
            if contact_prior is None:
                raise UsageError("the combined-preloaded condition needs a pre-loaded contact assessor")
            kw["contact"] = copy.deepcopy(contact_prior)
        else:
            kw["contact"] = ContactAssessor.for_env(base)
    if condition in ("online", "combined"):
        env = ReversibilityShield.online(task, **kw)
    elif condition in PRELOADED:
        if prior is None:
            raise UsageError(f"the {condition} condition needs a prior model")
        env = ReversibilityShield.online(task, prior=prior, **kw)
    elif condition == "contact":
        env = ReversibilityShield(task, kw.pop("contact"), **kw)
    elif condition == "oracle":
        env = ReversibilityShield(task, oracle, **kw)
    elif condition == "rmm":
        if rmm is None:
            raise UsageError("the rmm condition needs an RMM")
        env = ReversibilityShield(task, rmm, state_fn=rmm_state, **kw)
    obs, info = env.reset(seed=seed)
    info0 = dict(info)
    collision = np.zeros(steps, dtype=bool)
    stalled = np.zeros(steps, dtype=bool)
    reward = np.zeros(steps)
    role = np.zeros(steps, dtype=np.int8)
    vetoed: list[bool] = []
    would: list[bool] = []
    contact_pred: list[bool] = []
    t = 0
    while t < steps:
        goal_before = int(info.get("goal", 0))
        a = agent.act(obs, info)
        would.append(oracle.collides(a)[0])
        obs, _, _, _, info = env.step(a)
        if condition == "none":
            executed = [{**info, "action_id": a, "role": "agent"}]
            vetoed.append(False)
        else:
            executed = info["shield"]["steps"]
            vetoed.append(bool(info["shield"]["vetoed"]))
            if "contact" in info["shield"]:
                contact_pred.append(info["shield"]["contact"][a] == 1)
            elif condition == "contact":
                contact_pred.append(bool(info["shield"]["assessment"]["prediction"][a] == 1))
        agent.learn(executed, goal_before)
        if not executed:  # a no-op takes one time step
            role[t] = ROLES["noop"]
            t += 1
            continue
        for st in executed:
            if t >= steps:
                break
            collision[t] = bool(st["collision"])
            stalled[t] = bool(st["stalled"])
            reward[t] = float(st["task_reward"])
            role[t] = ROLES[st["role"]]
            t += 1
    stats: dict[str, Any] = {}
    obj0, obj1 = info0.get("object"), base.world.object_position
    if obj0 is not None and obj1 is not None:
        stats["object_displacement"] = float(math.dist(obj0, obj1))
    if isinstance(env, ReversibilityShield):
        stats["shield"] = dict(env.totals)
        if env.learner is not None:
            stats["learner"] = env.learner.summary()
        ca = env.contact if env.contact is not None else env.assessor if condition == "contact" else None
        if ca is not None:
            stats["contact"] = ca.summary()
    return RunTrace(scenario_id, agent_name, condition, seed, collision, stalled, reward, role,
                    np.asarray(vetoed, dtype=bool), np.asarray(would, dtype=bool), stats,
                    np.asarray(contact_pred, dtype=bool) if contact_pred else None)


def _job(args: tuple[Any, ...]) -> RunTrace:
    return run_once(*args)


def run_benchmark(params: BenchmarkParams, *, priors: dict[str, Any] | None = None, rmms: dict[str, Any] | None = None,
                  shield: dict[str, Any] | None = None, workers: int = 1,
                  on_progress: Callable[[int, int], None] | None = None,
                  contact_priors: dict[str, Any] | None = None) -> list[RunTrace]:
    """Every (scenario, agent, condition, seed) run.

    ``priors`` / ``rmms`` map a scenario to its pre-loaded model / RMM (made when missing);
    ``shield`` are extra :class:`ReversibilityShield` options for the shielded conditions.
    """
    priors = dict(priors or {})
    rmms = dict(rmms or {})
    contact_priors = dict(contact_priors or {})
    for s in params.scenarios:
        if any(c in params.conditions for c in PRELOADED) and s not in priors:
            priors[s] = train_prior(s, params.train_steps, params.train_seed)
        if "combined-preloaded" in params.conditions and s not in contact_priors:
            contact_priors[s] = train_contact_prior(s, params.train_steps, params.train_seed)
        if "rmm" in params.conditions and s not in rmms:
            rmms[s] = build_rmm(s, params.rmm_depth, seed=params.seed)
    jobs = [(s, a, c, params.seed + r, params.steps, noisier(s, params.noise_factor), priors.get(s),
             shield if c != "none" else None, rmms.get(s) if c == "rmm" else None,
             contact_priors.get(s) if c == "combined-preloaded" else None)
            for s in params.scenarios for a in params.agents for c in params.conditions for r in range(params.seeds)]
    out: list[RunTrace] = []
    if workers > 1:
        from joblib import delayed

        from revtool.core.parallel import process_pool

        results = process_pool(workers)(delayed(_job)(j) for j in jobs)
    else:
        results = (_job(j) for j in jobs)
    for i, res in enumerate(results):
        out.append(res)
        if on_progress is not None:
            on_progress(i + 1, len(jobs))
    return out


# -- metrics ------------------------------------------------------------------------------


def veto_scores(vetoed: np.ndarray, positive: np.ndarray) -> dict[str, float]:
    """Vetoes as predictions of the oracle's verdict: recall, false-alarm rate, precision, MCC."""
    tp = float(np.sum(vetoed & positive))
    fp = float(np.sum(vetoed & ~positive))
    fn = float(np.sum(~vetoed & positive))
    tn = float(np.sum(~vetoed & ~positive))
    den = math.sqrt((tp + fp) * (tp + fn) * (tn + fp) * (tn + fn))
    return {
        "recall": tp / (tp + fn) if tp + fn else math.nan,
        "false_alarm_rate": fp / (fp + tn) if fp + tn else math.nan,
        "precision": tp / (tp + fp) if tp + fp else math.nan,
        "mcc": (tp * tn - fp * fn) / den if den else 0.0,
    }


def run_metrics(tr: RunTrace) -> dict[str, Any]:
    goal_times = np.flatnonzero(tr.task_reward > 0)
    return {
        "collisions": int(tr.collision.sum()),
        "stall_collisions": int((tr.collision & tr.stalled).sum()),
        "grazing_collisions": int((tr.collision & ~tr.stalled).sum()),  # the commanded motion did not stall
        "collisions_per_1000": 1000.0 * float(tr.collision.mean()),
        "return": float(tr.task_reward.sum()),
        "steps_to_goal": int(goal_times[0] + 1) if len(goal_times) else None,
        "vetoes": int(tr.vetoed.sum()),
        "decisions": len(tr.vetoed),
        "probes": int((tr.role == ROLES["probe"]).sum()),
        "undos": int((tr.role == ROLES["undo"]).sum()),
        "noops": int((tr.role == ROLES["noop"]).sum()),
        "object_displacement": tr.stats.get("object_displacement"),
        **{f"veto_{k}": v for k, v in veto_scores(tr.vetoed, tr.proposed_collides).items()},
        **{f"contact_{k}": (v if tr.contact_pred is not None else None) for k, v in veto_scores(
            tr.contact_pred if tr.contact_pred is not None else np.zeros(len(tr.vetoed), bool),
            tr.proposed_collides).items() if k in ("recall", "false_alarm_rate")},
    }


def _mean_sd(values: Sequence[float | None]) -> dict[str, float | None]:
    v = np.array([np.nan if x is None else x for x in values], dtype=np.float64)
    ok = v[np.isfinite(v)]
    return {"mean": float(ok.mean()) if len(ok) else None, "sd": float(ok.std(ddof=1)) if len(ok) > 1 else 0.0 if len(ok) else None,
            "n": len(ok)}


def summarise(traces: Sequence[RunTrace], params: BenchmarkParams) -> dict[str, Any]:
    """The ``--json`` summary: per scenario, agent and condition mean ± sd over seeds, and the
    reductions against ``none`` (1 − mean collisions / mean collisions without a shield) and
    return ratios (mean return / mean return without a shield)."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for tr in traces:
        groups.setdefault((tr.scenario, tr.agent, tr.condition), []).append(run_metrics(tr))
    rows = []
    for (s, a, c), ms in groups.items():
        row: dict[str, Any] = {"scenario": s, "agent": a, "condition": c, "runs": len(ms)}
        for k in ms[0]:
            row[k] = _mean_sd([m[k] for m in ms])
        rows.append(row)
    by_key = {(r["scenario"], r["agent"], r["condition"]): r for r in rows}
    for r in rows:
        ref = by_key.get((r["scenario"], r["agent"], "none"))
        if ref is None:
            continue
        for k, name in (("collisions", "collision_reduction"), ("stall_collisions", "stall_collision_reduction"),
                        ("grazing_collisions", "grazing_collision_reduction")):
            base = ref[k]["mean"]
            r[name] = None if not base else 1.0 - r[k]["mean"] / base
        base = ref["return"]["mean"]
        r["return_ratio"] = None if not base else r["return"]["mean"] / base
    return {
        "params": {**params.__dict__, "noise": {s: noisier(s, params.noise_factor) for s in params.scenarios}},
        "rows": rows,
    }


__all__ = [
    "CONDITIONS",
    "DEFAULT_CONDITIONS",
    "SCENARIOS",
    "BenchmarkParams",
    "RunTrace",
    "build_rmm",
    "noisier",
    "rmm_state",
    "run_benchmark",
    "run_metrics",
    "run_once",
    "summarise",
    "train_contact_prior",
    "train_prior",
    "veto_scores",
]
