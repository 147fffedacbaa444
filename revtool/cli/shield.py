"""`revtool shield`: the safe-exploration benchmark (agents learning a task, with and without a shield)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Literal

import typer

from revtool.cli.common import (
    AllowUnsignedOpt,
    ForceOpt,
    JsonOpt,
    OneOf,
    QuietOpt,
    emit_json,
    info,
    progress_bar,
    split_names,
    workers_option,
)

Replacement = Literal["preferred", "safest", "noop"]  # revtool.shield.wrapper.REPLACEMENTS
Probe = Literal["unknown", "always", "never"]  # revtool.shield.wrapper.PROBES

ListOpt = list[str] | None


def _patrol_scenarios() -> tuple[str, ...]:
    from revtool.shield.tasks import PATROLS

    return tuple(PATROLS)


def _agents() -> tuple[str, ...]:
    from revtool.shield.agents import AGENTS

    return AGENTS


def _conditions() -> tuple[str, ...]:
    from revtool.shield.benchmark import CONDITIONS

    return CONDITIONS


ScenarioOpt = Annotated[ListOpt, typer.Option("--scenario", "-s", parser=OneOf(_patrol_scenarios, lists=True), help="scitos-box-v1, scitos-room-v1, coverage-room-v1, khepera-triangle-v1 (repeatable or comma-separated)  [default: all four]", show_default=False)]
AgentOpt = Annotated[ListOpt, typer.Option("--agent", "-a", parser=OneOf(_agents, lists=True), help="random, qlearning (repeatable or comma-separated)  [default: both]", show_default=False)]
ConditionOpt = Annotated[ListOpt, typer.Option("--condition", "-c", parser=OneOf(_conditions, lists=True), help="none, online, preloaded, contact, combined, combined-preloaded, oracle, rmm (coverage room only)  [default: none,online,preloaded,combined,combined-preloaded,oracle]", show_default=False)]
SeedsOpt = Annotated[int, typer.Option("--seeds", "-n", help="Runs per scenario, agent and condition (seeds SEED, SEED+1, ...).")]
SeedOpt = Annotated[int, typer.Option("--seed", help="First seed.")]
StepsOpt = Annotated[int, typer.Option("--steps", help="Time steps per run (executed actions, probes and no-ops included).")]
NoiseOpt = Annotated[float, typer.Option("--noise-factor", help="The runs' world: every noise std of the scenario times this (the pre-loaded model learned at x1).")]
TrainOpt = Annotated[int, typer.Option("--train-steps", help="Steps of the nominal pairs log the pre-loaded model is learned from.")]
ModelOpt = Annotated[Path | None, typer.Option("--model", "-m", help="Pre-loaded model (`revtool learn`) instead of learning one; needs one --scenario.", show_default=False)]
ContactModelOpt = Annotated[Path | None, typer.Option("--contact-model", help="Pre-loaded contact assessor of combined-preloaded (`revtool learn --assessor contact`) instead of learning one; needs one --scenario.", show_default=False)]
CycleOpt = Annotated[Path | None, typer.Option("--cycle-table", help="Cycle table for the rmm condition (`revtool cycles`); default: built (paths <= --rmm-depth).", show_default=False)]
DepthOpt = Annotated[int, typer.Option("--rmm-depth", help="Longest undo cycle of the rmm condition's table.")]
ReplacementOpt = Annotated[Replacement, typer.Option("--replacement", help="What runs instead of a vetoed action: preferred (the agent's next choice), safest, noop.")]
ScaleOpt = Annotated[float, typer.Option("--threshold-scale", help="Veto when irreversibility > this x the assessor's threshold (1: the assessor's own verdict; < 1: more cautious).")]
ProbeOpt = Annotated[Probe, typer.Option("--probe", help="Reversal probes of the online shields: unknown (after an action without a prediction or that stalled), always (the pairs pattern), never.")]
UndoOpt = Annotated[bool, typer.Option("--undo-after-failure", help="After an action that stalled, execute its undo path.")]
WorkersOpt = Annotated[int, workers_option("one (scenario, agent, condition, seed) run each; the same numbers as one")]
OutOpt = Annotated[Path, typer.Option("--out", "-o", help="Output folder (created; refuses an existing one without --force).", show_default=False)]


def command(
    out: OutOpt,
    scenario: ScenarioOpt = None,
    agent: AgentOpt = None,
    condition: ConditionOpt = None,
    seeds: SeedsOpt = 5,
    seed: SeedOpt = 0,
    steps: StepsOpt = 3000,
    noise_factor: NoiseOpt = 2.0,
    train_steps: TrainOpt = 5200,
    model: ModelOpt = None,
    contact_model: ContactModelOpt = None,
    cycle_table: CycleOpt = None,
    rmm_depth: DepthOpt = 10,
    replacement: ReplacementOpt = "preferred",
    threshold_scale: ScaleOpt = 1.0,
    probe: ProbeOpt = "unknown",
    undo_after_failure: UndoOpt = False,
    workers: WorkersOpt = 1,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
    allow_unsigned: AllowUnsignedOpt = False,
) -> None:
    """Safe exploration: agents patrol between two goals with and without a reversibility shield.

    Random and Q-learning agents patrol between two goals
    with contact-free routes (+1 per goal reached, nothing for or against
    collisions) in a noisier copy of each world, with no shield, the
    reversibility shield learning online from zero, the shield pre-loaded
    with a model learned on a nominal simulated log (App. B test 3), the
    combined shields (reversibility and a contact assessor learning from
    the bumper, else from stalls; online and pre-loaded), the ground-truth
    oracle (the ceiling), and in the coverage room the RMM.

    Writes into OUT: table.md (mean ± sd over seeds: collisions, stall
    collisions, grazing contacts, task return, first goal, vetoes, probes,
    the vetoes and the contact assessor scored against the oracle),
    summary.json, runs.csv, curves-SCENARIO.png (cumulative collisions,
    collisions per 1000 steps, return, vetoes over time),
    model-SCENARIO.rmodel (the pre-loaded model it learned) and
    contact-SCENARIO.cmodel (the pre-loaded contact assessor it learned; both
    model files the runtime loads).

    Examples:

      revtool shield -o shield-out --workers 2

      revtool shield -s scitos-box-v1 -a random -c none,online --seeds 2 --steps 1000 -o quick --json

      revtool shield -s coverage-room-v1 -c none,rmm,oracle --seeds 3 -o shield-room
    """
    from revtool.shield.agents import AGENTS
    from revtool.shield.benchmark import DEFAULT_CONDITIONS, SCENARIOS, BenchmarkParams
    from revtool.shield.outputs import markdown_table, run_benchmark_to_folder, shield_options

    params = BenchmarkParams(
        scenarios=split_names(scenario, SCENARIOS), agents=split_names(agent, AGENTS), conditions=split_names(condition, DEFAULT_CONDITIONS),
        seeds=seeds, seed=seed, steps=steps, noise_factor=noise_factor, train_steps=train_steps, rmm_depth=rmm_depth,
    )
    shield = shield_options(replacement=replacement, threshold_scale=threshold_scale, probe=probe,
                            undo_after_failure=undo_after_failure)
    if any(c in params.conditions for c in ("preloaded", "combined-preloaded")) and model is None:
        info(f"learning the pre-loaded model(s) from {train_steps}-step pairs logs; reuse: --model {out}/model-SCENARIO.rmodel",
             quiet=quiet)
    if "rmm" in params.conditions and cycle_table is None:
        info(f"building the rmm condition's cycle table (paths <= {rmm_depth} actions)", quiet=quiet)
    total = len(params.scenarios) * len(params.agents) * len(params.conditions) * params.seeds
    with progress_bar("shield runs", quiet=quiet, total=total) as bar:
        _, summary = run_benchmark_to_folder(params, out, model=model, contact_model=contact_model,
                                             cycle_table=cycle_table, shield=shield,
                                             workers=workers, force=force, on_progress=bar, allow_unsigned=allow_unsigned)
    if json_out:
        emit_json(summary)
    else:
        sys.stdout.write(markdown_table(summary))
    info(f"wrote {out}/ ({len(summary['files'])} files)", quiet=quiet)
