"""`revtool evaluate`: collision-prediction quality of the registered methods on logs (parse -> one library call -> render).

The methods' own options (``--tile``, ``--q-variant``, ``--reward``, ``--alpha`` of Q-learning,
``--unimodal``, ``--channel-weights``, ...) are not listed here: each method declares them
(:class:`revtool.evaluation.MethodOption`) and :func:`with_method_options` adds them to the
command, so a new method's options appear in ``evaluate --help`` without an edit here.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any, Literal

import typer

from revtool import evaluation as ev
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
    OneOf,
    QuietOpt,
    RosDistroOpt,
    ScaleOpt,
    SchedulerOpt,
    TopicMapOpt,
    emit_json,
    info,
    out_console,
    progress_bar,
    topic_map_from_options,
    workers_option,
)
from revtool.core.outputs import Outputs

Band = Literal["auto", "none", "simulated", "preloaded"]  # revtool.evaluation.from_logs.BANDS

TrainOpt = Annotated[list[Path] | None, typer.Option("--train", help="Pre-load both methods with these logs' experience, score on LOG (repeatable; App. B test 3).", show_default=False)]
ModelOpt = Annotated[Path | None, typer.Option("--model", "-m", help="Pre-load the reversibility model from this file (`revtool learn`); with --predictions it also predicts on logs without ground truth.", show_default=False)]
QTableOpt = Annotated[Path | None, typer.Option("--qtable", help="Pre-load the Q table from this file (`--save-qtable`).", show_default=False)]
PredictionsOpt = Annotated[Path | None, typer.Option("--predictions", help="Write one CSV row per step: action, ground truth, each method's prediction, value (and whether v_rev is exact) and correctness.", show_default=False)]
PlotsOpt = Annotated[Path | None, typer.Option("--plots", help="Write success_rate.png (like Figs. 4.4/4.5), confusion.png and roc_pr.png (ROC and precision-recall curves) into this folder.", show_default=False)]
SaveQOpt = Annotated[Path | None, typer.Option("--save-qtable", help="Save the final Q table (with its tiling) for `revtool export` or a later --qtable.", show_default=False)]
WindowOpt = Annotated[int, typer.Option("--window", min=1, help="Success rate per window of this many predictions.")]
MethodsOpt = Annotated[list[str] | None, typer.Option("--methods", parser=OneOf(ev.names, extra=("all", "default"), lists=True), help=f"Methods to run, comma-separated or repeated: {', '.join(ev.names())}, or all (default: {'all' if ev.names(default_only=True) == ev.names() else ', '.join(ev.names(default_only=True))}).", show_default=False)]
EpsOrigOpt = Annotated[str | None, typer.Option("--eps-orig", help="ε_orig: a number (the thesis: 11000) or 'auto' (default: learn's default).", show_default=False)]
EpsRevOpt = Annotated[str | None, typer.Option("--eps-rev", help="ε_rev: a number (the thesis: 10000) or 'auto' (default: learn's default).", show_default=False)]
DistanceOpt = Annotated[ModelDistance | None, typer.Option("--distance", help="Hemimetric for d_orig and d_rev (as in `revtool learn`).", show_default=False)]
PairsOpt = Annotated[Path | None, typer.Option("--pairs", help="Reverse-pair table (from identify-pairs); default: the log's own pairs.", show_default=False)]
BandsOpt = Annotated[Band, typer.Option("--bands", help="Thesis bands on the plot: auto (pre-loaded with --train/--model), simulated, preloaded, none.")]
WorkersOpt = Annotated[int, workers_option("one log file each, read first; then the methods run in N threads of this process (0: one thread per method, up to the CPU count, and the logs read one after another)", min_value=0)]
TitleOpt = Annotated[str | None, typer.Option("--title", help="Plot title.", show_default=False)]
ExactOpt = Annotated[bool, typer.Option("--exact", help="Exact v_rev values in --predictions (slower); otherwise a v_rev may lie within a certified bound (column <method>_v_rev_exact = 0), the decisions are exact anyway.")]


METHOD_PANEL = "Method options (declared by the methods)"


def method_option_parameters() -> list[inspect.Parameter]:
    """One keyword parameter ``opt_NAME`` per declared method option (:func:`revtool.evaluation.registry.options`):
    the flag ``--NAME``, the method's help, its choices, its default and the methods declaring it in ``--help``."""
    out = []
    for name, (opt, owners) in ev.registry.options().items():
        default = "" if opt.default is None else f" Default: {opt.default:g}." if isinstance(opt.default, float) else \
            f" Default: {opt.default}."
        help_text = f"{opt.help}{default} (Option of {', '.join(owners)}.)"
        # a fixed choice is a Literal (typer: a usage error listing the values, and [a|b] in --help)
        kind: Any = Literal[opt.choices] if opt.choices else opt.type if opt.type in (int, float) else str
        info = typer.Option(opt.flag, help=help_text, show_default=False, metavar=opt.metavar, rich_help_panel=METHOD_PANEL)
        out.append(inspect.Parameter(f"opt_{name}", inspect.Parameter.KEYWORD_ONLY, default=None,
                                     annotation=Annotated[kind | None, info]))
    return out


def with_method_options(func: Callable[..., None]) -> Callable[..., None]:
    """``func``'s signature with the method options in place of its ``**method_options`` (typer reads the signature).

    The annotations are evaluated here (``eval_str``): the module's are strings (``from __future__ import
    annotations``), and typer before 0.29.5 reads a ``__signature__``'s annotations as they stand."""
    sig = inspect.signature(func, eval_str=True)
    params = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
    func.__signature__ = sig.replace(parameters=[*params, *method_option_parameters()])  # type: ignore[attr-defined]
    return func


@with_method_options
def command(
    logs: LogsArg,
    model: ModelOpt = None,
    train: TrainOpt = None,
    qtable: QTableOpt = None,
    predictions: PredictionsOpt = None,
    plots: PlotsOpt = None,
    save_qtable: SaveQOpt = None,
    window: WindowOpt = 100,
    methods: MethodsOpt = None,
    eps_orig: EpsOrigOpt = None,
    eps_rev: EpsRevOpt = None,
    distance: DistanceOpt = None,
    exact: ExactOpt = False,
    scale: ScaleOpt = None,
    pairs: PairsOpt = None,
    bands: BandsOpt = "auto",
    title: TitleOpt = None,
    workers: WorkersOpt = 0,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    memory_map: MemoryMapOpt = False,
    topic_map: TopicMapOpt = None,
    scan_topic: Annotated[str | None, typer.Option("--state-topic", "--scan-topic", help="Topic holding the state: a LaserScan or a PointCloud2 (--scan-topic: its older name).", show_default=False)] = None,
    odom_topic: OdomTopicOpt = None,
    cmd_vel_topic: CmdVelTopicOpt = None,
    channels: ChannelsOpt = None,
    ros_distro: RosDistroOpt = "humble",
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
    **method_options: Any,
) -> None:
    """Score collision predictions of the reversibility model and Q-learning on logs.

    One online pass (thesis §4.1.1, App. B §3.6): at every step each method
    predicts first, then learns from the step. A prediction is right when it
    matches the simulator's collision flag; "no prediction" counts as wrong.
    Reported per window of --window steps: success rate, the step each method
    first reaches 70 %, a confusion matrix and per-action rates; per method
    also recall, precision, specificity, balanced accuracy and MCC (no
    prediction counted as "no collision"), AUROC, average precision and recall
    at 10 % false alarms from its score, with a warning for every method that
    does not beat the trivial reference on balanced accuracy. The
    reversibility methods never see the collision flag; Q-learning uses it as
    its reward. Methods: see --methods and docs/evaluate.md. The recommended
    assessor is per-action-robust (docs/evaluate.md "Recommended assessor"):
    --methods per-action-thresholds --unimodal robust here, deployed with
    revtool learn --predictor per-action-robust. Each method's own options
    are listed under "Method options". A method that
    cannot learn from the log is reported with its error; the others run.

    Examples:

      revtool evaluate runs/k.mcap --plots figs/ --json

      revtool evaluate runs/k.mcap --tile 42 --predictions pred.csv

      revtool evaluate runs/s.mcap --eps-orig 11000 --eps-rev 10000 --distance sqeuclidean

      revtool evaluate runs/noisy.mcap --train runs/clean.mcap

      revtool evaluate runs/k.mcap --train runs/k-train.mcap --tile auto

      revtool evaluate bag_dir --topic-map t.toml --model k.rmodel --predictions p.csv

      revtool evaluate runs/k-s*.mcap -j 2

      revtool evaluate fleet/*.mcap --memory-map --plots figs/
    """
    opts = ev.EvaluateOptions(
        logs=tuple(logs), model=model, train=tuple(train or ()), qtable=qtable, pairs=pairs, methods=tuple(methods or ()) or None,
        window=window, options={k.removeprefix("opt_"): v for k, v in method_options.items()}, eps_orig=eps_orig, eps_rev=eps_rev,
        distance=distance, exact=exact, topic_map_file=topic_map, workers=workers, executor=executor, scheduler=scheduler,
        predictions=predictions, plots=plots, save_qtable=save_qtable, bands=bands, title=title)
    ev.check_options(opts)
    outs = Outputs("evaluate", files=opts.output_files(), into=opts.output_folders(), inputs=opts.input_files(), force=force)
    tmap = topic_map_from_options(topic_map, scan_topic, odom_topic, cmd_vel_topic, channels, ros_distro, scale)
    from revtool.logs.footprint import out_of_core

    with out_of_core([*opts.logs, *opts.train], tmap, memory_map=memory_map, near=_scratch_near(opts),
                     workers=max(workers, 1), executor=executor) as scratch, progress_bar("evaluating", quiet=quiet) as bar:
        summary, notes = ev.evaluate_logs(replace(opts, topic_map=tmap, scratch=scratch), outs, on_progress=bar)
    if json_out:
        emit_json(summary)
        return
    for note in notes:
        info(note, quiet=quiet)
    if summary.get("scored", True):
        _render(summary, quiet=quiet)
    for name, m in summary["methods"].items():
        if "error" in m:
            info(f"[yellow]{name} failed:[/] {m['error']}", quiet=quiet)
    for key in ("predictions", "qtable"):
        if summary.get(key):
            info(f"wrote {summary[key]}", quiet=quiet)
    for p in (summary.get("plots") or {}).values():
        info(f"wrote {p}", quiet=quiet)
    for warning in summary.get("warnings", []):
        info(f"[yellow]warning:[/] {warning}", quiet=quiet)


def _scratch_near(opts: ev.EvaluateOptions) -> Path:
    """Where --memory-map's scratch folder goes: in the --plots folder, else beside --predictions
    or --save-qtable, else in the working directory."""
    if opts.plots is not None:
        return opts.plots
    return next((p.parent for p in (opts.predictions, opts.save_qtable) if p is not None), Path.cwd())


def _pct(x: float | None, digits: int = 0) -> str:
    return "—" if x is None else f"{x * 100:.{digits}f} %"


def _num(x: float | None) -> str:
    return "—" if x is None else f"{x:.2f}"


def _render(summary: dict[str, Any], *, quiet: bool) -> None:
    """Success rates, safety metrics and per-action rates as rich tables on stdout."""
    from rich.table import Table

    ran = {name: m for name, m in summary["methods"].items() if "error" not in m}
    t = Table(title=f"{summary['steps']} steps, {summary['collisions']} collisions, window {summary['window']}",
              caption=f"collision labels: {summary['collision_labels']}" if summary.get("collision_labels") else None)
    for col in ("method", "final window", "mean", "≥70 % at", "no pred."):
        t.add_column(col, justify="left" if col == "method" else "right", no_wrap=True)
    for name, m in summary["methods"].items():
        if "error" in m:
            t.add_row(name, "failed", "—", "—", "—")
            continue
        t.add_row(name, _pct(m["final_window_rate"]), _pct(m["mean_rate"], 1),
                  "never" if m["first_step_at_70"] is None else str(m["first_step_at_70"]), str(m["no_prediction"]))
    out_console.print(t)
    s = Table(title="collision prediction (no prediction counts as 'no collision')",
              caption="BA balanced accuracy, AP average precision, R@10% recall at 10 % false alarms; * uses the collision labels")
    for col in ("method", "recall", "prec.", "spec.", "BA", "MCC", "AUROC", "AP", "R@10%"):
        s.add_column(col, justify="left" if col == "method" else "right", no_wrap=col != "method")
    for name, m in ran.items():
        s.add_row(name + (" *" if m["uses_labels"] else ""), *(_num(m[k]) for k in (
            "recall", "precision", "specificity", "balanced_accuracy", "mcc", "auroc", "average_precision", "recall_at_fpr")))
    out_console.print(s)
    first = next(iter(ran.values()), None)
    if first and first["per_action"]:
        pa = Table(title="success rate per action (all steps)")
        for col in ("action", "steps", "coll.", *ran):
            pa.add_column(col, justify="left" if col == "action" else "right", no_wrap=True)
        for a, row in first["per_action"].items():
            pa.add_row(a, str(row["steps"]), str(row["collisions"]), *(_pct(m["per_action"][a]["rate"], 1) for m in ran.values()))
        out_console.print(pa)
