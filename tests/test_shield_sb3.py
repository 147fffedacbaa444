"""Issue 29: a Stable-Baselines3 loop (model.predict -> env.step) on bare and shielded envs.

Needs the optional extra ``revtool[rl]`` (stable-baselines3, torch): skipped cleanly without it (CI).
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

import sim_logger.gym  # noqa: F401  registers the ids
from revtool.reversibility.contact import ContactAssessor
from revtool.shield import CollisionOracle, ReversibilityShield
from revtool.shield.rl import make_ppo


def _envs(env_id):
    bare = gymnasium.make(env_id, max_episode_steps=200)
    inner = gymnasium.make(env_id, max_episode_steps=200)
    shield = ReversibilityShield.online(inner, contact=ContactAssessor.for_env(inner), seed=0)
    oracle_env = gymnasium.make(env_id, max_episode_steps=200)
    oracle = ReversibilityShield(oracle_env, CollisionOracle(oracle_env.unwrapped.world), seed=0)
    return {"bare": bare, "shielded": shield, "oracle": oracle}


@pytest.mark.parametrize("env_id", ["revtool/khepera-triangle-v1", "revtool/scitos-box-continuous-v1"])
def test_sb3_ppo_learns_and_predicts_on_bare_and_shielded_envs(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for name, env in _envs(env_id).items():
        if name == "bare":
            sb3_check_env(env.unwrapped, warn=False)
        model = make_ppo(env, seed=0, n_steps=64, batch_size=32, n_epochs=1)
        model.learn(total_timesteps=64)
        obs, _ = env.reset(seed=0)
        collisions = 0
        for _ in range(30):
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            assert obs in env.observation_space and np.isfinite(reward) and "cost" in info
            collisions += int(info.get("shield", {}).get("collisions", info["collision"]))
            if terminated or truncated:
                obs, _ = env.reset()
        if name == "oracle":
            assert collisions <= 2  # forced steps only
