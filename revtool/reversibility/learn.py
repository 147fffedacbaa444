"""``learn_model``: read logs, apply a reverse-pair table, fit and assess online (revtool learn)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.errors import ModelError, PairsError
from revtool.core.steptable import ActionSet, StepTable
from revtool.files import reverse_pairs
from revtool.reversibility.model import ReversibilityModel
from revtool.reversibility.online import online_assess
from revtool.reversibility.params import ReversibilityParams


def reverse_ids_from_pairs(table: StepTable, path: Path | str) -> np.ndarray:
    """Reverse ids of the log's action set from a pairs file (discrete mapping or continuous rule)."""
    rp = reverse_pairs.read(path)
    aset = table.action_set
    if aset is None:
        raise PairsError(f"{path}: the log has no discrete action set to apply reverse pairs to")
    names = aset.names
    if rp.kind == "discrete":
        rp.check_actions(names, str(path))
        out = np.full(len(names), -1, dtype=np.int64)
        for a, b in rp.reverse.items():
            out[names.index(a)] = names.index(b)
        return out
    vecs = aset.vectors()
    out = np.full(len(names), -1, dtype=np.int64)
    for i in range(len(names)):
        hits = np.flatnonzero(rp.is_reverse(np.repeat(vecs[i : i + 1], len(names), axis=0), vecs))
        if len(hits):
            out[i] = int(hits[np.argmin(np.abs(vecs[hits] + vecs[i]).sum(axis=1))])
    if np.all(out < 0):
        raise PairsError(f"{path}: the continuous rule pairs none of the actions {', '.join(names)}")
    return out


def online_summary(table: StepTable, pred: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {"predictions": int((pred >= 0).sum()), "predicted_irreversible": int((pred == 1).sum())}
    if table.has_ground_truth:
        out["success_rate"] = float(np.mean((pred >= 0) & ((pred == 1) == table.collision)))
    else:
        out["success_rate"] = None
    return out


def _check_learnable(table: StepTable) -> None:
    """A log without an action set or without one reversal fails in terms of its data."""
    from revtool.logs.verdict import verdict
    from revtool.reversibility.prepare import source_name

    v = verdict(table)
    if table.action_set is None or v["total"] == 0:
        raise ModelError(f"{source_name(table)}: cannot learn: {v['line'].removeprefix('too few to learn: ')}")


def learn_model(logs: Sequence[Path | str], params: ReversibilityParams, *, topic_map: Any = None,
                pairs: Path | str | None = None, on_progress: Callable[[int, int], None] | None = None,
                workers: int = 1, executor: str = "local", scheduler: str | None = None,
                scratch: Path | None = None) -> tuple[ReversibilityModel, dict[str, Any]]:
    """Read ``logs`` (one step table; ``workers``/``executor``/``scheduler``/``scratch`` as in
    :func:`revtool.logs.read_steps`: ``scratch`` keeps the states memory-mapped there), fit
    the model, run it online over the log.

    >>> import tempfile, pathlib, sim_logger
    >>> from revtool.reversibility.params import ReversibilityParams
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "k.mcap"
    >>> _ = sim_logger.run("khepera-triangle-v1", "pairs", 60, 1, log)
    >>> model, summary = learn_model([log], ReversibilityParams())
    >>> summary["metrics"]["reversibilities"], summary["online"]["predictions"]
    (28, 45)
    """
    from revtool.pairs.auto_actions import read_with_actions

    table = read_with_actions(list(logs), topic_map, on_progress=on_progress, workers=workers, executor=executor,
                              scheduler=scheduler, scratch=scratch)
    if pairs is None:
        _check_learnable(table)
    rev_ids = None
    if pairs is not None:
        rev_ids = reverse_ids_from_pairs(table, pairs)  # raises unless the log has an action set
        assert table.action_set is not None
        names = table.action_set.names
        table = replace(table, action_set=ActionSet(table.action_set.actions, {
            names[i]: names[j] for i, j in enumerate(rev_ids) if j >= 0}))
    model = ReversibilityModel.fit(table, params, reverse_ids=rev_ids)
    # the online pass over the reversibilities fit() prepared (extracted once)
    res = online_assess(table, params, reverse_ids=rev_ids, on_progress=on_progress, resolved=model.resolved,
                        prepared=model.prepared)
    summary = model.summary()
    summary["online"] = online_summary(table, res.prediction)
    summary["sources"] = [{"path": s.path, "sha256": s.sha256, "format": s.format} for s in table.sources]
    if "auto_actions" in table.meta:  # a robot bag: say where the actions and pairs came from
        summary["auto_actions"] = {k: table.meta["auto_actions"].get(k) for k in ("method", "actions", "reverse", "unpaired")}
    summary["collision_labels"] = table.meta.get("collision_labels")
    return model, summary


__all__ = ["learn_model", "online_summary", "reverse_ids_from_pairs"]
