"""`revtool learn LOG... -o MODEL`: build the world-model-free reversibility model, or with
``--assessor contact`` the contact assessor (docs/learn.md)."""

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
    MemoryMapOpt,
    ModelDistance,
    OdomTopicOpt,
    QuietOpt,
    RosDistroOpt,
    ScaleOpt,
    SchedulerOpt,
    TopicMapOpt,
    WorkersOpt,
    emit_json,
    info,
    out_console,
    progress_bar,
    topic_map_from_options,
)

if TYPE_CHECKING:
    from revtool.core.outputs import Outputs
    from revtool.logs.topicmap import TopicMap

Predictor = Literal["faithful", "noise-aware", "relevance", "per-action-thresholds", "per-action-robust"]  # revtool.reversibility.params.PREDICTORS
AssessorKind = Literal["reversibility", "contact"]  # revtool.files.modelkinds.ASSESSORS
# The options only the reversibility model reads, with their defaults (--assessor contact refuses them).
REVERSIBILITY_ONLY = {"--eps-orig": "auto", "--eps-rev": "auto", "--distance": "euclidean", "--predictor": "faithful",
                      "--exact": False}


def command(
    logs: LogsArg,
    output: Annotated[Path, typer.Option("--output", "-o", help="Model file to write.", show_default=False)],
    pairs: Annotated[Path | None, typer.Option("--pairs", help="Reverse-pair table (from identify-pairs); default: the log's own pairs.", show_default=False)] = None,
    eps_orig: Annotated[str, typer.Option("--eps-orig", help="ε_orig: 'auto' or a number (units of --distance).")] = "auto",
    eps_rev: Annotated[str, typer.Option("--eps-rev", help="ε_rev: 'auto' or a number (units of --distance).")] = "auto",
    distance: Annotated[ModelDistance, typer.Option("--distance", help="d_orig = d_rev (identify-pairs has chebyshev instead of scaled: it has no per-channel weights).")] = "euclidean",
    scale: ScaleOpt = None,
    predictor: Annotated[Predictor, typer.Option("--predictor", help="faithful (thesis, the default), noise-aware (§6.2), relevance (§6.2: channels weighted by how well they tell failed from held undos), per-action-thresholds, or per-action-robust (the recommended assessor, docs/evaluate.md: ε per action, a robust noise cut for one-mode actions; needs --eps-* auto).")] = "faithful",
    exact: Annotated[bool, typer.Option("--exact", help="Compute every v_rev as the full sum (slower; decisions are exact anyway).")] = False,
    assessor: Annotated[AssessorKind, typer.Option("--assessor", help="reversibility (the model-free reversibility model, the default) or contact (the contact assessor: learns from the log's contact labels, the bumper/hazard topic, else stalls; docs/learn.md).")] = "reversibility",
    near: Annotated[float | None, typer.Option("--near", help="--assessor contact: the channels a contact remembers, those within NEAR of the closest reading (state units; default: twice the longest translation of the action set).", show_default=False)] = None,
    tol: Annotated[float | None, typer.Option("--tol", help="--assessor contact: a state matches a remembered contact when every near channel is at most TOL farther (state units)  [default: 0]", show_default=False)] = None,
    topic_map: TopicMapOpt = None,
    scan_topic: Annotated[str | None, typer.Option("--state-topic", "--scan-topic", help="Topic holding the state: a LaserScan or a PointCloud2 (--scan-topic: its older name).", show_default=False)] = None,
    odom_topic: OdomTopicOpt = None,
    cmd_vel_topic: CmdVelTopicOpt = None,
    channels: ChannelsOpt = None,
    ros_distro: RosDistroOpt = "humble",
    workers: WorkersOpt = 1,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    memory_map: MemoryMapOpt = False,
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
) -> None:
    """Learn a reversibility model from logs and save it.

    Two consecutive steps where the second undoes the first form a
    reversibility (s_init, a_fwd, s_interim, a_rev, s_final). The model keeps
    them with the distance and thresholds (auto: chosen from the log and
    reported) and reports its online success over the log itself.

    With --assessor contact it learns the contact assessor instead: from the
    log's contact labels (the bumper/hazard topic, else stalls; a simulator
    log's collision flag where it has no other), per action the contacts felt
    and their near channels; a file of kind contact, run by revtool.runtime.

    Examples:

      revtool learn runs/k.mcap -o k.rmodel

      revtool learn runs/k.mcap -o paper.rmodel --eps-orig 11000 --eps-rev 10000 --distance sqeuclidean --scale 1000

      revtool learn bag_dir --topic-map topics.toml --pairs pairs.json -o real.rmodel --json

      revtool learn runs/*.mcap -j 4 -o all.rmodel

      revtool learn fleet/*.mcap --memory-map -o fleet.rmodel

      revtool learn bag_dir --assessor contact -o bumper.cmodel
    """
    from revtool.core.outputs import Outputs

    if assessor == "contact":
        if memory_map:
            from revtool.core.errors import UsageError

            raise UsageError("--memory-map is an option of the reversibility model, not of --assessor contact")
        given = {"--eps-orig": eps_orig, "--eps-rev": eps_rev, "--distance": distance, "--predictor": predictor, "--exact": exact}
        outs = Outputs("learn", files=[output], inputs=[*logs, pairs, topic_map], force=force)
        tmap = topic_map_from_options(topic_map, scan_topic, odom_topic, cmd_vel_topic, channels, ros_distro, scale)
        _learn_contact(logs, outs, output, pairs=pairs, near=near, tol=tol, given=given, tmap=tmap, workers=workers,
                       executor=executor, scheduler=scheduler, json_out=json_out, quiet=quiet)
        return
    if near is not None or tol is not None:
        from revtool.core.errors import UsageError

        raise UsageError(f"{'--near' if near is not None else '--tol'} is an option of --assessor contact")
    from revtool.core.epsilon import parse_eps
    from revtool.reversibility.learn import learn_model
    from revtool.reversibility.params import ReversibilityParams

    params = ReversibilityParams(eps_orig=parse_eps(eps_orig, "--eps-orig"), eps_rev=parse_eps(eps_rev, "--eps-rev"),
                                 distance=distance, predictor=predictor, exact=exact)
    outs = Outputs("learn", files=[output], inputs=[*logs, pairs, topic_map], force=force)
    tmap = topic_map_from_options(topic_map, scan_topic, odom_topic, cmd_vel_topic, channels, ros_distro, scale)
    from revtool.logs.footprint import out_of_core

    with outs, out_of_core(logs, tmap, memory_map=memory_map, near=output.parent, workers=workers,
                           executor=executor) as scratch:
        with progress_bar("learning", quiet=quiet) as bar:
            model, summary = learn_model(logs, params, topic_map=tmap, pairs=pairs, on_progress=bar, workers=workers,
                                         executor=executor, scheduler=scheduler, scratch=scratch)
        model.save(outs.file(output))
    summary = {"output": str(output), **summary}
    if json_out:
        emit_json(summary)
        return
    # The result on stdout (like the other commands' tables); -q silences only stderr.
    def result(line: str) -> None:
        out_console.print(line, markup=False, highlight=False)

    per = summary["metrics"]["reversibilities_per_action"]
    auto = summary.get("auto_actions")
    if auto:
        result(f"automatic actions {', '.join(a['name'] for a in auto['actions'] or ())}; reverse pairs "
             f"{', '.join(f'{a}->{b}' for a, b in (auto['reverse'] or {}).items()) or 'none'}")
    result(f"{summary['metrics']['reversibilities']} reversibilities from {summary['metrics']['steps']} steps "
         f"({', '.join(f'{k} {v}' for k, v in per.items())})")
    result(f"eps_orig {model.eps_orig:.6g} ({summary['thresholds']['eps_orig']['method']}), "
         f"eps_rev {model.eps_rev:.6g} ({summary['thresholds']['eps_rev']['method']}), distance {model.dist.name}")
    if "per_action" in summary["thresholds"]:  # the per-action predictors: what each action uses
        result("per action (eps_orig / eps_rev): " + ", ".join(
            f"{a} {t['eps_orig']['value']:.6g} / {t['eps_rev']['value']:.6g}" for a, t in summary["thresholds"]["per_action"].items()))
    on = summary["online"]
    result(f"online over the log: {on['predictions']} predictions, {on['predicted_irreversible']} irreversible"
         + (f", success rate {on['success_rate']:.3f}" if on.get("success_rate") is not None else "")
         + (f" (labels: {summary['collision_labels']})" if on.get("success_rate") is not None and summary.get("collision_labels") else ""),
         )
    info(f"wrote {output}", quiet=quiet)


def _learn_contact(logs: list[Path], outs: Outputs, output: Path, *, pairs: Path | None, near: float | None,
                   tol: float | None, given: dict[str, object], tmap: TopicMap | None, workers: int, executor: str,
                   scheduler: str | None, json_out: bool, quiet: bool) -> None:
    """``learn --assessor contact``: the contact assessor from the logs' contact labels, saved (kind ``contact``)."""
    from revtool.core.errors import UsageError
    from revtool.reversibility.contact import learn_contact_logs

    wrong = [flag for flag, value in given.items() if value != REVERSIBILITY_ONLY[flag]]
    if wrong:
        raise UsageError(f"{', '.join(wrong)}: option(s) of the reversibility model, not of --assessor contact")
    for flag, value in (("--near", near), ("--tol", tol)):
        if value is not None and not (value >= 0 and value != float("inf")):
            raise UsageError(f"{flag}: expected a finite number >= 0, got {value}")
    with outs:
        with progress_bar("learning", quiet=quiet) as bar:
            ca, summary = learn_contact_logs(logs, topic_map=tmap, pairs=pairs, near=near, tol=tol or 0.0, on_progress=bar,
                                             workers=workers, executor=executor, scheduler=scheduler)
        ca.save(outs.file(output))
    summary = {"output": str(output), **summary}
    if json_out:
        emit_json(summary)
        return

    def result(line: str) -> None:
        out_console.print(line, markup=False, highlight=False)

    m, on = summary["metrics"], summary["online"]
    auto = summary.get("auto_actions")
    if auto:
        result(f"automatic actions {', '.join(a['name'] for a in auto['actions'] or ())}; reverse pairs "
               f"{', '.join(f'{a}->{b}' for a, b in (auto['reverse'] or {}).items()) or 'none'}")
    result(f"contact assessor from {m['steps']} labelled steps (labels: {summary['labels'].get('description', 'unknown')})")
    result("remembered contacts " + ", ".join(f"{a} {n}" for a, n in m["contacts_remembered"].items())
           + f" (felt {sum(m['contacts_felt'].values())}); near {summary['near']:.6g}, tol {summary['tol']:.6g} {summary['units']}")
    result(f"online over the log: {on['predictions']} predictions, {on['predicted_contact']} contacts predicted"
           + (f", recall {on['recall']:.3f} of {on['contacts']} contacts" if on["recall"] is not None else ", no contact labelled")
           + f", {on['false_alarms']} false alarms")
    info(f"wrote {output}", quiet=quiet)
