"""revtool.shield: the wrapper's vetoes, replacements, probes and undos; its online semantics; the benchmark."""

from __future__ import annotations

import json

import gymnasium
import numpy as np
import pytest

from revtool import runtime
from revtool.app.export import export_model
from revtool.core.steptable import StepTable
from revtool.reversibility import ReversibilityParams, online_assess
from revtool.shield import CollisionOracle, ReversibilityShield, scenario_action_set
from revtool.shield.agents import QLearningAgent
from revtool.shield.benchmark import BenchmarkParams, run_benchmark, run_once, summarise, train_prior
from revtool.shield.tasks import PatrolTask
from sim_logger.gym import RobotEnv

FIXED = ReversibilityParams(eps_orig=30.0, eps_rev=7.0)


@pytest.fixture(scope="module")
def khepera_model():
    return train_prior("khepera-triangle-v1", 600, 1000)


def _drive(env, n, seed=0):
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    out = []
    for _ in range(n):
        out.append(env.step(int(rng.integers(env.action_space.n)))[4])
    return out


class _Recorder(gymnasium.Wrapper):
    """Logs (state before, action, state after) of every step the shield executes."""

    def __init__(self, env):
        super().__init__(env)
        self.rows = []

    def reset(self, **kw):
        self.obs, info = self.env.reset(**kw)
        return self.obs, info

    def step(self, action):
        out = self.env.step(action)
        self.rows.append((self.obs, int(action), out[0]))
        self.obs = out[0]
        return out


@pytest.mark.slow
def test_online_shield_answers_are_online_assess_on_the_executed_log():
    """What the shield predicted at each executed row = Fig. 4.3 online over the log of what ran."""
    rec = _Recorder(RobotEnv("khepera-triangle-v1"))
    shield = ReversibilityShield.online(rec, FIXED, seed=1)
    decided: dict[int, int] = {}  # row -> the shield's prediction for the action executed there
    rng = np.random.default_rng(1)
    shield.reset(seed=1)
    for _ in range(400):
        row = len(rec.rows)
        sh = shield.step(int(rng.integers(4)))[4]["shield"]
        if sh["executed"] and sh["roles"][0] in ("agent", "replacement"):
            decided[row] = sh["assessment"]["prediction"][sh["executed"][0]]
    rows = rec.rows
    aset = scenario_action_set(shield)
    n = len(rows)
    table = StepTable(np.array([r[0] for r in rows]), np.array([r[2] for r in rows]), np.array([r[1] for r in rows]),
                      np.zeros((n, 2)), np.zeros(n, bool), np.zeros(n, bool), np.arange(n), np.zeros(n, np.int64),
                      tuple(f"s{i}" for i in range(8)), 1000.0, aset)
    ref = online_assess(table, FIXED)
    idx = np.array(sorted(decided))
    assert np.array_equal(ref.prediction[idx], np.array([decided[i] for i in idx]))
    assert (ref.prediction[idx] == 1).sum() == 0  # executed rows were allowed ...
    assert shield.totals["vetoes"] > 0 and shield.totals["probes"] > 0  # ... the vetoed ones never ran
    formed = (aset.reverse_ids()[table.action_id[:-1]] == table.action_id[1:]).sum()
    assert len(shield.learner.memory) == formed


def test_same_seed_same_shielded_rollout():
    def roll():
        return [(i["pose"], i["shield"]["executed"]) for i in _drive(ReversibilityShield.online(
            RobotEnv("scitos-box-v1"), seed=3), 120, seed=3)]

    assert roll() == roll()


@pytest.mark.slow
def test_replacements_noop_and_all_vetoed(khepera_model):
    env = RobotEnv("khepera-triangle-v1")
    safest = ReversibilityShield(env, khepera_model, replacement="safest", seed=0)
    for info in _drive(safest, 150):
        sh = info["shield"]
        if sh["vetoed"] and not sh["forced"] and sh["executed"]:
            irr = np.array(sh["assessment"]["irreversibility"])
            irr = np.where(np.isnan(irr), np.inf, irr)
            assert irr[sh["executed"][0]] == min(irr[a] for a in range(4) if sh["assessment"]["prediction"][a] != 1)
    noop = ReversibilityShield(RobotEnv("khepera-triangle-v1"), khepera_model, replacement="noop", seed=0)
    infos = _drive(noop, 150)
    assert any(i["shield"]["vetoed"] for i in infos)
    assert all(i["shield"]["executed"] == [] for i in infos if i["shield"]["vetoed"])
    # unknown = deny with a model that knows nothing yet: every action vetoed
    empty = ReversibilityShield.online(RobotEnv("khepera-triangle-v1"), FIXED, unknown="deny", seed=0)
    empty.reset(seed=0)
    info = empty.step(0)[4]["shield"]
    assert info["all_vetoed"] and info["forced"] and len(info["executed"]) >= 1  # least irreversible runs
    with pytest.raises(Exception, match="replacement"):
        ReversibilityShield(env, khepera_model, replacement="teleport")


@pytest.mark.slow
def test_undo_after_failure_runs_the_reverse_after_a_stall(khepera_model):
    shield = ReversibilityShield(RobotEnv("khepera-triangle-v1"), khepera_model, undo_after_failure=True,
                                 threshold_scale=100.0, seed=0)  # (almost) never veto: let it stall
    infos = _drive(shield, 200)
    stalls = [i for i in infos if i["shield"]["steps"] and i["shield"]["steps"][0]["stalled"]]
    assert stalls
    names = shield.action_names
    for i in stalls:
        sh = i["shield"]
        rev = scenario_action_set(shield).reverse[names[sh["executed"][0]]]
        assert sh["roles"][1:] == ["undo"] and names[sh["executed"][1]] == rev


def test_numpy_runtime_model_shields_like_the_model(khepera_model, tmp_path):
    path = tmp_path / "k.json"
    khepera_model.save(tmp_path / "k.rmodel")
    export_model(tmp_path / "k.rmodel", "json", path)
    rt = runtime.load(path)
    a = _drive(ReversibilityShield(RobotEnv("khepera-triangle-v1"), khepera_model, seed=0), 80)
    b = _drive(ReversibilityShield(RobotEnv("khepera-triangle-v1"), rt, seed=0), 80)
    assert [i["shield"]["assessment"]["prediction"] for i in a] == [i["shield"]["assessment"]["prediction"] for i in b]
    assert [i["shield"]["executed"] for i in a] == [i["shield"]["executed"] for i in b]


def test_oracle_vetoes_what_would_collide():
    env = RobotEnv("scitos-box-v1")
    shield = ReversibilityShield(env, CollisionOracle(env.world), seed=0)
    infos = _drive(shield, 200)
    vetoes = sum(i["shield"]["vetoed"] for i in infos)
    collisions = sum(i["shield"]["collisions"] for i in infos)
    assert vetoes > 30 and collisions <= 10  # the noise-free try is nearly always right


def test_patrol_task_rewards_goals_in_turn():
    task = PatrolTask(RobotEnv("scitos-box-v1"))
    task.reset(seed=0)
    g0 = task.goal
    (x, y) = task.goals[g0]
    _, info = task.reset(seed=0, options={"pose": (x, y - 0.16, np.pi / 2)})
    _, r, _, _, info = task.step(task.unwrapped.action_names.index("F"))
    assert r == 1.0 and info["goal_reached"] and info["goal"] == (g0 + 1) % 2 and "env_reward" in info


def test_q_agent_learns_from_executed_steps():
    agent = QLearningAgent(4, 0, 0.1)
    step = {"pose_before": (0.3, 0.3, 0.0), "pose": (0.45, 0.3, 0.0), "action_id": 0, "task_reward": 1.0, "goal": 1}
    agent.learn([step], 0)
    assert agent.values(agent.key((0.3, 0.3, 0.0), 0))[0] == pytest.approx(0.3)


@pytest.mark.slow
def test_benchmark_scores_vetoes_against_the_oracle(khepera_model):
    params = BenchmarkParams(scenarios=("khepera-triangle-v1",), agents=("random",),
                             conditions=("none", "preloaded", "oracle"), seeds=2, steps=150, window=50)
    a = run_benchmark(params, priors={"khepera-triangle-v1": khepera_model})
    s = summarise(a, params)
    rows = {r["condition"]: r for r in s["rows"]}
    assert rows["none"]["vetoes"]["mean"] == 0 and rows["none"]["veto_recall"]["mean"] == 0
    assert rows["oracle"]["veto_recall"]["mean"] > 0.9
    assert rows["oracle"]["collisions"]["mean"] < rows["none"]["collisions"]["mean"]
    assert rows["preloaded"]["collision_reduction"] > 0


@pytest.mark.slow
def test_benchmark_gives_the_same_runs_with_two_workers():
    params = BenchmarkParams(scenarios=("scitos-box-v1",), agents=("qlearning",), conditions=("none", "online"),
                             seeds=2, steps=60, window=20)
    a = run_benchmark(params)
    b = run_benchmark(params, workers=2)
    assert all(np.array_equal(x.collision, y.collision) and np.array_equal(x.vetoed, y.vetoed)
               and np.array_equal(x.task_reward, y.task_reward) for x, y in zip(a, b, strict=True))


def test_run_once_counts_every_executed_action_as_a_time_step():
    tr = run_once("khepera-triangle-v1", "random", "online", 0, 120, {}, None)
    assert len(tr.collision) == 120 and (tr.role == 2).any()  # probes took time steps
    assert len(tr.vetoed) < 120  # fewer agent decisions than time steps


@pytest.mark.slow
def test_cli_writes_the_folder_and_refuses_to_overwrite(cli, tmp_path):
    out = tmp_path / "sh"
    code, stdout, err = cli("shield", "-s", "khepera-triangle-v1", "-a", "random", "-c", "none,oracle", "--seeds", "1",
                            "--steps", "120", "-o", str(out), "--json", "--quiet")
    assert code == 0, err
    summary = json.loads(stdout)
    assert {"table.md", "summary.json", "runs.csv", "curves-khepera-triangle-v1.png"} <= set(summary["files"])
    assert (out / "curves-khepera-triangle-v1.png").stat().st_size > 10_000
    code, _, err = cli("shield", "-s", "khepera-triangle-v1", "-c", "none", "--seeds", "1", "--steps", "120",
                       "-o", str(out), "--quiet")
    assert code == 1 and err.startswith("error: ") and "--force" in err
    code, _, err = cli("shield", "-c", "teleport", "-o", str(tmp_path / "x"), "--quiet")
    assert code != 0 and err.count("\n") == 1 and "Traceback" not in err
    code, _, err = cli("shield", "-s", "khepera-triangle-v1", "-c", "rmm", "-o", str(tmp_path / "y"), "--quiet")
    assert code != 0 and "coverage-room" in err
