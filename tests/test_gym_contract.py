"""sim_logger.gym and ReversibilityShield at their Gymnasium edges (issue 26 items 4, 13, 16).

Actions: whatever the Discrete space contains (python ints, numpy integers, 0-d integer
arrays as Stable-Baselines3's model.predict returns), the rest refused with a ValueError
naming the action. reset options and preference(): ValueErrors naming the option and the
expected shape, NaN/inf and poses outside the world refused. A model of another scale than
the env's observations is refused by the shield itself (not only by `revtool shield`).
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from revtool.core.errors import ModelError
from revtool.logs import TopicMap, read_steps
from revtool.reversibility import ReversibilityModel
from revtool.shield import ReversibilityShield
from revtool.shield.benchmark import train_prior
from sim_logger import run
from sim_logger.gym import RobotEnv

MEMBERS = [3, np.int64(3), np.int32(3), np.array(3), np.array(3, dtype=np.int32), np.array(3, dtype=np.uint8)]
NOT_MEMBERS = [3.0, np.float64(3.0), np.array(3.0), np.array([3]), 4, -1, np.int64(7), "3", None, [3]]


@pytest.fixture(scope="module")
def khepera_model():
    return train_prior("khepera-triangle-v1", 600, 1000)


@pytest.mark.parametrize("action", MEMBERS, ids=repr)
def test_env_and_shield_take_what_the_space_contains(action, khepera_model):
    env = RobotEnv("khepera-triangle-v1")
    assert env.action_space.contains(action)
    env.reset(seed=0)
    ref = RobotEnv("khepera-triangle-v1")
    ref.reset(seed=0)
    assert np.array_equal(env.step(action)[0], ref.step(3)[0])  # the same step as the int
    shield = ReversibilityShield(RobotEnv("khepera-triangle-v1"), khepera_model, seed=0)
    shield.reset(seed=0)
    assert shield.step(action)[4]["shield"]["proposed"] == 3


@pytest.mark.parametrize("action", NOT_MEMBERS, ids=repr)
def test_env_and_shield_refuse_the_rest_naming_the_action(action, khepera_model):
    env = RobotEnv("khepera-triangle-v1")
    assert not env.action_space.contains(action)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"invalid: not in the action space Discrete\(4\): an integer in 0\.\.3") as err:
        env.step(action)
    assert repr(action) in str(err.value)
    shield = ReversibilityShield(RobotEnv("khepera-triangle-v1"), khepera_model, seed=0)
    shield.reset(seed=0)
    with pytest.raises(ValueError, match=r"invalid: not in the action space") as err:
        shield.step(action)
    assert repr(action) in str(err.value)


def test_stable_baselines_style_loop():
    """model.predict gives a 0-d int64 array; the shield passes it on and the env takes it."""
    env = ReversibilityShield.online(RobotEnv("scitos-box-v1"), seed=0)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = np.array(rng.integers(4))  # what PPO/DQN.predict(obs)[0] is for Discrete(4)
        obs, *_ = env.step(action)
        assert obs in env.observation_space


@pytest.mark.parametrize(("options", "message"), [
    ({"pose": "x"}, r"pose must be 3 numbers \(x, y, yaw\).*'x' \(str\)"),
    ({"pose": [0, 0]}, r"pose must be 3 numbers \(x, y, yaw\).*shape \(2,\)"),
    ({"pose": [[0.05, 0.05, 0.0]]}, r"pose must be 3 numbers.*shape \(1, 3\)"),
    ({"pose": [0.05, "a", 0.0]}, r"pose must be 3 numbers"),
    ({"pose": [np.nan, np.nan, 0]}, r"pose must be 3 finite numbers"),
    ({"pose": [0.05, 0.05, np.inf]}, r"pose must be 3 finite numbers"),
    ({"pose": [99, 99, 0]}, r"pose \(99, 99\) is outside the room of khepera-triangle-v1"),
    ({"pose": [0.0, 0.0, 0.0]}, r"puts the robot .* into a wall"),
    ({"object_position": (0.05, 0.05)}, r"object_position: khepera-triangle-v1 has no movable object"),
])
def test_bad_reset_options_are_value_errors_naming_the_option(options, message):
    env = RobotEnv("khepera-triangle-v1")
    obs0, info0 = env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)
    obs, info = env.reset(seed=0)  # nothing was half rebuilt
    assert np.array_equal(obs, obs0) and info["pose"] == info0["pose"]


@pytest.mark.parametrize(("position", "message"), [
    ((np.inf, 2.0), r"object_position must be 2 finite numbers"),
    ((np.nan, 2.0), r"object_position must be 2 finite numbers"),
    ((99.0, 99.0), r"object_position \(99, 99\) is outside the room of coverage-room-v1"),
    ("ab", r"object_position must be 2 numbers \(x, y\).*'ab' \(str\)"),
    ((3.0,), r"object_position must be 2 numbers.*shape \(1,\)"),
])
def test_bad_object_positions_are_refused(position, message):
    env = RobotEnv("coverage-room-v1")
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options={"object_position": position})


def test_good_reset_options_still_work():
    env = RobotEnv("khepera-triangle-v1")
    _, info = env.reset(seed=0, options={"pose": np.array([0.0442, 0.0442, 1.0])})
    assert info["pose"] == pytest.approx((0.0442, 0.0442, 1.0))
    _, info = env.reset(seed=0, options={"pose": None})  # None: the scenario's start
    assert info["pose"] == pytest.approx(env.scenario.start)
    cov = RobotEnv("coverage-room-v1")
    _, info = cov.reset(seed=0, options={"object_position": [3, 2]})
    assert info["object"] == (3.0, 2.0)


@pytest.mark.parametrize(("preference", "message"), [
    (lambda obs: [1.0], r"must return 4 scores, shape \(4,\).*got shape \(1,\)"),
    (lambda obs: np.zeros((2, 4)), r"must return 4 scores.*got shape \(2, 4\)"),
    (lambda obs: ["a", "b", "c", "d"], r"must return 4 numbers"),
    (lambda obs: [np.nan, 0.0, 0.0, 0.0], r"NaN"),
])
def test_bad_preferences_are_value_errors_naming_the_shape(preference, message, khepera_model):
    shield = ReversibilityShield(RobotEnv("khepera-triangle-v1"), khepera_model, replacement="preferred",
                                 preference=preference, seed=0)
    shield.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        for _ in range(300):  # until the first veto asks for the agent's preference
            shield.step(0)


def test_a_preference_of_the_right_shape_picks_the_replacement(khepera_model):
    shield = ReversibilityShield(RobotEnv("khepera-triangle-v1"), khepera_model, replacement="preferred",
                                 preference=lambda obs: [0.0, 0.0, 0.0, 5.0], seed=0)
    shield.reset(seed=0)
    replaced = [sh for sh in (shield.step(0)[4]["shield"] for _ in range(200))
                if sh["vetoed"] and sh["executed"] and sh["roles"][0] == "replacement"]
    assert replaced and all(sh["executed"][0] == 3 or sh["assessment"]["prediction"][3] == 1 for sh in replaced)


@pytest.fixture(scope="module")
def metre_model(tmp_path_factory):
    """A Khepera model learned with --scale 1 (states in metres; the env observes millimetres)."""
    path = tmp_path_factory.mktemp("m") / "k.mcap"
    run("khepera-triangle-v1", "pairs", 600, seed=1000, out_path=path)
    return ReversibilityModel.fit(read_steps([path], TopicMap(scale=1.0)))


def test_a_model_of_another_scale_is_refused_by_the_api(metre_model, khepera_model):
    assert metre_model.scale == 1.0 and khepera_model.scale == 1000.0
    with pytest.raises(ModelError, match=r"metres x 1, the env's observations metres x 1000.*--scale 1000"):
        ReversibilityShield(RobotEnv("khepera-triangle-v1"), metre_model)
    with pytest.raises(ModelError, match="scale"):  # as pre-loaded experience too (the check revtool shield uses)
        ReversibilityShield.online(RobotEnv("khepera-triangle-v1"), prior=metre_model)
    # converted observations are the caller's business: allowed, and then it predicts
    shield = ReversibilityShield(RobotEnv("khepera-triangle-v1"), metre_model, state_fn=lambda obs, info: obs / 1000.0)
    shield.reset(seed=0)
    preds = [shield.step(0)[4]["shield"]["assessment"]["prediction"] for _ in range(60)]
    assert any(p != -1 for row in preds for p in row)
    ReversibilityShield(RobotEnv("khepera-triangle-v1"), khepera_model)  # the right scale is fine


def test_check_env_passes_on_a_shielded_env(khepera_model):
    """Issue 29: RecordConstructorArgs lets check_env remake a shielded gymnasium.make env (its render
    check does). (An online shield learns across resets, so check_env's "same seed, same action, same
    info" cannot hold for it: a fixed assessor here.)"""
    import warnings

    import gymnasium

    import sim_logger.gym  # noqa: F401  registers the ids

    env = gymnasium.make("revtool/khepera-triangle-v1", render_mode="rgb_array")
    shield = ReversibilityShield(env, khepera_model, seed=0)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version")
        check_env(shield)
    wrapper = shield.spec.additional_wrappers[-1]
    assert wrapper.name == "ReversibilityShield" and wrapper.kwargs["assessor"] is khepera_model
    remade = shield.spec.make()
    assert isinstance(remade, ReversibilityShield) and remade.assessor is khepera_model
