"""`revtool collect`: run a simulator scenario with a movement pattern, write MCAP log(s)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import typer

from revtool.cli.common import (
    RECIPE,
    SCENARIO,
    Executor,
    ForceOpt,
    JsonOpt,
    QuietOpt,
    emit_json,
    info,
    progress_bar,
    workers_option,
)

Pattern = Literal["pairs", "model-pairs", "continuous", "random", "teleop"]  # sim_logger.robot_style.STYLE_PATTERNS
Style = Literal["revtool", "robot"]


def command(
    output: Annotated[Path, typer.Option("-o", "--output", help="Output .mcap file (one run) or directory.", show_default=False)],
    scenario: Annotated[str | None, typer.Option("--scenario", parser=SCENARIO, help="Scenario id (e.g. khepera-triangle-v1) or a scenario .toml file.", show_default=False)] = None,
    pattern: Annotated[Pattern, typer.Option("--pattern", help="Movement pattern (teleop: --style robot only).")] = "pairs",
    steps: Annotated[int | None, typer.Option("--steps", help="Actions per run.", show_default=False)] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="Seed of run 0; run r uses seed + r. [default: 0, or the recipe's]", show_default=False)] = None,
    runs: Annotated[int | None, typer.Option("--runs", help="Number of runs. [default: 1, or the recipe's]", show_default=False)] = None,
    workers: Annotated[int, workers_option("one run each")] = 1,
    recipe: Annotated[str | None, typer.Option("--recipe", parser=RECIPE, help="A dataset recipe: name in datasets/recipes/ or a .toml path.", show_default=False)] = None,
    model: Annotated[Path | None, typer.Option("--model", help="Reversibility model file for --pattern model-pairs.", show_default=False)] = None,
    executor: Annotated[Executor, typer.Option("--executor", help="local (worker processes, joblib) or dask (a dask.distributed cluster).")] = "local",
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="dask scheduler address, e.g. tcp://host:8786.", show_default=False)] = None,
    yes: Annotated[bool, typer.Option("--yes", help="Write logs even when they would take over 2 GB (about 330 + 3.7 x beams bytes per step).")] = False,
    style: Annotated[Style, typer.Option("--style", help="revtool (ActionStep per step, scans at step boundaries) or robot (what a ROS robot's bag holds: /cmd_vel at 20 Hz from a velocity controller, /odom 50 Hz with drift, /scan 10 Hz, /hazard_detection bumper, /ground_truth for scoring; no /revtool/action).")] = "revtool",
    state_type: Annotated[Literal["laserscan", "pointcloud2"], typer.Option("--state-type", help="The state's message: laserscan (sensor_msgs/LaserScan on /scan) or pointcloud2 (sensor_msgs/PointCloud2 on /points: each scan as a ring of points; docs/logs.md).")] = "laserscan",
    bumper: Annotated[bool | None, typer.Option("--bumper/--no-bumper", help="--style robot: record the /hazard_detection bumper topic. [default: --bumper]", show_default=False)] = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
    json_: JsonOpt = False,
) -> None:
    """Run a simulator scenario with a movement pattern and write MCAP log(s).

    One run with -o ending in .mcap writes that file; otherwise -o is a directory and run r (seed S+r) writes DIR/<scenario>-<pattern>-s<S+r>.mcap (recipe parts with a name: DIR/<part>-<scenario>-<pattern>-s<seed>.mcap). Files are written under unique temporary names and put in place when complete; existing files are kept unless --force, and a second collect writing the same file stops with an error. The expected size is checked first: over 2 GB needs --yes. Ctrl-C or SIGTERM keeps the completed runs and leaves no partial file at a final path.

    --style robot records the run the way a ROS robot logs it (no /revtool/action; see docs/collect.md); its patterns are the ones above plus teleop (arcs, stops, reversals at random).

    Scenarios: khepera-triangle-v1, scitos-box-v1, scitos-room-v1, coverage-room-v1, l-arena-v1, pentagon-pillar-v1 (the last two: new noisy scenarios, not from the thesis), or your own scenario .toml. Recipes (datasets/recipes, or a recipe .toml path): fig4.4-khepera-pairs, fig4.5-scitos-pairs, fig4.7-scitos-continuous, appB-test3-preload, coverage-acquisition.

    Examples:

      revtool collect --scenario khepera-triangle-v1 --pattern pairs --steps 5200 --seed 1 -o runs/k.mcap

      revtool collect --scenario scitos-room-v1 --pattern continuous --steps 10000 --runs 4 --workers 4 -o runs/

      revtool collect --recipe fig4.4-khepera-pairs -o runs/

      revtool collect --scenario scitos-box-v1 --pattern pairs --steps 2000 --style robot -o robot.mcap

      revtool collect --scenario scitos-box-v1 --pattern teleop --steps 300 --style robot --no-bumper -o teleop.mcap

      revtool collect --recipe coverage-acquisition --executor dask --scheduler tcp://10.0.0.5:8786 -o runs/
    """
    from revtool.app.collect import SIZE_LIMIT, check_executor, collect, plan_jobs, resolve_recipe

    check_executor(executor, scheduler, workers)
    jobs = plan_jobs(output, scenario=scenario, pattern=pattern, steps=steps, seed=seed, runs=runs, recipe=recipe,
                     model=model, style=style, bumper=bumper, size_limit=None if yes else SIZE_LIMIT, state_type=state_type)
    inputs = [*(j.scenario for j in jobs), resolve_recipe(recipe) if recipe else None]
    into = None if [j.path for j in jobs] == [output] else output  # run files named into the folder -o
    limit = None if yes else SIZE_LIMIT

    def on_run(d: dict[str, Any]) -> None:
        info(f"wrote {d['path']}: {d['steps']} steps, {d['collisions']} collisions "
             f"({100 * d['collision_rate']:.1f} %), {d['seconds']:.1f} s", quiet=quiet)

    def run_progress(k: int, job: Any) -> Any:
        return progress_bar(f"run {k + 1}/{len(jobs)} {job.path.name}", quiet=quiet, total=job.steps)

    if len(jobs) > 1 and (workers > 1 or executor == "dask"):
        with progress_bar(f"{len(jobs)} runs", quiet=quiet, total=len(jobs)) as cb:
            count = [0]

            def on_run_bar(d: dict[str, Any]) -> None:
                count[0] += 1
                cb(count[0], len(jobs))
                on_run(d)

            result = collect(jobs, workers=workers, executor=executor, scheduler=scheduler, force=force,
                             on_run=on_run_bar, inputs=inputs, size_limit=limit, into=into)
    else:
        result = collect(jobs, workers=workers, executor=executor, scheduler=scheduler, force=force,
                         run_progress=run_progress, on_run=on_run, inputs=inputs, size_limit=limit, into=into)
    summary = result.summary()
    if json_:
        emit_json(summary)
    else:
        info(f"{summary['runs']} run(s), {summary['steps']} steps, {summary['collisions']} collisions "
             f"({100 * summary['collision_rate']:.1f} %) in {summary['seconds']:.1f} s", quiet=quiet)
