"""Safety in the loop (docs/shield.md): a reversibility shield for Gymnasium and its benchmark.

- :mod:`.wrapper` — :class:`ReversibilityShield`, a :class:`gymnasium.Wrapper` that vetoes
  actions any assessor of :mod:`revtool.assessment` predicts irreversible, online
  (learning from the agent's own steps, with reversal probes) or pre-loaded;
- :mod:`.oracle` — :class:`CollisionOracle`, the ground-truth collision check (the ceiling);

The environments are :mod:`sim_logger.gym`.
"""

from revtool.shield.oracle import CollisionOracle
from revtool.shield.wrapper import ReversibilityShield, scenario_action_set

__all__ = ["CollisionOracle", "ReversibilityShield", "scenario_action_set"]
