"""`revtool cycles -o TABLE`: the offline undo-cycle table of the coverage room (SPEC §10)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from revtool.atomic import check_writable
from revtool.cli.common import ForceOpt, JsonOpt, QuietOpt, emit_json, info, progress_bar


def command(
    output: Annotated[Path, typer.Option("--output", "-o", help="Cycle table file to write.", show_default=False)],
    scenario: Annotated[str, typer.Option("--scenario", help="Simulator scenario id or TOML file (its geometry).")] = "coverage-room-v1",
    log: Annotated[
        Path | None,
        typer.Option("--log", help="Data-acquisition log (random pattern) for the outcome model; default: the scenario's nominal actions.", show_default=False),
    ] = None,
    max_depth: Annotated[int, typer.Option("--max-depth", min=1, max=20, help="Longest cycle, actions (App. E: 14).")] = 14,
    grid: Annotated[float, typer.Option("--grid", min=0.001, help="Spacing of the analyzed object positions, m (§4.2: 0.03).")] = 0.03,
    c_min: Annotated[float, typer.Option("--c-min", max=0.0, help="C_min: cycles with C >= C_min are super-reversible.")] = -2.0,
    workers: Annotated[int, typer.Option("--workers", "-w", min=1, help="Processes (joblib) across positions.")] = 1,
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

    The outcome model comes from --log (a random-pattern coverage-room log: per action
    the mean/std of the robot's displacement and the object's slide) or, without it,
    from the scenario's nominal action set and its actuation noise.

    Examples:

      revtool cycles -o cycles.rvt --workers 2

      revtool cycles --scenario coverage-room-v1 --max-depth 10 -o short.rvt --json

      revtool cycles --log runs/acquisition.mcap -o cycles.rvt --force
    """
    from revtool.rmm import CycleTable, OutcomeModel, load_geometry

    check_writable(output, force=force)
    geom = load_geometry(scenario)
    if log is not None:
        from revtool.logs import read_steps

        with progress_bar("reading log", quiet=quiet) as bar:
            steps = read_steps([log], on_progress=bar)
        model = OutcomeModel.from_steps(geom, steps)
    else:
        model = OutcomeModel.nominal(geom)
    t0 = time.perf_counter()
    with progress_bar("searching cycles", quiet=quiet) as bar:
        table = CycleTable.build(model, max_len=max_depth, grid=grid, c_min=c_min, workers=workers, on_progress=bar)
    wall = time.perf_counter() - t0
    table.save(output, force=force)
    summary = {"output": str(output), **table.summary(), "wall_s": round(wall, 3), "workers": workers}
    if json_out:
        emit_json(summary)
    else:
        info(
            f"{output}: {summary['points']} (position, action) pairs, {summary['with_cycle']} with a cycle of <= "
            f"{max_depth} actions, {summary['super_reversible']} super-reversible (C >= {c_min}); {wall:.1f} s",
            quiet=quiet,
        )
        for name, row in summary["per_action"].items():
            med = "-" if row["median_cost"] is None else f"{row['median_cost']:.2f}"
            info(f"  {name}: {row['points']} points, {row['with_cycle']} with a cycle, median cost {med}", quiet=quiet)
