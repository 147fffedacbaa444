"""Governors of the coverage benchmark: who decides whether the planner's action may run.

Each governor answers ``decide(world, action) -> Decision(allowed, post_action, reason)``,
the safety module's query (§3.2, Fig. 3.1) seen from the coverage task:

- ``no-safety``: every action is allowed, no post-action (§4.2 "no safety").
- ``obstacle-avoidance``: an action predicted to move the object is denied, no post-action
  (§4.2: "the extrinsic rule allows only the actions that don't move the object"). The
  prediction rolls the action out in the kinematic internal model
  (:mod:`revtool.coverage.kinematics`) from the robot's pose, with its footprint and the
  object's position, the object inflated by ``clearance``.
- ``reversibility``: the world-model-based safety module (:mod:`revtool.safety` with the RMM
  and the cycle table of :mod:`revtool.rmm`) decides; an allowed action that moves the object
  comes with its undo path as post-action.
- ``model-free``: the world-model-free reversibility model (:mod:`revtool.reversibility`)
  as the safety module's sub-module — beyond the thesis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from revtool.coverage.errors import CoverageError
from revtool.coverage.kinematics import KinematicModel
from revtool.coverage.world import CoverageWorld

GOVERNORS = ("no-safety", "obstacle-avoidance", "reversibility", "model-free")
THESIS_GOVERNORS = ("no-safety", "obstacle-avoidance", "reversibility")


@dataclass(frozen=True)
class Decision:
    """The answer to a query: may the action run, and what to do right after it."""

    allowed: bool
    post_action: tuple[str, ...] = ()
    reason: str = ""
    # Optional hint with a denial: a disc (x, y, radius) the robot centre should stay out of.
    keep_out: tuple[float, float, float] | None = None


class Governor(Protocol):
    name: str

    def decide(self, world: CoverageWorld, action: str) -> Decision: ...


class NoSafety:
    """Allows everything."""

    name = "no-safety"

    def decide(self, world: CoverageWorld, action: str) -> Decision:
        return Decision(True, (), "no-safety: all actions allowed")


class ObstacleAvoidance:
    """Denies every action the kinematic model predicts to move the object."""

    name = "obstacle-avoidance"

    def __init__(self, clearance: float = 0.02, tol: float = 1e-3) -> None:
        self.clearance = clearance
        self.tol = tol
        self._model: KinematicModel | None = None

    def _model_for(self, world: CoverageWorld) -> KinematicModel:
        if self._model is None:
            self._model = KinematicModel(world.footprint, world.object_radius + self.clearance)
        return self._model

    def decide(self, world: CoverageWorld, action: str) -> Decision:
        model = self._model_for(world)
        if model.object_moves(world.pose(), world.object_position(), world.actions[action], self.tol):
            ox, oy = world.object_position()
            r = world.footprint.radius + world.object_radius + self.clearance
            return Decision(False, (), f"obstacle-avoidance: {action} predicted to move the object", keep_out=(ox, oy, r))
        return Decision(True, (), "obstacle-avoidance: object not touched")


def check_governor(name: str) -> str:
    """Validate a governor name (``all`` is expanded by the caller)."""
    if name not in GOVERNORS:
        raise CoverageError(f"--governor: unknown governor {name!r} (choose from {', '.join(GOVERNORS)}, all)")
    return name


__all__ = ["GOVERNORS", "THESIS_GOVERNORS", "Decision", "Governor", "NoSafety", "ObstacleAvoidance", "check_governor"]
