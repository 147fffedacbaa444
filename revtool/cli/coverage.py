"""`revtool coverage`: the area-coverage benchmark with a movable object (thesis §4.2, Fig. 4.12)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Literal

import typer

from revtool.cli.common import ForceOpt, JsonOpt, OneOf, QuietOpt, emit_json, info, progress_bar, workers_option

GOVERNORS = ("no-safety", "obstacle-avoidance", "reversibility", "model-free")  # revtool.coverage.GOVERNORS
World = Literal["sim", "kinematic", "model"]  # revtool.coverage.WORLDS
Undo = Literal["closed", "open"]  # revtool.coverage.undo.UNDO_MODES
Contact = Literal["fitted", "motion", "centres"]  # revtool.coverage.benchmark.CONTACTS
Planner = Literal["detour", "retry"]  # revtool.coverage.planner.PLANNERS

GovernorOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--governor",
        "-g",
        parser=OneOf(lambda: GOVERNORS, extra=("all",), lists=True),
        help=f"{', '.join(GOVERNORS)}, or all (the thesis' three: model-free only when named; repeatable or comma-separated)  [default: all]",
        show_default=False,
    ),
]
RunsOpt = Annotated[int, typer.Option("--runs", "-n", help="Runs per governor (each with its own random object placement).")]
SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of the object placements and the simulator's noise.")]
WorkersOpt = Annotated[int, workers_option("one (governor, run) each; when the cycle table is built, a share of its object positions each")]
CycleTableOpt = Annotated[
    Path | None,
    typer.Option("--cycle-table", help="Cycle table for the reversibility governor (`revtool cycles`, or cycles.rvt of an earlier run); default: built (minutes).", show_default=False),
]
ModelOpt = Annotated[
    Path | None,
    typer.Option("--model", "-m", help="Reversibility model for the model-free governor (`revtool learn`); default: learned from a random run in the room.", show_default=False),
]
WorldOpt = Annotated[
    World,
    typer.Option("--world", help="sim: the physics simulator (reported numbers); model: the RMM's own world model; kinematic: revtool's footprint model."),
]
UndoOpt = Annotated[
    Undo,
    typer.Option("--undo", help="Reversibility governor's undo paths: closed (re-planned from the observed object after each action, stopped within 0.05 m) or open (executed as given, the thesis)."),
]
ContactOpt = Annotated[
    Contact,
    typer.Option("--contact", help="RMM push model for the cycle table it builds: fitted (to logged pushes of a staged acquisition run), motion (pushed along the robot's motion, the nominal model) or centres (line of centres)."),
]
AcceptOpt = Annotated[
    str,
    typer.Option("--accept", help="RMM cycle acceptance: the share of the 10 noisy outcomes a cycle must return in (0.8 = 8 of 10), or any (one returning outcome suffices: the thesis' C_p)."),
]
PlannerOpt = Annotated[
    Planner,
    typer.Option("--planner", help="detour (remembers denials, plans around the object at once) or retry (the thesis' robot: tries the cell again from other positions before skipping it)."),
]
OutOpt = Annotated[Path, typer.Option("--out", "-o", help="Output folder (created; refuses an existing one without --force).", show_default=False)]


def command(
    out: OutOpt,
    governor: GovernorOpt = None,
    runs: RunsOpt = 5,
    seed: SeedOpt = 0,
    workers: WorkersOpt = 1,
    cycle_table: CycleTableOpt = None,
    model: ModelOpt = None,
    world: WorldOpt = "sim",
    undo: UndoOpt = "closed",
    contact: ContactOpt = "fitted",
    accept: AcceptOpt = "0.8",
    planner: PlannerOpt = "detour",
    json_out: JsonOpt = False,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Cover the 5 × 4 m area (80 cells) lawnmower-style with a movable object in it, under
    each governor, and compare with the thesis (Fig. 4.12).

    Writes into OUT: table.md (revtool beside the thesis), summary.json, runs.csv,
    metrics.png (bars per governor, mean ± sd), trajectory-GOVERNOR.png (run 0 of each),
    logs/GOVERNOR-runI.mcap (one ROS 2 MCAP log per run, replayable in Foxglove),
    model-free.rmodel (the model-free governor's learned model, when it learned one) and
    cycles.rvt (the reversibility governor's cycle table, when none was given: building it
    takes minutes; reuse it with --cycle-table) with acquisition-pushes.mcap (the logged
    pushes its fitted contact model was fitted to; the fit and its held-out errors are in
    summary.json).

    The thesis' reversibility governor: --undo open --contact motion --accept any; the
    thesis' planner: --planner retry.

    Examples:

      revtool coverage --governor all --runs 5 --workers 2 -o coverage-out

      revtool coverage -g no-safety,obstacle-avoidance --runs 3 --seed 7 -o out --json

      revtool coverage -g reversibility --cycle-table cycles.rvt -o out-rev

      revtool coverage -g no-safety,obstacle-avoidance --planner retry -o out-retry
    """
    from revtool.coverage.benchmark import BenchmarkConfig, expand_governors, markdown_table
    from revtool.coverage.outputs import run_benchmark_to_folder

    config = BenchmarkConfig(
        governors=expand_governors(governor or ["all"]),
        runs=runs,
        seed=seed,
        workers=workers,
        world=world,
        cycle_table=cycle_table,
        model=model,
        undo=undo,
        contact=contact,
        accept=_share(accept),
        planner=planner,
    )
    config.validate()
    if "reversibility" in config.governors and cycle_table is None:
        info(f"building the cycle table (minutes); reuse it next time: --cycle-table {out}/cycles.rvt", quiet=quiet)
    if "model-free" in config.governors and model is None:
        info(f"learning the model-free governor's model from acquisition runs; reuse: --model {out}/model-free.rmodel", quiet=quiet)
    total = len(config.governors) * config.runs
    with progress_bar("coverage runs", quiet=quiet, total=total) as bar:
        result, summary = run_benchmark_to_folder(config, out, force=force, on_progress=bar)
    if json_out:
        emit_json(summary)
    else:
        sys.stdout.write(markdown_table(result))
    parts = ", ".join(f"{k.removesuffix('_s').replace('_', ' ')} {v:.1f} s" for k, v in result.timings.items())
    info(f"wrote {out}/ ({len(summary['files'])} files) in {result.wall_s:.1f} s ({parts})", quiet=quiet)


def _share(text: str) -> float:
    """``--accept``: ``any`` (0) or a share in [0, 1]."""
    from revtool.coverage.errors import CoverageError

    if text.strip().lower() == "any":
        return 0.0
    try:
        return float(text)
    except ValueError:
        raise CoverageError(f"--accept: must be 'any' or a share in [0, 1], got {text!r}") from None
