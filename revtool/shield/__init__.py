"""Safety in the loop (docs/shield.md): a reversibility shield for Gymnasium and its benchmark.

- :mod:`.wrapper` — :class:`ReversibilityShield`, a :class:`gymnasium.Wrapper` that vetoes
  actions any assessor of :mod:`revtool.core.assessment` predicts irreversible, online
  (learning from the agent's own steps, with reversal probes) or pre-loaded;
- :mod:`.oracle` — :class:`CollisionOracle`, the ground-truth collision check (the ceiling);
- :mod:`.contact` — :class:`ContactAssessor`, which learns online from the bumper (else
  stalls) which (state, action) lead to contact; the shield's ``contact=`` (veto if either);
- :mod:`.rl` — a Stable-Baselines3 PPO agent (optional extra ``rl``);

The environments are :mod:`sim_logger.gym`.
"""

from revtool.reversibility.contact import ContactAssessor
from revtool.shield.oracle import CollisionOracle
from revtool.shield.wrapper import ReversibilityShield, scenario_action_set

__all__ = ["CollisionOracle", "ContactAssessor", "ReversibilityShield", "scenario_action_set"]
