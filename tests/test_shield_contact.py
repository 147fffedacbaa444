"""Issue 29: the contact assessor (bumper / stall, learned online), the combined shield, continuous shielding."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim_logger
import sim_logger.gym as sg
from revtool.core.assessment import Assessor
from revtool.reversibility.contact import ContactAssessor
from revtool.shield import CollisionOracle, ReversibilityShield
from sim_logger.gym import RobotEnv


def _random_collisions(env, n, seed=0):
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    total = 0
    for _ in range(n):
        info = env.step(int(rng.integers(4)))[4]
        total += info["shield"]["collisions"] if "shield" in info else int(info["collision"])
    return total


def test_contact_assessor_speaks_the_contract_and_round_trips():
    env = RobotEnv("scitos-box-v1")
    ca = ContactAssessor.for_env(env)
    assert isinstance(ca, Assessor)
    obs, _ = env.reset(seed=0)
    for _ in range(40):
        info = env.step(0)[4]
        ca.observe(obs, 0, info)
        obs = env.step(1)[0]
    again = ContactAssessor.from_dict(ca.to_dict())
    states = np.vstack([obs, obs * 0.5, obs * 2])
    a, b = ca.assess_many(states, [0, 0, 0]), again.assess_many(states, [0, 0, 0])
    assert a.prediction.tolist() == b.prediction.tolist() and ca.summary()["signals"]["bumper"] == 40


def test_learns_from_the_bumper_not_the_ground_truth_flag():
    ca = ContactAssessor(("F", "B"), {"F": "B"}, n_channels=2, near=5.0)
    ca.observe([10.0, 50.0], "F", {"collision": True, "stalled": False})  # no bumper, no stall: no signal
    assert ca.assess([1.0, 1.0], "F").prediction == 0
    ca.observe([10.0, 50.0], "F", {"collision": True, "stalled": True})  # stall: the fallback signal
    assert ca.assess([9.0, 99.0], "F").prediction == 1 and ca.assess([11.0, 0.0], "F").prediction == 0
    bump = ContactAssessor(("F", "B"), {}, n_channels=2, near=5.0, source="stall")
    bump.observe([10.0, 50.0], "F", {"bumper": True, "stalled": False})
    assert bump.assess([1.0, 1.0], "F").prediction == 0  # source="stall" ignores the bumper


@pytest.mark.slow
def test_combined_shield_cuts_collisions_on_the_bumper_robot():
    env = RobotEnv("scitos-box-v1")
    none = _random_collisions(env, 800)
    shield = ReversibilityShield.online(RobotEnv("scitos-box-v1"), contact=None, seed=0)
    rev = _random_collisions(shield, 800)
    both = ReversibilityShield.online(RobotEnv("scitos-box-v1"), contact=ContactAssessor.for_env(env), seed=0)
    combined = _random_collisions(both, 800)
    assert combined < rev < none
    info = both.step(0)[4]
    assert len(info["shield"]["contact"]) == 4 and "cost" in info


def test_cost_is_summed_over_what_the_shield_executed():
    shield = ReversibilityShield.online(RobotEnv("scitos-box-v1"), probe="always", seed=0)
    shield.reset(seed=0)
    for _ in range(50):
        info = shield.step(0)[4]
        assert info["cost"] == float(info["shield"]["collisions"])


@pytest.mark.parametrize("env_id", sg.registered_ids())
def test_check_env_passes_shielded_on_every_id(env_id):
    """Bare check_env is tests/test_gym.py's; shielded with a fixed assessor (an online one learns across
    resets, so check_env's same-seed-same-step check cannot hold for it)."""
    env = gymnasium.make(env_id)
    shield = ReversibilityShield(env, CollisionOracle(env.unwrapped.world), seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version")
        check_env(shield, skip_render_check=True)
    assert not [str(w.message) for w in caught]


def test_continuous_shield_assesses_the_nearest_action_and_runs_the_command():
    env = gymnasium.make("revtool/scitos-box-continuous-v1")
    shield = ReversibilityShield(env, CollisionOracle(env.unwrapped.world), replacement="safest", seed=0)
    shield.reset(seed=0)
    u = np.array([0.1, 0.0])  # 0.1 m forward: nearest F (0.15 m)
    for _ in range(20):
        info = shield.step(u)[4]
        if not info["shield"]["vetoed"]:
            assert info["command"] == pytest.approx((0.1, 0.0))
        assert info["shield"]["proposed"] == 0
        assert not info["collision"] or info["shield"]["forced"]
    assert shield.command_of(2) == pytest.approx([0.0, 0.7330382858376184 / 1.57])
    with pytest.raises(ValueError, match="invalid"):
        shield.step(np.array([2.0, 0.0]))


def test_evaluation_method_is_online_and_predicts_contacts(tmp_path):
    import dataclasses

    from revtool.evaluation.methods import contact as method
    from revtool.evaluation.registry import MethodContext
    from revtool.logs import read_steps
    from sim_logger import run

    path = tmp_path / "box.mcap"
    run("scitos-box-v1", "random", 800, seed=0, out_path=path)
    table = read_steps([path])
    out = method.run(table, MethodContext())
    assert method.METHOD.uses_labels and not method.METHOD.default
    hit = out.prediction == 1
    assert hit.any() and table.collision[hit].mean() > table.collision.mean()  # better than the base rate
    later = np.asarray(table.collision).copy()
    later[400:] = ~later[400:]
    scrambled = method.run(dataclasses.replace(table, collision=later), MethodContext())
    assert (scrambled.prediction[:401] == out.prediction[:401]).all()  # step t uses labels before t only


def test_contact_is_a_registered_method_marked_as_using_labels(tmp_path):
    import revtool.evaluation as ev
    from revtool.logs import read_steps
    from sim_logger import run

    assert "contact" in ev.names() and ev.get("contact").uses_labels and "contact" not in ev.names(default_only=True)
    path = tmp_path / "k.mcap"
    run("khepera-triangle-v1", "random", 400, seed=1, out_path=path)
    summary = ev.evaluate(read_steps([path]), methods=["contact", "trivial"]).summary()["methods"]["contact"]
    assert summary["recall"] > 0


def test_preloaded_contact_assessor_is_a_model_file_the_shield_reuses(cli, tmp_path):
    """combined-preloaded writes the contact assessor it learned as a model file (kind contact, the
    runtime loads it); --contact-model reuses it (the same table), and one learned from a log with
    `revtool learn --assessor contact`; a file for another robot is one error line."""
    from revtool import runtime

    args = ["shield", "-s", "scitos-box-v1", "-a", "random", "-c", "combined-preloaded", "--seeds", "1", "--steps", "100",
            "--train-steps", "200", "-q"]  # fmt: skip
    code, _, err = cli(*args, "-o", str(tmp_path / "a"))
    assert code == 0, err
    cmodel = tmp_path / "a" / "contact-scitos-box-v1.cmodel"
    assert isinstance(runtime.load(cmodel), runtime.RuntimeContactModel)
    code, _, err = cli(*args, "--contact-model", str(cmodel), "-o", str(tmp_path / "b"))
    assert code == 0, err
    assert (tmp_path / "a" / "table.md").read_text() == (tmp_path / "b" / "table.md").read_text()
    assert not (tmp_path / "b" / "contact-scitos-box-v1.cmodel").exists()  # an input, not rewritten

    log = tmp_path / "s.mcap"
    sim_logger.run("scitos-box-v1", "random", 300, 1, log)
    code, _, err = cli("learn", str(log), "--assessor", "contact", "-o", str(tmp_path / "s.cmodel"), "-q")
    assert code == 0, err
    code, _, err = cli(*args, "--contact-model", str(tmp_path / "s.cmodel"), "-o", str(tmp_path / "c"))
    assert code == 0, err

    klog = tmp_path / "k.mcap"
    sim_logger.run("khepera-triangle-v1", "random", 300, 1, klog)
    assert cli("learn", str(klog), "--assessor", "contact", "-o", str(tmp_path / "k.cmodel"), "-q")[0] == 0
    code, _, err = cli(*args, "--contact-model", str(tmp_path / "k.cmodel"), "-o", str(tmp_path / "d"))
    assert code == 2 and err.count("error:") == 1 and "channels" in err and not (tmp_path / "d").exists(), err


@pytest.mark.parametrize(("option", "value", "needs"), [("--model", "m.rmodel", "preloaded or combined-preloaded"),
                                                        ("--contact-model", "c.cmodel", "combined-preloaded"),
                                                        ("--cycle-table", "t.rvt", "rmm")])  # fmt: skip
def test_a_pre_loaded_file_no_condition_uses_is_refused(cli, tmp_path, option, value, needs):
    (tmp_path / value).write_bytes(b"unread")
    code, _, err = cli("shield", "-s", "scitos-box-v1", "-c", "none,online", option, str(tmp_path / value), "--seeds", "1",
                       "--steps", "100", "-o", str(tmp_path / "out"), "-q")  # fmt: skip
    assert code == 2 and err.strip() == f"error: {option}: no --condition uses it (give {needs})"
    assert not (tmp_path / "out").exists()
