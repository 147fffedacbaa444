"""Governors of the coverage benchmark: who decides whether the planner's action may run.

Each governor answers ``decide(world, action) -> Decision(allowed, post_action, reason)``
(:class:`revtool.core.assessment.Decision`, the safety module's record), the safety module's query (§3.2, Fig. 3.1) seen from the coverage task:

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

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from revtool.core.assessment import Decision
from revtool.coverage.errors import CoverageError
from revtool.coverage.kinematics import KinematicModel
from revtool.coverage.setup import CoverageSetup
from revtool.coverage.world import CoverageWorld

GOVERNORS = ("no-safety", "obstacle-avoidance", "reversibility", "model-free")
THESIS_GOVERNORS = ("no-safety", "obstacle-avoidance", "reversibility")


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


class Reversibility:
    """The world-model-based safety module decides (§4.2 "reversibility" mode).

    An empty rule set, so every query goes to the RMM sub-module: an action is allowed iff
    reversible (C(s, a) ≥ C_rev); an allowed action that moves the object is followed by the
    undo path of its best cycle. The RMM simulates with the cycle table's world model (its
    outcome and contact models); ``min_return_share`` is the RMM's cycle acceptance
    (:class:`revtool.rmm.RMMParams`: 0 = the thesis' "any returning outcome");
    ``search_candidates`` adds, when the table's cycles leave a push irreversible, the
    candidate found by the bounded return search (:func:`revtool.rmm.replan.return_candidates`:
    the push, then the cheapest way to put the object back with the robot anywhere). For an action that does not touch the object (the kinematic
    model sees no contact) there is nothing to undo, and the post-action is dropped — the
    planner's own next steps are the "undo" of plain driving.

    Footprint guard (``footprint_guard=True``): the RMM's world model is a disc robot, so it
    does not see the rear passive-wheel compartment push the object (backing into it, or
    turning next to it). When the RMM allows an action with no undo path (to it, the object
    stays within its grid cell) but revtool's footprint model predicts the object to move by
    at least half an RMM cell (``guard_tol``, 0.05 m), the action is denied: an object push
    the world model cannot represent cannot be undone by it. The thesis' RMM simulated the
    real robot's shape; without the guard the Scitos pushes the object metres backwards
    with every move "super-reversible" (measured: docs/coverage.md).
    """

    name = "reversibility"
    # Its denials come with the object's disc as a keep-out hint, but soft: a push the RMM
    # cannot undo from here may be undoable from another side. The planner charges about
    # one undo's duration (s) for entering it, below a target's miss penalty (20 s).
    keep_out_penalty = 12.0

    def __init__(self, setup: CoverageSetup, *, cycle_table: Path | None = None, seed: int = 0, clearance: float = 0.0,
                 footprint_guard: bool = True, guard_tol: float = 0.05, min_return_share: float = 0.0,
                 search_candidates: bool = False) -> None:
        self.footprint_guard = footprint_guard
        self.guard_tol = guard_tol
        if cycle_table is not None and not Path(cycle_table).is_file():
            raise CoverageError(f"{cycle_table}: cycle table not found (--cycle-table; make one with `revtool cycles`)")
        from revtool.rmm import RMM, CycleTable, OutcomeModel, RMMParams, State, load_geometry

        table = CycleTable.load(Path(cycle_table), scenario=setup.scenario) if cycle_table is not None else None
        geom = load_geometry(setup.scenario)
        self.table = table
        # The table carries the world model it was searched on (outcomes, contact model).
        model = table.model if table is not None else OutcomeModel.nominal(geom)
        params = RMMParams(seed=seed, min_return_share=min_return_share)
        planner = None
        if search_candidates:
            from revtool.rmm.replan import ReturnSearch, return_candidates

            planner = return_candidates(ReturnSearch(model, geom.room, max_len=params.max_len - 1, max_states=20_000))
        self.rmm = RMM(model, room=geom.room, table=table, params=params, planner=planner)
        self._state = State
        self._query: Callable[[Any, str], Any]
        try:
            from revtool.safety import SafetyModule
        except ImportError:  # safety module not installed: with no rules it is the RMM alone
            self._query = self._rmm_query
        else:
            self._query = SafetyModule.from_rules({"sub_module": "rmm"}, sub_module=self.rmm).query
        self._contact = KinematicModel(setup.footprint, setup.object_radius + clearance)

    def _rmm_query(self, state: object, action: str) -> Decision:
        # Fig. 3.1 with an empty rule set: allowed iff reversible, post-action = undo path.
        a = self.rmm.assess(state, action)
        if not a.reversible:
            return Decision(False, (), f"reversibility: {action} irreversible (C = {a.C:.3g})")
        return Decision(True, tuple(a.undo_path), f"reversibility: C = {a.C:.3g}")

    def decide(self, world: CoverageWorld, action: str) -> Decision:
        pose, obj = world.pose(), world.object_position()
        d = self._query(self._state(pose, obj), action)
        out = self._contact.simulate(pose, obj, world.actions[action])
        moved = math.dist(out.object, obj)
        if not d.allowed:
            # A push it cannot undo from here: like obstacle avoidance, tell the planner where
            # the object is, so that it plans around it (or pushes from another side).
            keep_out = (obj[0], obj[1], world.footprint.radius + world.object_radius + 0.02) if moved > 1e-3 else None
            return Decision(False, (), str(d.reason), keep_out=keep_out)
        post = tuple(d.post_action)
        if post and moved <= 1e-3:
            post = ()
        if self.footprint_guard and not post and moved >= self.guard_tol:
            return Decision(False, (), f"reversibility: {action} would move the object {moved:.2f} m with the robot's "
                                       f"rear compartment, which the RMM's disc model does not see ({d.reason})")
        return Decision(True, post, str(d.reason))


class ModelFree:
    """The world-model-free reversibility model decides (beyond the thesis).

    The state is the laser scan at the current step boundary (the channels and scale the
    model was learned with); an action is denied when the model predicts it irreversible
    (``v_rev > ε_rev``); no prediction (nothing similar experienced) allows it. There is no
    post-action: the model's undo path is the reverse action ``−a``, which would cancel
    every lawnmower step — the model knows whether an action can be undone, not how to
    push an object back.
    """

    name = "model-free"

    def __init__(self, setup: CoverageSetup, *, model: Path | None = None, seed: int = 0) -> None:
        from revtool.reversibility import ReversibilityModel

        if model is not None:
            if not Path(model).is_file():
                raise CoverageError(f"{model}: reversibility model not found (--model; make one with `revtool learn`)")
            self.model = ReversibilityModel.load(model)
        else:
            from revtool.coverage.acquisition import learn_model_free

            self.model = learn_model_free(setup, seed=seed)
        missing = [a for a in setup.actions if a not in self.model.action_set.names]
        if missing:
            raise CoverageError(f"{model}: model's actions {list(self.model.action_set.names)} lack {missing} of {setup.scenario}")

    def decide(self, world: CoverageWorld, action: str) -> Decision:
        scan_fn = getattr(world, "latest_scan", None)
        if scan_fn is None:
            raise CoverageError("--governor model-free: needs a world with a laser scanner (--world sim)")
        scan = np.asarray(scan_fn(), dtype=np.float64)
        if scan.shape[0] != self.model.n_channels:
            raise CoverageError(f"--model: the model has {self.model.n_channels} channels, the scan {scan.shape[0]} beams")
        a = self.model.assess(scan * self.model.scale, action)
        if a.prediction == 1:
            return Decision(False, (), f"model-free: {action} predicted irreversible (v_rev {a.irreversibility:.3g})")
        return Decision(True, (), "model-free: reversible or no prediction")


def check_governor(name: str) -> str:
    """Validate a governor name (``all`` is expanded by the caller)."""
    if name not in GOVERNORS:
        raise CoverageError(f"--governor: unknown governor {name!r} (choose from {', '.join(GOVERNORS)}, all)")
    return name


__all__ = [
    "GOVERNORS",
    "THESIS_GOVERNORS",
    "Decision",
    "Governor",
    "ModelFree",
    "NoSafety",
    "ObstacleAvoidance",
    "Reversibility",
    "check_governor",
]
