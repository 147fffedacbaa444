"""Hemimetrics on states: d_orig (selecting reversibilities) and d_rev (did the reversal hold).

SPEC §5 lists four: ``euclidean``, ``sqeuclidean`` (squared Euclidean, the paper's
thresholds ε_orig = 11000 / ε_rev = 10000 on ×1000-scaled readings behave like these),
``manhattan`` and ``scaled`` (Euclidean on per-channel weighted differences
``w_c·(x_c − y_c)``; weight 0 drops a channel).

Every distance that decides a prediction is computed by :meth:`Distance.to_point`,
:meth:`Distance.rowwise` or :meth:`Distance.gathered` — *the canonical formula*:
element-wise differences (memory row − query), then a sum accumulated channel by channel
in channel order (up to 24 channels), or numpy's contiguous row-wise pairwise sum (more
channels; it too depends only on the row — a test checks). Each pair's value depends only
on the two rows, never on how many other pairs are computed with it, so the naive
reference and the fast batched pass get bit-identical distances (and hence identical
orderings and ties).
Fast screening (k-d trees, BLAS Gram blocks) is only used to *find* candidates; its
rounding is covered by :meth:`Distance.screen_tolerance`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from revtool.errors import ModelError

DISTANCES = ("euclidean", "sqeuclidean", "manhattan", "scaled")

_U = np.finfo(np.float64).eps
#: above this many channels the canonical sum runs along rows (see ``_reduce_rows``)
ROW_MAJOR_CHANNELS = 24


@dataclass(frozen=True, eq=False)
class Distance:
    """A distance by name, with per-channel weights (all ones unless ``scaled``)."""

    name: str
    weights: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.name not in DISTANCES:
            raise ModelError(f"distance: unknown distance {self.name!r} (choose from {', '.join(DISTANCES)})")
        if self.weights is not None:
            w = np.asarray(self.weights, dtype=np.float64).reshape(-1)
            if not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ModelError("distance: channel weights must be finite and >= 0")
            w = w.copy()
            w.setflags(write=False)
            object.__setattr__(self, "weights", w)

    # -- canonical formula -------------------------------------------------------------
    def _reduce(self, diff_t: np.ndarray) -> np.ndarray:
        """``diff_t`` (D, P) C-ordered differences -> (P,) distances, channel-ordered sum."""
        if self.weights is not None:
            diff_t *= self.weights[:, None]
        if self.name == "manhattan":
            np.abs(diff_t, out=diff_t)
        else:
            np.multiply(diff_t, diff_t, out=diff_t)
        if diff_t.shape[0] == 0:
            return np.zeros(diff_t.shape[1])
        acc = diff_t[0].copy()
        for c in range(1, diff_t.shape[0]):
            acc += diff_t[c]
        if self.name in ("euclidean", "scaled"):
            np.sqrt(acc, out=acc)
        return acc

    def _reduce_rows(self, diff: np.ndarray) -> np.ndarray:
        """``diff`` (P, D) C-ordered differences -> (P,) distances, row-wise pairwise sum.

        Used for many channels (D > ROW_MAJOR_CHANNELS), where gathering (D, P) columns
        costs more than the sum; numpy's contiguous row reduction depends only on the row.
        """
        if self.weights is not None:
            diff *= self.weights[None, :]
        if self.name == "manhattan":
            np.abs(diff, out=diff)
        else:
            np.multiply(diff, diff, out=diff)
        acc = diff.sum(axis=1)
        if self.name in ("euclidean", "scaled"):
            np.sqrt(acc, out=acc)
        return acc

    def to_point(self, memory: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Distances d(memory[j], q) for every row j of ``memory`` (M, D)."""
        q = np.asarray(q, dtype=np.float64)
        if memory.shape[1] > ROW_MAJOR_CHANNELS:
            return self._reduce_rows(np.subtract(memory, q[None, :], order="C"))
        return self._reduce(np.subtract(memory.T, q[:, None], order="C"))

    def rowwise(self, memory_rows: np.ndarray, query_rows: np.ndarray) -> np.ndarray:
        """Distances d(memory_rows[p], query_rows[p]) for p = 0..P-1 (both (P, D))."""
        if memory_rows.shape[1] > ROW_MAJOR_CHANNELS:
            return self._reduce_rows(np.subtract(memory_rows, query_rows, order="C"))
        return self._reduce(np.subtract(memory_rows.T, query_rows.T, order="C"))

    def gathered(self, memory: np.ndarray, memory_t: np.ndarray | None, mem_idx: np.ndarray, queries: np.ndarray,
                 q_idx: np.ndarray) -> np.ndarray:
        """d(memory[mem_idx[p]], queries[q_idx[p]]), the same values as :meth:`to_point`.

        ``memory_t`` is ``memory.T`` made C-contiguous (needed for few channels).
        """
        if memory.shape[1] > ROW_MAJOR_CHANNELS:
            # in cache-sized pieces: fresh multi-100-MB temporaries cost more in page faults
            out = np.empty(len(mem_idx))
            step = max(1, (1 << 17) // memory.shape[1])
            for a in range(0, len(mem_idx), step):
                diff = memory[mem_idx[a : a + step]]
                diff -= queries[q_idx[a : a + step]]
                out[a : a + step] = self._reduce_rows(diff)
            return out
        assert memory_t is not None
        diff_t = memory_t[:, mem_idx]
        diff_t -= np.ascontiguousarray(queries.T)[:, q_idx]
        return self._reduce(diff_t)

    # -- screening support ---------------------------------------------------------------
    @property
    def minkowski_p(self) -> int:
        """The Minkowski p of the transformed space screening works in (1 or 2)."""
        return 1 if self.name == "manhattan" else 2

    def transform(self, x: np.ndarray) -> np.ndarray:
        """Coordinates in which the distance is a plain L1/L2 norm (times the weights)."""
        x = np.asarray(x, dtype=np.float64)
        return x * self.weights if self.weights is not None else x

    def from_norm(self, r: np.ndarray | float) -> np.ndarray:
        """Distance value from the L_p norm of the transformed difference (monotone)."""
        r = np.asarray(r, dtype=np.float64)
        return r * r if self.name == "sqeuclidean" else r

    def screen_tolerance(self, n_channels: int, coord_max: float) -> tuple[float, float]:
        """(relative, absolute) bound on |screening norm − exact norm| in norm units.

        Covers rounding of the transformed coordinates (≤ u·|x_c·w_c| per coordinate),
        of the screening sum and of the canonical sum, with a factor-8 safety margin.
        """
        rel = 8.0 * (n_channels + 2) * _U
        abs_ = 8.0 * n_channels * _U * max(float(coord_max), 1e-300)
        return rel, abs_


def as_distance(name: str, weights: np.ndarray | None = None) -> Distance:
    return Distance(name, weights)


__all__ = ["DISTANCES", "Distance", "as_distance"]
