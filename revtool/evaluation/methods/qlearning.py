"""``qlearning``: the baseline of :mod:`revtool.evaluation.qlearning` (γ = 0, tiles; App. A/B).

It learns from the collision flag (its reward), so it uses labels. Prediction ``sign(Q)``
(Q = 0: none); value ``q`` (Q before the step), score ``−Q`` (NaN where no prediction).
Pre-loaded: a Q table file (``priors["qtable"]``) or one fitted here from ``context.train``.
Its final table is the ``qtable`` artefact (``--save-qtable``).

Its options (declared here, shown by ``revtool evaluate --help``): ``--tile`` (a size, one
per channel ``"100,168,..."``, or ``auto``: chosen on the ``--train`` logs by
cross-validation, :func:`revtool.evaluation.qlearning.choose_tile`), ``--q-variant``, ``--reward``,
``--alpha``. Given options override ``context.q_params`` (library callers), which
overrides a loaded Q table's parameters, which override the thesis' defaults; a loaded Q
table's tiling cannot change (its cells would not match).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from revtool.core.errors import EvaluationError, ModelError, UsageError
from revtool.core.steptable import StepTable
from revtool.evaluation.registry import Method, MethodContext, MethodOption, MethodOutput, register
from revtool.files.modelkinds import Q_REWARDS, Q_VARIANTS

AUTO = "auto"


def parse_tile(text: str) -> float | tuple[float, ...] | str:
    """``--tile``: ``auto``, one size or one per channel, comma-separated.

    >>> parse_tile("168"), parse_tile("100,168"), parse_tile("auto")
    (168.0, (100.0, 168.0), 'auto')
    """
    if text.strip().lower() == AUTO:
        return AUTO
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise UsageError(f"--tile: expected a number, comma-separated numbers or auto, got {text!r}") from None
    if not vals:
        raise UsageError(f"--tile: expected a number, got {text!r}")
    return vals[0] if len(vals) == 1 else vals


def _check_alpha(alpha: Any) -> None:
    if not 0.0 < float(alpha) <= 1.0:  # NaN fails too; a rate above 1 diverges (appB)
        raise UsageError(f"--alpha: expected a learning rate in (0, 1], got {alpha!r}")


OPTIONS = (
    MethodOption("tile", parse_tile, 168.0, "Tile size on the log's readings (×scale), one per channel "
                 "'100,168,...', or auto: chosen on the --train logs by 3-fold cross-validation (balanced accuracy; "
                 "the thesis' 168 and the readings' median span / 1, 2, 4, ..., 32); 168 is the thesis' tile, on mm.",
                 metavar="SIZE|auto"),
    MethodOption("q_variant", str, "appB", "Q update: appB  Q <- Q + a(r - Q), a=0.01;  appA  Q <- a r + Q, "
                 "a=0.1.", choices=Q_VARIANTS),
    MethodOption("reward", str, "appB", "Reward: appB (completed motion / unfinished part), appA "
                 "((|w1|+|w2|)/100 or -5), logged.", choices=Q_REWARDS),
    MethodOption("alpha", float, None, "Learning rate in (0, 1] (default: 0.01 appB, 0.1 appA).",
                 check=_check_alpha, metavar="RATE"),
)
FIELDS = {"tile": "tile", "q_variant": "variant", "reward": "reward", "alpha": "alpha"}  # option -> QParams field


def q_params(context: MethodContext) -> Any:
    """The baseline's parameters with ``tile`` left as given (``auto`` stays ``auto``, resolved by :func:`run`).

    >>> q_params(MethodContext(options={"tile": 42.0, "q_variant": "appA"})).tile
    42.0
    """
    from revtool.evaluation.qlearning import QParams

    prior = context.priors.get("qtable")
    base = context.q_params or (prior.params if prior is not None else QParams())
    given = {FIELDS[k]: context.options[k] for k in FIELDS if context.given(k)}
    tile = given.pop("tile", None)
    if prior is not None and tile is not None:
        if tile == AUTO or QParams(tile=tile).tile != prior.params.tile:
            raise EvaluationError(f"--tile {tile if tile == AUTO else _fmt(tile)} differs from the loaded Q table's "
                                  f"tiling ({prior.params.tile}); its cells would not match")
        tile = None
    params = replace(base, **given)
    return params if tile is None else _Auto(params) if tile == AUTO else replace(params, tile=tile)


class _Auto:
    """``--tile auto``: the other parameters, the tile still to choose."""

    def __init__(self, params: Any) -> None:
        self.params = params


def _fmt(tile: Any) -> str:
    return ",".join(f"{t:g}" for t in tile) if isinstance(tile, tuple) else f"{tile:g}"


def prepare(table: StepTable, context: MethodContext) -> None:
    """Before any work: the parameters merge, ``auto`` has training logs, the tile fits the readings."""
    from revtool.evaluation.qlearning import check_tiling

    params = q_params(context)
    if isinstance(params, _Auto):
        if context.train is None:
            raise UsageError("--tile auto chooses the tile on the --train logs (cross-validation, never on the scored "
                             "log): give --train, or a tile size")
        return
    check_tiling(params, table)  # up front: a tile too small for the readings is bad input


def tile_warning(table: StepTable, params: Any, cells: int) -> str | None:
    """A tile larger than the readings' span in every channel starves the baseline (one cell per action).

    >>> from revtool.evaluation.qlearning import QParams
    >>> from revtool.reversibility.synthetic import khepera_like
    >>> tile_warning(khepera_like(300, seed=1), QParams(), 4)[:40]
    'the readings span less than one Q-learni'
    """
    x = table.state_before[np.isfinite(table.state_before).all(axis=1)]
    if not len(x):
        return None
    tiles_per_channel = (x.max(axis=0) - x.min(axis=0)) / params.tile_sizes(table.n_channels)
    if np.all(tiles_per_channel < 1.0):
        return (f"the readings span less than one Q-learning tile in every channel (span/tile max {tiles_per_channel.max():.2f}); "
                f"Q-learning sees only {cells} cells — try a smaller --tile (or --tile auto with --train)")
    return None


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    from revtool.evaluation.qlearning import check_compatible, choose_tile, fit_qtable, online_qlearning

    params = q_params(context)
    info: dict[str, Any] = {}
    notes: list[str] = []
    if isinstance(params, _Auto):
        if context.train is None:
            raise ModelError("--tile auto needs --train logs (the tile is chosen on them, never on the scored log)")
        tile, report = choose_tile(context.train, params.params)
        params = replace(params.params, tile=tile)
        info["tile_auto"] = report
        notes.append(f"qlearning: --tile auto chose tile {tile:g} (balanced accuracy {report['chosen_score']:.3f} over "
                     f"{report['folds']} folds of the --train logs; grid {', '.join(f'{t:g}' for t in report['grid'])})")
    prior = context.priors.get("qtable")
    if context.train is not None:  # App. B test 3: pre-loaded with the training logs' Q table
        prior = fit_qtable(context.train, params)
    elif prior is not None:
        check_compatible(prior, table, "pre-loaded Q table")
    res = online_qlearning(table, params, prior=prior, on_progress=context.on_progress)
    info = {**res.table.params.to_dict(), "cells": len(res.table), "preloaded_cells": len(prior) if prior is not None else 0,
            **info}
    q = np.asarray(res.q_before, np.float64)
    score = np.where(res.prediction == -1, np.nan, -q)
    warning = tile_warning(table, res.table.params, len(res.table))
    return MethodOutput(res.prediction, q, "q", score, info, {"qtable": res.table}, notes=tuple(notes),
                        warnings=(warning,) if warning else ())


METHOD = register(Method("qlearning", "Q-learning", "tab:red", uses_labels=True, run=run, info_path=("qlearning",),
                         options=OPTIONS, prepare=prepare, artefacts=("qtable",)))
