"""``revtool evaluate`` as one library call: logs and model files in, summary and outputs out.

:class:`EvaluateOptions` holds what the command is asked (its flags, parsed);
:func:`check_options` refuses bad combinations before any work; :func:`evaluate_logs`
reads the logs, merges the parameters (flags over the defaults, or over a pre-loaded
file's), runs :func:`~revtool.evaluation.runner.evaluate` — or, for logs without ground
truth, the predict-only mode — writes the predictions CSV, the plots and the Q table
through the caller's :class:`~revtool.outputs.Outputs`, and returns the ``--json`` summary.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from revtool.errors import EvaluationError, UsageError
from revtool.evaluation import registry
from revtool.evaluation.outputs import THESIS_BANDS, plot_confusion, plot_paths, plot_rates, plot_roc, write_predictions
from revtool.evaluation.registry import MethodContext
from revtool.evaluation.runner import Evaluation, check_same_channels, evaluate, no_ground_truth, run_methods
from revtool.reversibility.params import parse_eps

if TYPE_CHECKING:
    from revtool.logs import TopicMap
    from revtool.outputs import Outputs
    from revtool.qlearning import QParams, QTable
    from revtool.reversibility import ReversibilityModel, ReversibilityParams
    from revtool.steptable import StepTable

BANDS = ("auto", "none", *THESIS_BANDS)
Q_VARIANTS = ("appA", "appB")
Q_REWARDS = ("appA", "appB", "logged")


@dataclass(frozen=True)
class EvaluateOptions:
    """What ``revtool evaluate`` is asked to do (its flags; None = the default or the pre-loaded file's)."""

    logs: tuple[Path, ...]
    model: Path | None = None
    train: tuple[Path, ...] = ()
    qtable: Path | None = None
    pairs: Path | None = None
    methods: tuple[str, ...] | None = None  # None: the registry's default set
    window: int = 100
    tile: str | None = None
    q_variant: str | None = None
    reward: str | None = None
    alpha: float | None = None
    eps_orig: str | None = None
    eps_rev: str | None = None
    distance: str | None = None
    exact: bool = False
    topic_map: TopicMap | None = None
    topic_map_file: Path | None = None  # an input: never overwritten
    workers: int = 0  # 0: one thread per method (up to the CPU count)
    executor: str = "local"
    scheduler: str | None = None
    predictions: Path | None = None
    plots: Path | None = None
    save_qtable: Path | None = None
    bands: str = "auto"
    title: str | None = None

    def output_files(self) -> list[Path | None]:
        """Every file the command may write (declared before any work)."""
        return [self.predictions, self.save_qtable, *(plot_paths(self.plots).values() if self.plots else ())]

    def output_folders(self) -> dict[Path, list[Path]]:
        """The folders files of revtool's naming are written into (``--plots``), and those files:
        ``Outputs(into=...)``, so a foreign file of the same name is never replaced."""
        return {self.plots: list(plot_paths(self.plots).values())} if self.plots else {}

    def input_files(self) -> list[Path | None]:
        """Every file the command reads (never an output)."""
        return [*self.logs, *self.train, self.model, self.qtable, self.pairs, self.topic_map_file]


def parse_tile(text: str) -> float | tuple[float, ...]:
    """``--tile``: one size or one per channel, comma-separated.

    >>> parse_tile("168"), parse_tile("100,168")
    (168.0, (100.0, 168.0))
    """
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise UsageError(f"--tile: expected a number or comma-separated numbers, got {text!r}") from None
    if not vals:
        raise UsageError(f"--tile: expected a number, got {text!r}")
    return vals[0] if len(vals) == 1 else vals


def q_params(prior: QTable | None, path: Path | None, tile: str | None = None, variant: str | None = None,
             reward: str | None = None, alpha: float | None = None) -> QParams:
    """The baseline's parameters: flags over the defaults; a loaded ``--qtable`` brings its own
    tiling, update and reward (a different ``--tile`` is an error: its cells would not match).

    >>> q_params(None, None, tile="42", variant="appA").tile, q_params(None, None).variant
    (42.0, 'appB')
    """
    from revtool.qlearning import QParams

    given: dict[str, Any] = {k: v for k, v in (("tile", None if tile is None else parse_tile(tile)), ("variant", variant),
                                               ("reward", reward), ("alpha", alpha)) if v is not None}
    if prior is None:
        return QParams(**given)
    base = prior.params
    if "tile" in given and QParams(tile=given["tile"]).tile != base.tile:
        raise EvaluationError(f"{path}: --tile {tile} differs from the Q table's tiling ({base.tile}); its cells would not match")
    return replace(base, **{k: v for k, v in given.items() if k != "tile"})


def rev_params(model: ReversibilityModel | None, eps_orig: str | None = None, eps_rev: str | None = None,
               distance: str | None = None, exact: bool = False) -> ReversibilityParams:
    """The reversibility parameters: flags over learn's defaults, or over a loaded ``--model``'s.

    >>> p = rev_params(None, eps_orig="11000", eps_rev="10000", distance="sqeuclidean", exact=True)
    >>> p.eps_orig, p.eps_rev, p.distance, p.exact
    (11000.0, 10000.0, 'sqeuclidean', True)
    """
    from revtool.reversibility import ReversibilityParams

    base = model.params if model is not None else ReversibilityParams()
    over: dict[str, Any] = {k: v for k, v in (("eps_orig", None if eps_orig is None else parse_eps(eps_orig, "--eps-orig")),
                                              ("eps_rev", None if eps_rev is None else parse_eps(eps_rev, "--eps-rev")),
                                              ("distance", distance)) if v is not None}
    if exact:
        over["exact"] = True
    return replace(base, **over) if over else base


def check_options(opts: EvaluateOptions) -> tuple[str, ...]:
    """Refuse what cannot work before anything is read; return the method names.

    >>> check_options(EvaluateOptions(logs=(Path("k.mcap"),), methods=("reversibility", "trivial")))
    ('reversibility', 'trivial')
    """
    names = registry.check_methods(opts.methods or registry.names(default_only=True))
    if opts.model is not None and opts.train:
        raise UsageError("give --model or --train, not both (--train pre-loads the reversibility model from logs)")
    if opts.qtable is not None and opts.train:
        raise UsageError("give --qtable or --train, not both (--train pre-loads the Q table from logs)")
    if opts.bands not in BANDS:
        raise UsageError(f"--bands: choose {', '.join(BANDS)}; got {opts.bands!r}")
    if opts.q_variant not in (None, *Q_VARIANTS):
        raise UsageError(f"--q-variant: choose {' or '.join(Q_VARIANTS)}, got {opts.q_variant!r}")
    if opts.reward not in (None, *Q_REWARDS):
        raise UsageError(f"--reward: choose {', '.join(Q_REWARDS)}, got {opts.reward!r}")
    if opts.save_qtable is not None and "qlearning" not in names:
        raise UsageError("--save-qtable needs the qlearning method")
    if opts.window < 1:
        raise UsageError(f"--window must be >= 1, got {opts.window}")
    if opts.alpha is not None and not 0.0 < opts.alpha <= 1.0:  # NaN fails too; a rate above 1 diverges (appB)
        raise UsageError(f"--alpha: expected a learning rate in (0, 1], got {opts.alpha!r}")
    return names


def provenance(paths: Sequence[Path]) -> list[dict[str, str]]:
    """``[{"path", "sha256"}]`` of the files a saved Q table was learned from.

    >>> import tempfile
    >>> f = Path(tempfile.mkdtemp()) / "x.mcap"; _ = f.write_bytes(b"")
    >>> provenance([f])[0]["sha256"][:12]
    'e3b0c44298fc'
    """
    from revtool.modelfile import sha256_file

    return [{"path": str(p), "sha256": sha256_file(p)} for p in paths]


def tile_warning(table: StepTable, result: Evaluation) -> str | None:
    """A tile larger than the readings' span in every channel starves the baseline (one cell per action).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> t = khepera_like(300, seed=1)
    >>> tile_warning(t, evaluate(t, methods=["qlearning"]))[:40]
    'the readings span less than one Q-learni'
    """
    if "qlearning" not in result.runs or result.q_table is None:
        return None
    x = table.state_before[np.isfinite(table.state_before).all(axis=1)]
    if not len(x):
        return None
    tiles_per_channel = (x.max(axis=0) - x.min(axis=0)) / result.q_table.params.tile_sizes(table.n_channels)
    if np.all(tiles_per_channel < 1.0):
        return (f"the readings span less than one Q-learning tile in every channel (span/tile max {tiles_per_channel.max():.2f}); "
                f"Q-learning sees only {result.runs['qlearning'].info.get('cells', '?')} cells — try a smaller --tile")
    return None


def same_log_warnings(train: StepTable, test: StepTable) -> list[str]:
    """A warning for each ``--train`` log that is a test log (the same content: size and SHA-256,
    whatever its name): the methods would be scored on the steps they were pre-loaded with."""
    out: list[str] = []
    for t in train.sources:
        for s in test.sources:
            if t.size is not None and s.size is not None and t.size != s.size:
                continue  # only logs of equal size can be the same: only those are hashed
            if t.sha256 and t.sha256 == s.sha256:
                out.append(f"--train {t.path} is the test log {s.path} (SHA-256 {t.sha256[:12]}...): the methods are "
                           "scored on steps they were pre-loaded with, so the rates overstate how they predict new data")
    return out


def _source(logs: Sequence[Path]) -> str:
    return str(logs[0]) if len(logs) == 1 else f"{logs[0]} (+{len(logs) - 1} more)"


def _title(table: StepTable, source: str) -> str:
    return f"Collision prediction — {table.meta.get('scenario') or Path(source).name}"


def evaluate_logs(opts: EvaluateOptions, outs: Outputs, *, on_progress: Callable[[int, int], None] | None = None,
                  ) -> tuple[dict[str, Any], list[str]]:
    """Everything ``revtool evaluate`` does: ``(its --json summary, notes for the terminal)``.

    Outputs are written through ``outs`` (declared with :meth:`EvaluateOptions.output_files`),
    together at the end. A log without ground truth (a real bag) runs the predict-only mode:
    with ``--model`` and ``--predictions``, the methods that need no labels write their
    predictions and nothing is scored.

    >>> import tempfile
    >>> from revtool.outputs import Outputs
    >>> from sim_logger.run import run
    >>> d = Path(tempfile.mkdtemp()); _ = run("khepera-triangle-v1", "pairs", 150, 1, d / "k.mcap")
    >>> opts = EvaluateOptions(logs=(d / "k.mcap",), methods=("trivial",), predictions=d / "p.csv")
    >>> summary, notes = evaluate_logs(opts, Outputs("evaluate", files=opts.output_files(), inputs=opts.input_files()))
    >>> summary["methods"]["trivial"]["balanced_accuracy"], (d / "p.csv").exists()
    (0.5, True)
    """
    from revtool.logs import TopicMap, read_steps
    from revtool.qlearning import QTable, check_tiling

    names = check_options(opts)
    prior_q = QTable.load(opts.qtable) if opts.qtable is not None else None
    qp = q_params(prior_q, opts.qtable, opts.tile, opts.q_variant, opts.reward, opts.alpha)
    rev_model = None
    if opts.model is not None:
        from revtool.reversibility import ReversibilityModel

        rev_model = ReversibilityModel.load(opts.model)
    rp = rev_params(rev_model, opts.eps_orig, opts.eps_rev, opts.distance, opts.exact)
    # States are scaled once, by the reading layer: without --scale, the logs are read in the
    # units of the pre-loaded files (a model's or Q table's states are metres x its scale).
    tmap = opts.topic_map if opts.topic_map is not None else TopicMap()
    prior_scales = {float(p.scale) for p in (rev_model, prior_q) if p is not None}
    if len(prior_scales) > 1:
        raise UsageError(f"--model and --qtable hold states in different units (metres x {sorted(prior_scales)})")
    if tmap.scale is None and prior_scales:
        tmap = tmap.merged(scale=prior_scales.pop())
    elif prior_scales and tmap.scale not in prior_scales:
        raise UsageError(f"--scale {tmap.scale:g}: the pre-loaded file holds states in metres x {prior_scales.pop():g}; "
                         "give that scale, or none to read the logs in it")
    read_opts: dict[str, Any] = {"workers": max(opts.workers, 1), "executor": opts.executor, "scheduler": opts.scheduler}
    table = read_steps(opts.logs, tmap, on_progress=on_progress, **read_opts)
    source = _source(opts.logs)
    reverse_ids = None
    if opts.pairs is not None:
        from revtool.reversibility.learn import reverse_ids_from_pairs

        reverse_ids = reverse_ids_from_pairs(table, opts.pairs)
    priors = {k: v for k, v in (("reversibility", rev_model), ("qtable", prior_q)) if v is not None}
    context = MethodContext(rev_params=rp, q_params=qp, priors=priors, reverse_ids=reverse_ids)
    if not table.has_ground_truth:
        return _predict_only(table, names, context, opts, source, outs)

    if "qlearning" in names:
        check_tiling(qp, table)  # up front: a tile too small for the readings is bad input
    notes = [f"{len(opts.logs)} log(s): {len(table)} steps, {table.n_channels} channels"]
    same: list[str] = []
    if opts.train:
        train_table = read_steps(opts.train, tmap, on_progress=on_progress, **read_opts)
        check_same_channels(train_table, table)
        same = same_log_warnings(train_table, table)
        context = replace(context, train=train_table)  # each method fits its own prior from it
        notes.append(f"pre-loaded with {len(train_table)} steps of {len(opts.train)} --train log(s)")
    result = evaluate(table, methods=names, context=context, window=opts.window, source=source,
                      workers=opts.workers or min(len(names), os.cpu_count() or 1), on_progress=on_progress)
    summary = result.summary()
    warnings = same + [w for w in (tile_warning(table, result),) if w] + list(summary.pop("warnings", []))
    summary.update(collision_labels=table.meta.get("collision_labels"), logs=[str(p) for p in opts.logs],
                   train=[str(p) for p in opts.train], model=str(opts.model) if opts.model is not None else None)
    if warnings:
        summary["warnings"] = warnings
    with outs:  # the predictions, plots and Q table appear together, or none does
        if opts.predictions is not None:
            write_predictions(outs.file(opts.predictions), table, result.runs, scored=True)
            summary["predictions"] = str(opts.predictions)
        if opts.plots is not None:
            files = plot_paths(opts.plots)
            preloaded = bool(opts.train) or opts.model is not None or opts.qtable is not None
            auto = "preloaded" if preloaded else "simulated"
            which = auto if opts.bands == "auto" else (None if opts.bands == "none" else opts.bands)
            title = opts.title or _title(table, source)
            plot_rates(result, outs.file(files["rates"]), title=title, bands=which)
            plot_confusion(result, outs.file(files["confusion"]))
            plot_roc(result, outs.file(files["roc"]), title=title)
            summary["plots"] = {k: str(v) for k, v in files.items()}
        if opts.save_qtable is not None and result.q_table is not None:
            result.q_table.save(outs.file(opts.save_qtable), provenance=provenance([*opts.train, *opts.logs]))
            summary["qtable"] = str(opts.save_qtable)
    return summary, notes


def _predict_only(table: StepTable, names: tuple[str, ...], context: MethodContext, opts: EvaluateOptions, source: str,
                  outs: Outputs) -> tuple[dict[str, Any], list[str]]:
    """Logs without ground truth (real bags): predictions of the methods that need none, no scores."""
    if opts.model is None or opts.predictions is None:
        raise no_ground_truth(table, source)
    usable = [n for n in names if not registry.get(n).needs_ground_truth]
    if not usable:
        free = [n for n in registry.names() if not registry.get(n).needs_ground_truth]
        raise EvaluationError(f"{source}: no ground truth, and {', '.join(names)} need it; choose from {', '.join(free)}")
    runs, failed = run_methods(usable, table, context)
    if not runs:
        raise EvaluationError("; ".join(f"{name}: {msg}" for name, msg in failed.items()))
    with outs:
        write_predictions(outs.file(opts.predictions), table, runs, scored=False)
    methods: dict[str, Any] = {n: {"predicted_collision": int(np.count_nonzero(r.prediction == 1)),
                                   "predicted_free": int(np.count_nonzero(r.prediction == 0)),
                                   "no_prediction": int(np.count_nonzero(r.prediction == -1))} for n, r in runs.items()}
    methods.update({n: {"error": msg} for n, msg in failed.items()})
    summary = {"steps": len(table), "scored": False, "predictions": str(opts.predictions), "methods": methods}
    notes = [f"{source}: no ground truth — wrote predictions only ({len(table)} steps) to {opts.predictions}"]
    return summary, notes


__all__ = ["EvaluateOptions", "check_options", "evaluate_logs", "parse_tile", "provenance", "q_params", "rev_params",
           "tile_warning"]
