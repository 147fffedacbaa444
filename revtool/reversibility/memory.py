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
from typing import Any

import numpy as np

from revtool.core.distances import ROWWISE_ELEMS, Distance
from revtool.core.errors import ModelError
from revtool.core.steptable import StepTable

#: rows (k, k+1) -> usable from row k + AVAILABLE_LAG (see the module docstring).
AVAILABLE_LAG = 3


class Reversibilities:
    """Arrays of M reversibilities, in memory order.

    ``s_init`` (M, D), ``s_interim`` (M, D), ``s_final`` (M, D), ``a_fwd`` (M,) int64 action
    ids, ``a_rev`` (M,) int64, ``step`` (M,) int64 row of the forward step in its table
    (-1: unknown/prior), ``available_from`` (M,) int64.

    Extracted from a step table (:meth:`of_rows`, what :func:`extract` gives), ``s_interim``
    and ``s_final`` are not copies held beside the table: they are the table's rows
    ``after[k]`` and ``after[k + 1]``, gathered when read (each read a fresh (M, D) array),
    so a model learned from a table holds one copy of the states (``s_init``, which every
    assessment reads) instead of three. :meth:`reversal_distances` gathers them in pieces.
    """

    __slots__ = ("_after", "_k", "_s_final", "_s_interim", "a_fwd", "a_rev", "available_from", "s_init", "step")

    def __init__(self, s_init: np.ndarray, s_interim: np.ndarray, s_final: np.ndarray, a_fwd: np.ndarray,
                 a_rev: np.ndarray, step: np.ndarray, available_from: np.ndarray) -> None:
        self.s_init = s_init
        self._s_interim: np.ndarray | None = s_interim
        self._s_final: np.ndarray | None = s_final
        self._after: np.ndarray | None = None
        self._k: np.ndarray | None = None
        self.a_fwd = a_fwd
        self.a_rev = a_rev
        self.step = step
        self.available_from = available_from

    @classmethod
    def of_rows(cls, s_init: np.ndarray, after: np.ndarray, k: np.ndarray, a_fwd: np.ndarray, a_rev: np.ndarray,
                step: np.ndarray, available_from: np.ndarray) -> Reversibilities:
        """Reversibilities whose ``s_interim``/``s_final`` are rows ``k``/``k + 1`` of ``after`` (read lazily)."""
        out = cls(s_init, s_init[:0], s_init[:0], a_fwd, a_rev, step, available_from)
        out._s_interim = out._s_final = None
        out._after, out._k = after, np.asarray(k, dtype=np.int64)
        return out

    @property
    def s_interim(self) -> np.ndarray:
        if self._s_interim is not None:
            return self._s_interim
        assert self._after is not None and self._k is not None
        rows: np.ndarray = self._after[self._k]
        return rows

    @property
    def s_final(self) -> np.ndarray:
        if self._s_final is not None:
            return self._s_final
        assert self._after is not None and self._k is not None
        rows: np.ndarray = self._after[self._k + 1]
        return rows

    def s_final_rows(self, a: int, b: int) -> np.ndarray:
        """``s_final[a:b]`` without gathering the rest."""
        if self._s_final is not None:
            return self._s_final[a:b]
        assert self._after is not None and self._k is not None
        rows: np.ndarray = self._after[self._k[a:b] + 1]
        return rows

    def reversal_distances(self, dist: Distance) -> np.ndarray:
        """(M,) d_rev = ``dist.rowwise(s_final, s_init)``, the same values, gathered and
        computed in pieces of rows (no (M, D) temporary)."""
        m = len(self)
        if m == 0:
            return np.zeros(0)
        step = max(1, ROWWISE_ELEMS // max(self.n_channels, 1))
        if m <= step:
            return dist.rowwise(self.s_final, self.s_init)
        out = np.empty(m)
        for a in range(0, m, step):
            out[a : a + step] = dist.rowwise(self.s_final_rows(a, a + step), self.s_init[a : a + step])
        return out

    def __reduce__(self) -> tuple[Any, ...]:
        # sent to another process: as plain arrays (not with the whole table the lazy rows come from)
        return (Reversibilities, (self.s_init, self.s_interim, self.s_final, self.a_fwd, self.a_rev, self.step,
                                  self.available_from))

    def __len__(self) -> int:
        return int(self.a_fwd.shape[0])

    @property
    def n_channels(self) -> int:
        return int(self.s_init.shape[1])

    def counts(self, n_actions: int) -> np.ndarray:
        return np.bincount(self.a_fwd, minlength=n_actions)[:n_actions] if len(self) else np.zeros(n_actions, np.int64)

    def select(self, idx: np.ndarray) -> Reversibilities:
        if self._after is not None and self._k is not None:
            return Reversibilities.of_rows(self.s_init[idx], self._after, self._k[idx], self.a_fwd[idx], self.a_rev[idx],
                                           self.step[idx], self.available_from[idx])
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
    return Reversibilities.of_rows(  # s_interim, s_final: rows k, k + 1 of ``after``, read when needed
        s_init=before[k],
        after=after,
        k=k,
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
