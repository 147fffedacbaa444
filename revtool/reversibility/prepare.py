"""From a step table to the arrays assessment runs on: checks, rescaling, reversibilities."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from revtool.core.errors import ModelError
from revtool.core.steptable import ActionSet, StepTable
from revtool.reversibility.memory import Reversibilities, extract
from revtool.reversibility.params import Resolved, ReversibilityParams, resolve


def source_name(table: StepTable) -> str:
    if len(table.sources) == 1:
        return table.sources[0].path
    if table.sources:
        return f"{table.sources[0].path} (+{len(table.sources) - 1} more)"
    return "step table"


CHECK_ELEMS = 1 << 22
"""Readings per piece of :func:`check_states` (a 4 MiB mask, not one of the table's size)."""


def check_states(table: StepTable, states: np.ndarray, which: str) -> None:
    step = max(1, CHECK_ELEMS // max(states.shape[1], 1))
    first: tuple[int, int] | None = None
    n_bad = 0
    for a in range(0, len(states), step):
        bad = ~np.isfinite(states[a : a + step])
        if bad.any():
            n_bad += int(bad.any(axis=1).sum())
            if first is None:
                row, col = (int(x) for x in np.argwhere(bad)[0])
                first = (a + row, col)
    if first is not None:
        row, col = first
        raise ModelError(
            f"{source_name(table)}: {n_bad} step(s) have NaN/inf states "
            f"(first: step {row}, {which}, channel {table.channels[col]!r}); clean or drop them first"
        )


@dataclass(frozen=True, eq=False)
class Prepared:
    table: StepTable
    before: np.ndarray
    after: np.ndarray
    action_set: ActionSet
    reverse_ids: np.ndarray
    scale: float  # effective scale of the states (readings = metres x scale when known)
    rev: Reversibilities


def prepare(table: StepTable, params: ReversibilityParams, reverse_ids: np.ndarray | None = None,
            *, require_reversal: bool = True) -> Prepared:
    name = source_name(table)
    if len(table) == 0:
        raise ModelError(f"{name}: the log has no steps")
    if table.action_set is None or not table.action_set.actions:
        raise ModelError(f"{name}: the log has no discrete action set (real bags: snap steps to an action set in the topic map)")
    aset = table.action_set
    if reverse_ids is None:
        reverse_ids = aset.reverse_ids()
    reverse_ids = np.asarray(reverse_ids, dtype=np.int64).reshape(-1)
    if len(reverse_ids) != len(aset.actions):
        raise ModelError(f"reverse_ids: {len(reverse_ids)} entries for {len(aset.actions)} actions")
    if np.any(reverse_ids >= len(aset.actions)) or np.any(reverse_ids < -1):
        raise ModelError(f"reverse_ids: entries must be action ids in 0..{len(aset.actions) - 1} or -1")
    if np.all(reverse_ids < 0):
        raise ModelError(f"{name}: no reverse pairs known for actions {', '.join(aset.names)} (give --pairs FILE)")
    # States are scaled once, by the reading layer (revtool.logs: --scale / the run info).
    scale = float(table.scale)
    before, after = table.state_before, table.state_after
    check_states(table, before, "state before")
    check_states(table, after, "state after")
    rev = extract(table, reverse_ids, (before, after))
    if require_reversal and len(rev) == 0:
        pairs = ", ".join(f"{aset.names[i]}->{aset.names[j]}" for i, j in enumerate(reverse_ids) if j >= 0)
        raise ModelError(f"{name}: no reversal in the log: no step is followed by its reverse in the same episode (pairs: {pairs})")
    return Prepared(table, before, after, aset, reverse_ids, scale, rev)


def resolve_prepared(prep: Prepared, params: ReversibilityParams, rev: Reversibilities | None = None,
                     source: str | None = None) -> Resolved:
    """:func:`resolve` on ``rev`` (default: the prepared log's), its errors naming the log
    (or ``source``) and its reversibilities per action."""
    rev = prep.rev if rev is None else rev
    try:
        return resolve(params, rev)
    except ModelError as err:
        names = prep.action_set.names
        per = ", ".join(f"{n} {int(c)}" for n, c in zip(names, rev.counts(len(names)), strict=True))
        raise ModelError(f"{source or source_name(prep.table)}: {err} (reversibilities per action: {per})") from err


def check_prior_scale(prior_scale: float, scale: float) -> None:
    """A pre-loaded model's states must be in the log's units: states are scaled once, by
    the reading layer (read the log with the model's scale: ``--scale``)."""
    if float(prior_scale) != float(scale):
        raise ModelError(f"the pre-loaded model's states are metres x {prior_scale:g}, the log's metres x {scale:g}: "
                         f"read the log with --scale {prior_scale:g}")


__all__ = ["CHECK_ELEMS", "Prepared", "check_prior_scale", "check_states", "prepare", "resolve_prepared", "source_name"]
