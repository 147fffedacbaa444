"""The library behind ``revtool cycles``: build the offline undo-cycle table, check one, ask the safety module.

Three modes, three functions (docs/design.md, 'The world model'; thesis §4.2, App. E):

- :func:`outcome_model` + :func:`build_cycle_table` — the outcome model (from a
  data-acquisition log, from staged random actions in the simulator, or the scenario's
  nominal actions) and the table of the best undo cycle for every analysed object position
  and action, saved as a model file;
- :func:`check_cycle_table` — load a table and replay every stored cycle on the world model;
- :func:`query_safety` — one ``(state, action)`` query of the safety module of a rules file.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from revtool.core.atomic import check_writable
from revtool.core.errors import ModelFileError, UsageError
from revtool.rmm import CycleTable, OutcomeModel, load_geometry

ProgressCallback = Callable[[int, int], None]


def outcome_model(
    scenario: str, *, log: Path | None = None, acquire: int | None = None, seed: int = 1,
    on_progress: ProgressCallback | None = None,
) -> OutcomeModel:  # fmt: skip
    """The outcome model: from ``log`` (a random-pattern log), from ``acquire`` staged random
    actions run in the simulator now, or else the scenario's nominal actions and noise."""
    geom = load_geometry(scenario)
    if log is not None and acquire is not None:
        raise UsageError("--log and --acquire are two sources of the outcome model: give one")
    if acquire is not None:
        from revtool.rmm.acquire import acquire as run_acquisition

        return run_acquisition(scenario, steps=acquire, seed=seed, on_progress=on_progress)
    if log is not None:
        from revtool.logs import read_steps

        return OutcomeModel.from_steps(geom, read_steps([log], on_progress=on_progress))
    return OutcomeModel.nominal(geom)


def build_cycle_table(
    model: OutcomeModel, output: Path, *, max_depth: int = 14, grid: float = 0.03, c_min: float = -2.0,
    workers: int = 1, force: bool = False, on_progress: ProgressCallback | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Search the cycles, save the table to ``output``; return the ``revtool cycles --json`` summary."""
    check_writable(output, force=force)
    t0 = time.perf_counter()
    table = CycleTable.build(model, max_len=max_depth, grid=grid, c_min=c_min, workers=workers, on_progress=on_progress)
    wall = time.perf_counter() - t0
    table.save(output, force=force)
    outcome = {k: {f: v[f] for f in ("mean", "std", "slide_mean", "slide_std", "n_steps", "n_contacts")}
               for k, v in model.to_dict()["actions"].items()}
    return {"output": str(output), **table.summary(), "wall_s": round(wall, 3), "workers": workers, "outcome": outcome}


def check_cycle_table(path: Path, *, scenario: str = "coverage-room-v1", grid: float = 0.03) -> dict[str, Any]:
    """Replay every cycle of the table at ``path`` on the world model; a mismatch is a ModelFileError.

    Returns the ``revtool cycles --check --json`` summary.
    """
    from revtool.rmm.search import replay_cost

    geom = load_geometry(scenario)
    table = CycleTable.load(path, scenario=geom.scenario, grid=grid)
    m = table.model
    bad = 0
    checked = 0
    for row in range(len(table.action)):
        if not math.isfinite(table.cost[row]):
            continue
        p = tuple(int(v) for v in table.paths[row, : table.length[row]])
        c = replay_cost(table.action_set, p, tuple(table.points[row]), r_robot=m.robot_radius, r_object=m.object_radius,
                        slide=m.slide_mean, cell=float(table.manifest.get("cell", 0.1)),
                        sector=2 * math.pi / int(table.manifest.get("sectors", 36)))
        checked += 1
        if not math.isclose(c, float(table.cost[row]), rel_tol=0, abs_tol=1e-9):
            bad += 1
    if bad:
        raise ModelFileError(f"{path}: {bad} of {checked} cycles do not replay to their stored cost on the world model")
    return {"table": str(path), **table.summary(), "replayed": checked, "mismatches": 0}


def query_safety(rules: Path, state: Sequence[float], action: str, scenario: str = "coverage-room-v1") -> dict[str, Any]:
    """Ask the safety module of ``rules`` about ``action`` in ``state`` = (x, y, θ, ox, oy).

    The state must be finite and the action one of the module's actions, or, when neither
    the rules file nor its sub-module names any, one of ``scenario``'s (the room the state
    is a pose in): anything else is a usage error, never an answer.
    Returns ``{"allowed", "post_action", "reason"}`` (the ``revtool cycles --rules --json`` summary).
    """
    from revtool.safety import SafetyModule

    if len(state) != 5:
        raise UsageError(f"--state: expected five numbers x,y,theta,ox,oy, got {len(state)}")
    if not all(math.isfinite(v) for v in state):
        raise UsageError(f"--state: expected five finite numbers x,y,theta,ox,oy, got {','.join(map(str, state))}")
    module = SafetyModule.from_rules(rules)
    actions = module.actions
    if actions is None:
        from sim_logger import load_scenario

        actions = load_scenario(scenario).action_names
    if action not in actions:
        raise UsageError(f"--action {action!r}: unknown action (actions: {', '.join(actions)})")
    d = module.query({"pose": list(state[:3]), "object": list(state[3:])}, action)
    return {"allowed": d.allowed, "post_action": list(d.post_action), "reason": d.reason}


__all__ = ["build_cycle_table", "check_cycle_table", "outcome_model", "query_safety"]
