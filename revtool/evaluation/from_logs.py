"""``revtool evaluate`` as one library call: logs and model files in, summary and outputs out.

:class:`EvaluateOptions` holds what the command is asked (its flags, parsed);
:func:`check_options` refuses bad combinations before any work; :func:`evaluate_logs`
reads the logs, merges the parameters (flags over the defaults, or over a pre-loaded
file's), runs :func:`~revtool.evaluation.runner.evaluate` — or, for logs without ground
truth, the predict-only mode — writes the predictions CSV, the plots and the Q table
through the caller's :class:`~revtool.core.outputs.Outputs`, and returns the ``--json`` summary.

Nothing here names a method: the methods' own settings (the Q-learning tile, update,
reward, rate; per-action-thresholds' one-mode rule, ...) are the options they declare
(:class:`~revtool.evaluation.registry.MethodOption`), given in ``EvaluateOptions.options``
and passed on in ``MethodContext.options``; their checks (``Method.prepare``), artefacts
(``--save-qtable``: a method whose ``artefacts`` hold ``"qtable"``), notes and warnings
(``MethodOutput.notes`` / ``warnings``) go through the registry's contract.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from revtool.core.epsilon import parse_eps
from revtool.core.errors import EvaluationError, UsageError
from revtool.evaluation import registry
from revtool.evaluation.outputs import THESIS_BANDS, plot_confusion, plot_paths, plot_rates, plot_roc, write_predictions
from revtool.evaluation.registry import MethodContext
from revtool.evaluation.runner import check_same_channels, evaluate, no_ground_truth, run_methods

if TYPE_CHECKING:
    from revtool.core.outputs import Outputs
    from revtool.core.steptable import StepTable
    from revtool.logs import TopicMap
    from revtool.reversibility import ReversibilityModel, ReversibilityParams

BANDS = ("auto", "none", *THESIS_BANDS)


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
    options: Mapping[str, Any] = field(default_factory=dict)  # method options by name (registry.options()); None: not given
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
    scratch: Path | None = None  # read the logs' states memory-mapped there (read_steps(scratch=...), --memory-map)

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
    if opts.save_qtable is not None and not any("qtable" in registry.get(n).artefacts for n in names):
        makers = [n for n in registry.names() if "qtable" in registry.get(n).artefacts]
        raise UsageError(f"--save-qtable needs a method that leaves a Q table ({', '.join(makers)})")
    if opts.window < 1:
        raise UsageError(f"--window must be >= 1, got {opts.window}")
    registry.parse_options(opts.options)  # every given method option parses and passes its check
    return names


def provenance(paths: Sequence[Path]) -> list[dict[str, str]]:
    """``[{"path", "sha256"}]`` of the files a saved Q table was learned from.

    >>> import tempfile
    >>> f = Path(tempfile.mkdtemp()) / "x.mcap"; _ = f.write_bytes(b"")
    >>> provenance([f])[0]["sha256"][:12]
    'e3b0c44298fc'
    """
    from revtool.files.modelfile import sha256_file

    return [{"path": str(p), "sha256": sha256_file(p)} for p in paths]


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
    >>> from revtool.core.outputs import Outputs
    >>> from sim_logger.run import run
    >>> d = Path(tempfile.mkdtemp()); _ = run("khepera-triangle-v1", "pairs", 150, 1, d / "k.mcap")
    >>> opts = EvaluateOptions(logs=(d / "k.mcap",), methods=("trivial",), predictions=d / "p.csv")
    >>> summary, notes = evaluate_logs(opts, Outputs("evaluate", files=opts.output_files(), inputs=opts.input_files()))
    >>> summary["methods"]["trivial"]["balanced_accuracy"], (d / "p.csv").exists()
    (0.5, True)
    """
    from revtool.evaluation.qlearning import QTable
    from revtool.logs import TopicMap
    from revtool.pairs.auto_actions import read_with_actions

    names = check_options(opts)
    method_options = registry.parse_options(opts.options)
    prior_q = QTable.load(opts.qtable) if opts.qtable is not None else None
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
    read_opts: dict[str, Any] = {"workers": max(opts.workers, 1), "executor": opts.executor, "scheduler": opts.scheduler,
                                 "scratch": opts.scratch}
    table = read_with_actions(opts.logs, tmap, on_progress=on_progress, **read_opts)
    source = _source(opts.logs)
    reverse_ids = None
    if opts.pairs is not None:
        from revtool.reversibility.learn import reverse_ids_from_pairs

        reverse_ids = reverse_ids_from_pairs(table, opts.pairs)
    priors = {k: v for k, v in (("reversibility", rev_model), ("qtable", prior_q)) if v is not None}
    context = MethodContext(rev_params=rp, priors=priors, reverse_ids=reverse_ids, options=method_options)
    if not table.has_ground_truth:
        return _predict_only(table, names, context, opts, source, outs)

    notes = [f"{len(opts.logs)} log(s): {len(table)} steps, {table.n_channels} channels"]
    same: list[str] = []
    if opts.train:
        train_table = read_with_actions(opts.train, tmap, on_progress=on_progress, **read_opts)
        check_same_channels(train_table, table)
        same = same_log_warnings(train_table, table)
        context = replace(context, train=train_table)  # each method fits its own prior from it
        notes.append(f"pre-loaded with {len(train_table)} steps of {len(opts.train)} --train log(s)")
    _prepare(names, table, context)
    result = evaluate(table, methods=names, context=context, window=opts.window, source=source,
                      workers=opts.workers or min(len(names), os.cpu_count() or 1), on_progress=on_progress)
    summary = result.summary()
    notes += [n for r in result.runs.values() for n in r.notes]
    warnings = same + [w for r in result.runs.values() for w in r.warnings] + list(summary.pop("warnings", []))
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
        q_table = result.artefact("qtable")
        if opts.save_qtable is not None and q_table is not None:
            q_table.save(outs.file(opts.save_qtable), provenance=provenance([*opts.train, *opts.logs]))
            summary["qtable"] = str(opts.save_qtable)
    return summary, notes


def _prepare(names: Sequence[str], table: StepTable, context: MethodContext) -> None:
    """Each method's own checks before any work (``Method.prepare``: bad options or inputs)."""
    for name in names:
        check = registry.get(name).prepare
        if check is not None:
            check(table, context)


def _predict_only(table: StepTable, names: tuple[str, ...], context: MethodContext, opts: EvaluateOptions, source: str,
                  outs: Outputs) -> tuple[dict[str, Any], list[str]]:
    """Logs without ground truth (real bags): predictions of the methods that need none, no scores."""
    if opts.model is None or opts.predictions is None:
        raise no_ground_truth(table, source)
    usable = [n for n in names if not registry.get(n).needs_ground_truth]
    if not usable:
        free = [n for n in registry.names() if not registry.get(n).needs_ground_truth]
        raise EvaluationError(f"{source}: no ground truth, and {', '.join(names)} need it; choose from {', '.join(free)}")
    _prepare(usable, table, context)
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


__all__ = ["EvaluateOptions", "check_options", "evaluate_logs", "provenance", "rev_params"]
