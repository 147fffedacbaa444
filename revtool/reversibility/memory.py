"""Reversibilities extracted from a step table (Fig. 4.3, steps 7–8; docs/design.md, 'Reversibility').

A reversibility is ``(s_init, a_fwd, s_interim, a_rev, s_final)``. In step-table rows
(row k: ``s_k = state_before[k]``, action ``a_k``, ``s_{k+1} = state_after[k]``): rows k
and k+1 form one when both are in the same episode and ``a_{k+1}`` is the reverse of
``a_k``; then ``s_init = state_before[k]``, ``s_interim = state_after[k]``,
``s_final = state_after[k+1]``.

Online semantics (exactly Fig. 4.3): at iteration i the prediction for ``(s_i, a_i)`` is
made (steps 1–5) *before* the reversibility ``(s_{i-2}, a_{i-2}, s_{i-1}, a_{i-1}, s_i)``
is added (steps 7–8). That reversibility completes at the end of its reverse step (row
i−1) and is first used for the prediction at row i+1. So the reversibility formed by
rows (k, k+1) has ``available_from = k + 3``: the prediction at row t uses exactly the
reversibilities with ``available_from <= t``. Reversibilities of a pre-loaded (prior)
model have ``available_from = 0``. Memory order (prior first, then by k) breaks distance
ties when ranking.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from revtool.core.errors import ModelError
from revtool.core.steptable import StepTable

#: rows (k, k+1) -> usable from row k + AVAILABLE_LAG (see the module docstring).
AVAILABLE_LAG = 3


@dataclass(frozen=True, eq=False)
class Reversibilities:
    """Arrays of M reversibilities, in memory order."""

    s_init: np.ndarray  # (M, D)
    s_interim: np.ndarray  # (M, D)
    s_final: np.ndarray  # (M, D)
    a_fwd: np.ndarray  # (M,) int64 action ids
    a_rev: np.ndarray  # (M,) int64
    step: np.ndarray  # (M,) int64 row of the forward step in its table (-1: unknown/prior)
    available_from: np.ndarray  # (M,) int64

    def __len__(self) -> int:
        return int(self.a_fwd.shape[0])

    @property
    def n_channels(self) -> int:
        return int(self.s_init.shape[1])

    def counts(self, n_actions: int) -> np.ndarray:
        return np.bincount(self.a_fwd, minlength=n_actions)[:n_actions] if len(self) else np.zeros(n_actions, np.int64)

    def select(self, idx: np.ndarray) -> Reversibilities:
        return Reversibilities(
            self.s_init[idx], self.s_interim[idx], self.s_final[idx], self.a_fwd[idx], self.a_rev[idx],
            self.step[idx], self.available_from[idx],
        )


def empty(n_channels: int) -> Reversibilities:
    z = np.zeros((0, n_channels))
    i = np.zeros(0, dtype=np.int64)
    return Reversibilities(z, z.copy(), z.copy(), i, i.copy(), i.copy(), i.copy())


def reversal_mask(action_id: np.ndarray, episode: np.ndarray, reverse_ids: np.ndarray) -> np.ndarray:
    """(N,) bool: row k starts a reversibility (rows k, k+1 are an action and its reverse)."""
    a = np.asarray(action_id, dtype=np.int64)
    n = len(a)
    out = np.zeros(n, dtype=bool)
    if n < 2:
        return out
    rev = np.asarray(reverse_ids, dtype=np.int64)
    a0, a1 = a[:-1], a[1:]
    ok = (a0 >= 0) & (a0 < len(rev)) & (a1 >= 0)
    expected = np.full(n - 1, -2, dtype=np.int64)
    expected[ok] = rev[a0[ok]]
    out[:-1] = ok & (expected == a1) & (np.asarray(episode)[:-1] == np.asarray(episode)[1:])
    return out


@dataclass(frozen=True, eq=False)
class AssessmentMemory:
    """What assessment reads of the reversibilities: (M, D) s_init, (M,) a_fwd, d_rev, available_from.

    The naive reference (:mod:`.naive`) and the fast pass (:mod:`.fast`) select and rank from it.
    """

    s_init: np.ndarray
    a_fwd: np.ndarray
    d_rev: np.ndarray
    available_from: np.ndarray

    def __len__(self) -> int:
        return int(self.a_fwd.shape[0])


def extract(table: StepTable, reverse_ids: np.ndarray, states: tuple[np.ndarray, np.ndarray] | None = None) -> Reversibilities:
    """All reversibilities of ``table`` (``states`` = rescaled (before, after) if given).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> rev = extract(table, table.action_set.reverse_ids())
    >>> len(rev), rev.s_init.shape, rev.available_from[:3].tolist()
    (144, (144, 8), [3, 6, 9])
    """
    before, after = states if states is not None else (table.state_before, table.state_after)
    k = np.flatnonzero(reversal_mask(table.action_id, table.episode, reverse_ids))
    return Reversibilities(
        s_init=before[k],
        s_interim=after[k],
        s_final=after[k + 1],
        a_fwd=table.action_id[k].astype(np.int64),
        a_rev=table.action_id[k + 1].astype(np.int64),
        step=k.astype(np.int64),
        available_from=(k + AVAILABLE_LAG).astype(np.int64),
    )


def concat(first: Reversibilities, second: Reversibilities) -> Reversibilities:
    if first.n_channels != second.n_channels:
        raise ModelError(f"prior model has {first.n_channels} state channels, the log has {second.n_channels}")
    return Reversibilities(*(np.concatenate([getattr(first, f), getattr(second, f)]) for f in (
        "s_init", "s_interim", "s_final", "a_fwd", "a_rev", "step", "available_from")))


__all__ = ["AVAILABLE_LAG", "AssessmentMemory", "Reversibilities", "concat", "empty", "extract", "reversal_mask"]
