"""`revtool identify-pairs`: which actions undo which, from a log alone (docs/identify-pairs.md)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer

from revtool.cli.common import (
    ChannelsOpt,
    CmdVelTopicOpt,
    ExecutorOpt,
    ForceOpt,
    JsonOpt,
    LogsArg,
    OdomTopicOpt,
    QuietOpt,
    RosDistroOpt,
    ScaleOpt,
    ScanTopicOpt,
    SchedulerOpt,
    TopicMapOpt,
    WorkersOpt,
    emit_json,
    info,
    out_console,
    progress_bar,
    topic_map_from_options,
)
from revtool.core.errors import UsageError
from revtool.pairs.params import PairParams

if TYPE_CHECKING:
    from revtool.pairs import PairsResult

PairDistance = Literal["manhattan", "euclidean", "sqeuclidean", "chebyshev"]  # revtool.pairs.params.DISTANCES
PairMode = Literal["auto", "continuous", "discrete"]  # revtool.pairs.params.MODES
OutputOpt = Annotated[Path, typer.Option("--output", "-o", help="Output folder (plots, pairs.csv, summary.json, reverse_pairs.json).", show_default=False)]
EpsTOpt = Annotated[str, typer.Option("--eps-t", help="Threshold on d_rev for TT pairs: 'auto' or a number.")]
EpsROpt = Annotated[str, typer.Option("--eps-r", help="Threshold on d_rev for RR and RT-TR pairs: 'auto' or a number.")]
DistanceOpt = Annotated[PairDistance, typer.Option("--distance", help="d_rev between states (learn has scaled instead of chebyshev: its weights come from the model's states).")]
ModeOpt = Annotated[PairMode, typer.Option("--mode", help=(
    "Analysis. auto: discrete when the log has an action set of 2 or more actions, "
    "every step has an action id and at least 90 % of the steps moved as their action says (each "
    "component within 25 %); otherwise continuous."))]
TransTolOpt = Annotated[float, typer.Option("--trans-tol", help="|m_trans| at or below this (m) counts as zero when sorting steps into T/R.")]
RotTolOpt = Annotated[float, typer.Option("--rot-tol", help="|m_rot| at or below this (rad) counts as zero when sorting steps into T/R.")]


def command(
    logs: LogsArg,
    output: OutputOpt,
    eps_t: EpsTOpt = "auto",
    eps_r: EpsROpt = "auto",
    distance: DistanceOpt = "manhattan",
    mode: ModeOpt = "auto",
    trans_tol: TransTolOpt = 1e-6,
    rot_tol: RotTolOpt = 1e-6,
    topic_map: TopicMapOpt = None,
    scan_topic: ScanTopicOpt = None,
    odom_topic: OdomTopicOpt = None,
    cmd_vel_topic: CmdVelTopicOpt = None,
    channels: ChannelsOpt = None,
    scale: ScaleOpt = None,
    ros_distro: RosDistroOpt = "humble",
    workers: WorkersOpt = 1,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
) -> None:
    """Identify reverse-action pairs (TT / RR / RT-TR) with automatic thresholds.

    Continuous actions (thesis §4.1.2): d_rev of single actions (Fig. 4.7) and of
    consecutive pairs p, q against d_act(0, p+q) = |p_t+q_t| + |p_r+q_r| (Figs. 4.8-4.10);
    thresholds from the noise floor near p+q = 0 (paper: eps_revT = 10, eps_revR = 100);
    rules "q = slope*p + intercept" with Spearman rho and R², or "no rule". Discrete actions:
    each action's reverse = the action minimising median d_rev after it.

    Writes into DIR: fig4.7_single_actions.png, fig4.8_TT.png, fig4.9_RR.png,
    fig4.10_RT-TR.png (or discrete_pairs.png), pairs.csv, summary.json and
    reverse_pairs.json (for `revtool learn --pairs`).

    Examples:

      revtool identify-pairs runs/scitos-continuous.mcap -o pairs/

      revtool identify-pairs runs/k.mcap -o pairs-k/ --json --force

      revtool identify-pairs run.mcap -o p/ --eps-t 10 --eps-r 100

      revtool identify-pairs real.bag -o p/ --odom-topic /odom --channels 0:726:2

      revtool identify-pairs runs/*.mcap -j 4 -o pairs-all/
    """
    from revtool.core.epsilon import parse_eps

    t, r = (parse_eps(v, name) for v, name in ((eps_t, "--eps-t"), (eps_r, "--eps-r")))  # "auto": None
    params = PairParams(distance=distance, mode=mode, eps_t=None if isinstance(t, str) else t,
                        eps_r=None if isinstance(r, str) else r, trans_tol=trans_tol, rot_tol=rot_tol)
    try:
        params.validate()
    except Exception as err:
        raise UsageError(str(err)) from err
    from revtool.core.outputs import Outputs
    from revtool.pairs import identify_pairs_to_folder, read_with_actions

    Outputs("identify-pairs", folders=[output], inputs=[*logs, topic_map], force=force)  # checked before any work

    tmap = topic_map_from_options(topic_map, scan_topic, odom_topic, cmd_vel_topic, channels, ros_distro, scale)
    with progress_bar("reading", quiet=quiet) as bar:
        table = read_with_actions(logs, tmap, on_progress=bar, workers=workers, executor=executor, scheduler=scheduler)
    with progress_bar("pairs", quiet=quiet) as bar:
        result, summary = identify_pairs_to_folder(table, output, params, logs=logs, force=force, on_progress=bar)
    if json_out:
        emit_json(summary)
    else:
        _print_summary(result, output, quiet=quiet)


def _print_summary(result: PairsResult, output: Path, *, quiet: bool) -> None:
    from rich import box
    from rich.table import Table

    sm = result.summary
    if result.mode == "continuous":
        tab = Table(title=f"reverse-action pairs ({sm['pairs_analysed']} pairs, d_rev = {result.distance})", box=box.SIMPLE)
        for col in ("set", "pairs", "ε", "paper ε", "identified", "Spearman ρ", "slope", "R²", "rule"):
            tab.add_column(col)
        for name, r in result.sets.items():
            dep, fit = r.dependence, r.fit
            tab.add_row(
                name, str(r.n), f"{r.threshold.value:.4g}", f"{r.threshold.paper:.4g}", str(r.n_identified),
                f"{dep.rho:.2f}", "-" if fit is None else f"{fit.slope:.3f}",
                "-" if fit is None else f"{fit.r2:.2f}", "yes" if r.rule else "no",
            )  # fmt: skip
        out_console.print(tab)
        for name, r in result.sets.items():
            dep = r.dependence
            ci = f"ρ = {dep.rho:.3f}, {PairParams().confidence:.0%} CI [{dep.lo:.3f}, {dep.hi:.3f}]"
            out_console.print(f"{name}: {r.words}" + (f" ({ci})" if r.rule else f" ({r.reason})"), markup=False)
        info(f"wrote {output}/", quiet=quiet)
        return
    else:
        tab = Table(title=f"reverse actions ({sm['pairs_analysed']} pairs, d_rev = {result.distance})")
        for col in ("action", "reverse", "score", "runner-up", "note"):
            tab.add_column(col)
        for name, a in sm["per_action"].items():
            score = a.get("score")
            tab.add_row(name, str(a.get("reverse") or "-"), "-" if score is None else f"{score:.3f}", str(a.get("runner_up", "-")), a.get("reason", ""))
    out_console.print(tab)
    info(f"wrote {output}/", quiet=quiet)


__all__ = ["command"]
