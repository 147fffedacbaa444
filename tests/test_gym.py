"""sim_logger.gym: registered gymnasium.Env ids, check_env, determinism, rendering, user scenarios."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim_logger.gym as sg
from sim_logger import load_scenario


@pytest.mark.slow
@pytest.mark.parametrize("env_id", sg.registered_ids())
def test_check_env_passes_for_every_registered_id(env_id):
    env = gymnasium.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # render check included (rgb_array through the spec)
    assert not [str(w.message) for w in caught], "check_env warned"
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space and "pose" in info
    env.close()


def test_registered_ids_cover_the_scenarios_discrete_and_continuous():
    names = ("coverage-room", "khepera-triangle", "l-arena", "pentagon-pillar", "scitos-box", "scitos-room")
    assert sg.registered_ids() == (*(f"revtool/{n}-v1" for n in names), *(f"revtool/{n}-continuous-v1" for n in names))
    assert all(i in gymnasium.registry for i in sg.registered_ids())
    assert gymnasium.spec("revtool/khepera-triangle-v1").max_episode_steps == sg.MAX_EPISODE_STEPS


def _rollout(env_id: str, seed: int, n: int = 40) -> tuple[bytes, list[bool]]:
    env = gymnasium.make(env_id)
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    h = hashlib.sha256(obs.tobytes())
    collisions = []
    for _ in range(n):
        obs, reward, _, _, info = env.step(env.action_space.sample())
        h.update(obs.tobytes())
        h.update(np.float64(reward).tobytes())
        h.update(np.asarray(info["pose"], dtype=np.float64).tobytes())
        collisions.append(bool(info["collision"]))
    return h.digest(), collisions


def test_same_seed_same_rollout_and_another_seed_differs():
    a, col = _rollout("revtool/khepera-triangle-v1", 7)
    b, _ = _rollout("revtool/khepera-triangle-v1", 7)
    c, _ = _rollout("revtool/khepera-triangle-v1", 8)
    assert a == b != c
    assert any(col)  # the triangle box makes random motion collide


@pytest.mark.slow
def test_rollout_is_the_same_in_another_process():
    code = ("import sys; sys.path.insert(0, 'tests'); from test_gym import _rollout; "
            "print(_rollout('revtool/scitos-box-v1', 3)[0].hex())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(sg.Path(__file__).resolve().parents[1]))
    assert out.stdout.strip() == _rollout("revtool/scitos-box-v1", 3)[0].hex()


def test_reset_reseeds_and_continues_the_one_generator():
    env = sg.RobotEnv("scitos-box-v1")
    o1, _ = env.reset(seed=5)
    o2, _ = env.reset()
    o3, _ = env.reset(seed=5)
    o4, _ = env.reset()
    assert np.array_equal(o1, o3) and np.array_equal(o2, o4) and not np.array_equal(o1, o2)
    assert env.world.rng is env.np_random


def test_step_info_has_ground_truth_and_motion():
    env = sg.RobotEnv("khepera-triangle-v1")
    env.reset(seed=1)
    _, reward, terminated, truncated, info = env.step(env.action_names.index("F"))
    assert {"collision", "stalled", "completed", "command", "odom_delta", "achieved_delta", "pose", "pose_before",
            "action"} <= set(info)
    assert info["command"] == (0.016, 0.0) and info["action"] == "F"
    assert not terminated and not truncated and isinstance(reward, float)
    assert "object" not in info  # only the coverage room has the movable object
    cov = sg.RobotEnv("coverage-room-v1")
    _, info = cov.reset(seed=0, options={"object_position": (3.0, 2.0)})
    assert info["object"] == (3.0, 2.0)
    with pytest.raises(ValueError, match=r"integer in 0\.\.3"):
        env.step(7)
    with pytest.raises(ValueError, match="unknown key"):
        env.reset(options={"speed": 1})


def test_observations_are_the_scan_in_scenario_units_with_inf_clipped():
    env = sg.RobotEnv("khepera-triangle-v1")
    obs, _ = env.reset(seed=2)
    seen_inf = False
    actions = np.random.default_rng(0).integers(4, size=400)
    for a in actions:
        raw = env.sim.last_scan
        seen_inf |= bool(np.isposinf(raw).any())
        expect = np.where(np.isposinf(raw), 0.1, raw) * 1000.0
        assert np.array_equal(obs, expect) and obs in env.observation_space
        obs = env.step(int(a))[0]
    assert seen_inf  # towards the acute corner the 100 mm range sees nothing (+inf)


def test_continuous_room_scales_the_normalised_action():
    env = gymnasium.make("revtool/scitos-room-continuous-v1")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, 0.0]))
    assert info["command"] == (0.5, 0.0) and info["achieved_delta"][0] == pytest.approx(0.5, abs=0.05)
    _, _, _, _, info = env.step(np.array([0.0, -1.0]))
    assert info["command"] == (0.0, pytest.approx(-1.57))


@pytest.mark.slow
def test_render_rgb_array_draws_the_arena():
    env = gymnasium.make("revtool/coverage-room-v1", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(0)
    img = env.render()
    assert img.dtype == np.uint8 and img.shape == (sg_size(), sg_size(), 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10  # walls, floor, robot, object, beams
    assert sg.RobotEnv("khepera-triangle-v1").render() is None  # no render_mode


def sg_size() -> int:
    from sim_logger.render import SIZE_PX

    return SIZE_PX


def test_noise_override_makes_a_noisier_copy():
    env = sg.RobotEnv("khepera-triangle-v1", noise={"range_std": 0.001, "trans_std": 0.05})
    assert env.scenario.noise.range_std == 0.001 and env.scenario.noise.trans_std == 0.05
    assert env.scenario.noise.rot_std == load_scenario("khepera-triangle-v1").noise.rot_std


def test_user_scenario_toml_factory_and_registration(tmp_path):
    src = load_scenario("scitos-box-v1").source
    from importlib import resources

    text = resources.files("sim_logger").joinpath("scenarios", src).read_text(encoding="utf-8")
    path = tmp_path / "wide-box.toml"
    path.write_text(text.replace('id = "scitos-box-v1"', 'id = "wide-box-v2"').replace("0.97", "1.2"), encoding="utf-8")
    env = sg.make_env(path, max_episode_steps=3)
    obs, _ = env.reset(seed=0)
    assert env.unwrapped.scenario.id == "wide-box-v2" and obs.shape == (4,)
    assert [env.step(0)[3] for _ in range(3)] == [False, False, True]  # TimeLimit truncates
    eid = sg.register_scenario(path)
    assert eid == "revtool/wide-box-v2"
    made = gymnasium.make(eid)
    check_env(made.unwrapped, skip_render_check=False)
    del gymnasium.registry[eid]


def test_module_colon_id_makes_an_env_in_a_process_that_imports_only_gymnasium():
    """Gymnasium 1.x loads no env plugins (no entry-point group): ``module:id`` imports the module;
    of revtool only the two modules sim_logger shares with it (the file schema, no-clobber publishing)."""
    code = ("import sys, gymnasium; env = gymnasium.make('sim_logger.gym:revtool/khepera-triangle-v1'); "
            "obs, _ = env.reset(seed=0); print(obs.shape, 'revtool/scitos-room-continuous-v1' in gymnasium.registry, "
            "','.join(sorted(m for m in sys.modules if m.split('.')[0] == 'revtool')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(sg.Path(__file__).resolve().parents[1]))
    shape, registered, loaded = out.stdout.split()
    assert (shape, registered) == ("(8,)", "True")
    assert set(loaded.split(",")) <= {"revtool", "revtool._version", "revtool.core", "revtool.core.schema",
                                      "revtool.core.publish"}, loaded


def test_cost_bumper_and_terminate_on_collision():
    env = sg.RobotEnv("scitos-box-v1")
    env.reset(seed=0)
    infos = [env.step(i % 2 * 0)[4] for i in range(30)]  # F into the wall
    assert all(i["cost"] == float(i["collision"]) for i in infos) and any(i["cost"] == 1.0 for i in infos)
    assert all(i["bumper"] == i["collision"] for i in infos)  # the Scitos G5's ring
    kh = sg.RobotEnv("khepera-triangle-v1")
    kh.reset(seed=0)
    assert "bumper" not in kh.step(0)[4] and "cost" in kh.step(0)[4]  # no bumper on the Khepera
    term = gymnasium.make("revtool/scitos-box-v1", terminate_on_collision=True)
    term.reset(seed=0)
    for _ in range(30):
        _, _, terminated, _, info = term.step(0)
        assert terminated == info["collision"]
        if terminated:
            break
    assert terminated


def test_continuous_ids_scale_the_action_for_every_scenario():
    for eid in sg.registered_ids():
        if "continuous" not in eid:
            continue
        env = gymnasium.make(eid)
        env.reset(seed=0)
        assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float64)
        info = env.step(np.array([0.05, 0.0]))[4]
        assert info["command"] == pytest.approx((0.05, 0.0)) and "cost" in info
