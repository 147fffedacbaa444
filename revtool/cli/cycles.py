"""`revtool cycles -o TABLE`: the offline undo-cycle table of the coverage room (docs/cycles.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from revtool.cli.common import SCENARIO, ForceOpt, JsonOpt, QuietOpt, emit_json, info, progress_bar, workers_option


def command(
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Cycle table file to write.", show_default=False)] = None,
    scenario: Annotated[str, typer.Option("--scenario", parser=SCENARIO, help="Simulator scenario id or TOML file (its geometry).")] = "coverage-room-v1",
    log: Annotated[
        Path | None,
        typer.Option("--log", help="Data-acquisition log (random pattern) for the outcome model; default: the scenario's nominal actions.", show_default=False),
    ] = None,
    acquire: Annotated[
        int | None,
        typer.Option("--acquire", min=1, help="Outcome model from STEPS staged random actions in the simulator (data acquisition without a log).", show_default=False),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of --acquire.")] = 1,
    max_depth: Annotated[int, typer.Option("--max-depth", min=1, max=20, help="Longest cycle, actions (App. E: 14).")] = 14,
    grid: Annotated[float, typer.Option("--grid", min=0.001, max=1.0, help="Spacing of the analyzed object positions, m (§4.2: 0.03).")] = 0.03,
    c_min: Annotated[float, typer.Option("--c-min", min=-1e6, max=0.0, help="C_min: cycles with C >= C_min are super-reversible.")] = -2.0,
    workers: Annotated[int, workers_option("a share of the analyzed object positions each")] = 1,
    check: Annotated[
        Path | None,
        typer.Option("--check", help="Instead of building: load TABLE for --scenario/--grid and replay every cycle on the world model.", show_default=False),
    ] = None,
    rules: Annotated[
        Path | None,
        typer.Option("--rules", help="Instead of building: ask the safety module of this rules file (with --state, --action).", show_default=False),
    ] = None,
    state: Annotated[
        str | None, typer.Option("--state", help="Query state 'x,y,theta,ox,oy' (m, rad; world frame).", show_default=False)
    ] = None,
    action: Annotated[str | None, typer.Option("--action", help="Query action name.", show_default=False)] = None,
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
) -> None:
    """Search the best undo cycle for every object position around the robot.

    For every object position relative to the robot on a GRID-metre grid and every action
    that moves the object from there, find the cheapest path (action, undo path) of at
    most --max-depth actions that puts the object back in its cell and the robot back in
    its pose cell (0.1 m, 2π/36 rad) on the nominal world model without walls. The search
    is exact (branch and bound over lattice states, action-set symmetry); the RMM later
    re-simulates these cycles online with walls and noise.

    The outcome model (per action the mean/std of the robot's displacement and how far a
    pushed object slides) comes from --log (a random-pattern coverage-room log), from
    --acquire STEPS (random actions run in the simulator now), or, by default, from the
    scenario's nominal action set and its actuation noise.

    Examples:

      revtool cycles -o cycles.rvt --workers 2

      revtool cycles --scenario coverage-room-v1 --max-depth 10 -o short.rvt --json

      revtool cycles --acquire 2000 --seed 1 -o measured.rvt --workers 2

    Two more modes use a table instead of building one:

      revtool cycles --check cycles.rvt --scenario coverage-room-v1

      revtool cycles --rules rules.toml --state 3.0,3.0,0.0,3.45,3.3 --action F
    """
    from revtool.core.errors import UsageError

    modes = sum(x is not None for x in (output, check, rules))
    if modes != 1:
        raise UsageError("give exactly one of -o TABLE (build), --check TABLE or --rules RULES (query)")
    if rules is not None:
        _query(rules, state, action, json_out, scenario)
        return
    if state is not None or action is not None:
        raise UsageError("--state and --action go with --rules")
    from revtool.app import cycles

    if check is not None:
        summary = cycles.check_cycle_table(check, scenario=scenario, grid=grid)
        if json_out:
            emit_json(summary)
        else:
            info(f"{check}: {summary['scenario']}, grid {summary['grid']} m, {summary['replayed']} cycles replayed, all match",
                 quiet=quiet)
        return
    assert output is not None
    from revtool.core.outputs import Outputs

    Outputs("cycles", files=[output], inputs=[log, scenario], force=force)  # checked before any work
    source = "data acquisition" if acquire is not None else "reading log" if log is not None else "outcome model"
    with progress_bar(source, quiet=quiet or (log is None and acquire is None)) as bar:
        model = cycles.outcome_model(scenario, log=log, acquire=acquire, seed=seed, on_progress=bar)
    with progress_bar("searching cycles", quiet=quiet) as bar:
        summary = cycles.build_cycle_table(model, output, max_depth=max_depth, grid=grid, c_min=c_min, workers=workers,
                                           force=force, on_progress=bar)
    if json_out:
        emit_json(summary)
    else:
        info(
            f"{output}: {summary['points']} (position, action) pairs, {summary['with_cycle']} with a cycle of <= "
            f"{max_depth} actions, {summary['super_reversible']} super-reversible (C >= {c_min}); {summary['wall_s']:.1f} s",
            quiet=quiet,
        )
        for name, row in summary["per_action"].items():
            med = "-" if row["median_cost"] is None else f"{row['median_cost']:.2f}"
            info(f"  {name}: {row['points']} points, {row['with_cycle']} with a cycle, median cost {med}", quiet=quiet)


def _query(rules: Path, state: str | None, action: str | None, json_out: bool, scenario: str) -> None:
    from revtool.app.cycles import query_safety
    from revtool.core.errors import UsageError

    if state is None or action is None:
        raise UsageError("--rules needs --state x,y,theta,ox,oy and --action NAME")
    try:
        vals = [float(v) for v in state.split(",")]
    except ValueError:
        raise UsageError(f"--state {state!r}: expected five numbers x,y,theta,ox,oy") from None
    if len(vals) != 5:
        raise UsageError(f"--state {state!r}: expected five numbers x,y,theta,ox,oy")
    out = query_safety(rules, vals, action, scenario)
    if json_out:
        emit_json(out)
    else:
        verdict = "allowed" if out["allowed"] else "denied"
        post = f", then {' '.join(map(str, out['post_action']))}" if out["post_action"] else ""
        typer.echo(f"{action}: {verdict}{post} ({out['reason']})")
