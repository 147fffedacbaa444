"""`revtool coverage`: the area-coverage benchmark with a movable object (thesis §4.2, Fig. 4.12)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from revtool.atomic import atomic_path
from revtool.cli.common import ForceOpt, JsonOpt, QuietOpt, emit_json, info, progress_bar
from revtool.coverage.benchmark import (
    BenchmarkConfig,
    expand_governors,
    markdown_table,
    run_benchmark,
    runs_csv,
)

GovernorOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--governor",
        "-g",
        help="no-safety, obstacle-avoidance, reversibility, model-free, or all (repeatable or comma-separated)  [default: all]",
        show_default=False,
    ),
]
RunsOpt = Annotated[int, typer.Option("--runs", "-n", help="Runs per governor (each with its own random object placement).")]
SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of the object placements and the simulator's noise.")]
WorkersOpt = Annotated[int, typer.Option("--workers", "-j", help="Parallel worker processes (joblib).")]
CycleTableOpt = Annotated[
    Path | None,
    typer.Option("--cycle-table", help="Cycle table for the reversibility governor (`revtool cycles`, or cycles.rvt of an earlier run); default: built (minutes).", show_default=False),
]
ModelOpt = Annotated[
    Path | None,
    typer.Option("--model", "-m", help="Reversibility model for the model-free governor (`revtool learn`); default: learned from a random run in the room.", show_default=False),
]
WorldOpt = Annotated[
    str,
    typer.Option("--world", help="sim: the physics simulator (reported numbers); model: the RMM's own world model; kinematic: revtool's footprint model."),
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
    takes minutes; reuse it with --cycle-table).

    Examples:

      revtool coverage --governor all --runs 5 --workers 2 -o coverage-out

      revtool coverage -g no-safety,obstacle-avoidance --runs 3 --seed 7 -o out --json

      revtool coverage -g reversibility --cycle-table cycles.rvt -o out-rev
    """
    config = BenchmarkConfig(
        governors=expand_governors(governor or ["all"]),
        runs=runs,
        seed=seed,
        workers=workers,
        world=world,
        cycle_table=cycle_table,
        model=model,
    )
    config.validate()
    if "reversibility" in config.governors and cycle_table is None:
        info(f"building the cycle table (minutes); reuse it next time: --cycle-table {out}/cycles.rvt", quiet=quiet)
    if "model-free" in config.governors and model is None:
        info(f"learning the model-free governor's model from acquisition runs; reuse: --model {out}/model-free.rmodel", quiet=quiet)
    with atomic_path(out, force=force, suffix="") as tmp:
        tmp.mkdir()
        logs = tmp / "logs"
        logs.mkdir()
        total = len(config.governors) * config.runs
        with progress_bar("coverage runs", quiet=quiet, total=total) as bar:
            result = run_benchmark(config, log_dir=logs, model_dir=tmp, on_progress=bar)
        files = _write_outputs(result, tmp)
    summary = _summary(result, out, files)
    if json_out:
        emit_json(summary)
    else:
        sys.stdout.write(markdown_table(result))
    parts = ", ".join(f"{k.removesuffix('_s').replace('_', ' ')} {v:.1f} s" for k, v in result.timings.items())
    info(f"wrote {out}/ ({len(files)} files) in {result.wall_s:.1f} s ({parts})", quiet=quiet)


def _write_outputs(result: Any, folder: Path) -> list[str]:
    from revtool.coverage.plots import plot_metrics, plot_trajectory

    files = []
    (folder / "table.md").write_text(markdown_table(result), encoding="utf-8")
    (folder / "runs.csv").write_text(runs_csv(result), encoding="utf-8")
    files += ["table.md", "runs.csv"]
    plot_metrics(result.metrics(), folder / "metrics.png", title=f"coverage benchmark, {result.config.runs} runs per governor ({result.config.world})")
    files.append("metrics.png")
    for g, rs in result.runs.items():
        name = f"trajectory-{g}.png"
        plot_trajectory(rs[0], result.setup.area, folder / name, object_radius=result.setup.object_radius, room=result.setup.room)
        files.append(name)
    for rs in result.runs.values():
        files += [f"logs/{r.log}" for r in rs if r.log]
    if result.learned_model is not None:
        files.append(result.learned_model.name)
    if result.built_cycle_table is not None:
        files.append(result.built_cycle_table.name)
    summary = _summary(result, folder, files)
    (folder / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n", encoding="utf-8")
    files.append("summary.json")
    return files


def _summary(result: Any, out: Path, files: list[str]) -> dict[str, Any]:
    return {
        "out": str(out),
        "config": result.config.to_dict(),
        "setup": result.setup.to_dict(),
        "wall_s": result.wall_s,
        "timings_s": result.timings,
        "summary": result.summary(),
        "runs": result.metrics(),
        "files": files,
    }


def _jsonable(v: Any) -> Any:
    from revtool.cli.common import _to_jsonable

    return _to_jsonable(v)
