"""A Stable-Baselines3 PPO agent for the shielded envs (optional extra ``revtool[rl]``).

``pip install 'revtool[rl]'`` installs ``stable-baselines3`` (and with it torch; a CPU-only
torch wheel is enough). Nothing else in revtool imports this module, so revtool works without it.

:func:`make_ppo` builds a PPO learner (``MlpPolicy``, on the CPU, seeded) for any
:mod:`sim_logger.gym` env, bare or wrapped by :class:`~revtool.shield.ReversibilityShield`
(the shield's action space is the env's, so SB3 sees the same spaces); the usual SB3 loop
then runs unchanged::

    model = make_ppo(shield, seed=0)
    model.learn(total_timesteps=2048)
    obs, _ = shield.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)   # a 0-d array (discrete) or a (2,) array (continuous)
    obs, reward, terminated, truncated, info = shield.step(action)

The shield vetoes what it must inside ``step``; PPO learns from the executed steps' summed
reward, as from any env.
"""

from __future__ import annotations

from typing import Any


def available() -> bool:
    """Whether stable-baselines3 (and torch) can be imported."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


def make_ppo(env: Any, seed: int = 0, **kwargs: Any) -> Any:
    """A seeded SB3 PPO (``MlpPolicy``, CPU) for ``env``; ``kwargs`` go to ``PPO`` (e.g. ``n_steps``)."""
    try:
        from stable_baselines3 import PPO
    except ImportError as err:
        raise ImportError("the PPO agent needs the rl extra: pip install 'revtool[rl]' (stable-baselines3, torch)") from err
    kw: dict[str, Any] = {"n_steps": 256, "batch_size": 64, "verbose": 0, "device": "cpu", **kwargs}
    return PPO("MlpPolicy", env, seed=seed, **kw)


__all__ = ["available", "make_ppo"]
