"""Hemimetrics on states: d_orig (selecting reversibilities) and d_rev (did the reversal hold).

The one distance module of revtool: the world-model-free model (:mod:`revtool.reversibility`),
its numpy-only runtime (:mod:`revtool.runtime`) and the reverse-pair analysis
(:mod:`revtool.pairs`) all compute d_rev here, so where they use the same distance on the
same states they get the same bits.

The model has four (docs/design.md, 'Reversibility') (:data:`MODEL_DISTANCES`): ``euclidean``, ``sqeuclidean``
(squared Euclidean, the paper's thresholds ε_orig = 11000 / ε_rev = 10000 on ×1000-scaled
readings behave like these), ``manhattan`` and ``scaled`` (Euclidean on per-channel weighted
differences ``w_c·(x_c − y_c)``; weight 0 drops a channel). The pair analysis (docs/design.md, 'Reverse-action pairs';
:data:`PAIR_DISTANCES`) adds ``chebyshev`` (largest channel difference) and reads raw scans:
:func:`paired` reads +inf ("no return", REP 117) as the largest finite reading and leaves NaN
cells out of the sum.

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

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from revtool.core.errors import ModelError

MODEL_DISTANCES = ("euclidean", "sqeuclidean", "manhattan", "scaled")
"""d_orig = d_rev of the reversibility model (``revtool learn --distance``)."""
PAIR_DISTANCES = ("manhattan", "euclidean", "sqeuclidean", "chebyshev")
"""d_rev of the reverse-pair analysis (``revtool identify-pairs --distance``)."""
DISTANCES = ("euclidean", "sqeuclidean", "manhattan", "scaled", "chebyshev")
"""Every distance :class:`Distance` computes."""

_U = np.finfo(np.float64).eps
#: above this many channels the canonical sum runs along rows (see ``_reduce_rows``)
ROW_MAJOR_CHANNELS = 24
#: differences per piece of :meth:`Distance.rowwise` (8 MiB of float64 temporaries)
ROWWISE_ELEMS = 1 << 20


@dataclass(frozen=True, eq=False)
class Distance:
    """A distance by name, with per-channel weights (all ones unless ``scaled``).

    >>> import numpy as np
    >>> memory = np.array([[0.0, 0.0], [3.0, 4.0]])
    >>> Distance("euclidean").to_point(memory, np.array([0.0, 0.0])).tolist()
    [0.0, 5.0]
    >>> Distance("scaled", np.array([1.0, 0.0])).rowwise(memory, np.zeros((2, 2))).tolist()  # weight 0 drops a channel
    [0.0, 3.0]
    """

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
        if self.name in ("manhattan", "chebyshev"):
            np.abs(diff_t, out=diff_t)
        else:
            np.multiply(diff_t, diff_t, out=diff_t)
        if diff_t.shape[0] == 0:
            return np.zeros(diff_t.shape[1])
        acc: np.ndarray = diff_t[0].copy()
        combine = np.maximum if self.name == "chebyshev" else np.add
        for c in range(1, diff_t.shape[0]):
            combine(acc, diff_t[c], out=acc)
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
        if self.name in ("manhattan", "chebyshev"):
            np.abs(diff, out=diff)
        else:
            np.multiply(diff, diff, out=diff)
        if self.name == "chebyshev":
            return diff.max(axis=1) if diff.shape[1] else np.zeros(len(diff))
        acc: np.ndarray = diff.sum(axis=1)
        if self.name in ("euclidean", "scaled"):
            np.sqrt(acc, out=acc)
        return acc

    def of_differences(self, diff: np.ndarray) -> np.ndarray:
        """(P,) distances from (P, D) element-wise differences (overwritten): the canonical sum.

        ``rowwise(a, b)`` is ``of_differences(a - b)``, bit for bit. A sum beyond the float
        range is ``inf`` (no RuntimeWarning).
        """
        with np.errstate(over="ignore", invalid="ignore"):
            if diff.shape[1] > ROW_MAJOR_CHANNELS:
                return self._reduce_rows(np.ascontiguousarray(diff))
            return self._reduce(np.ascontiguousarray(diff.T))

    def to_point(self, memory: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Distances d(memory[j], q) for every row j of ``memory`` (M, D)."""
        q = np.asarray(q, dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore"):
            if memory.shape[1] > ROW_MAJOR_CHANNELS:
                d = self._reduce_rows(np.subtract(memory, q[None, :], order="C"))
            else:
                d = self._reduce(np.subtract(memory.T, q[:, None], order="C"))
        return self._rescued(d, lambda i: memory[i], lambda i: np.broadcast_to(q, (len(i), len(q))))

    def rowwise(self, memory_rows: np.ndarray, query_rows: np.ndarray) -> np.ndarray:
        """Distances d(memory_rows[p], query_rows[p]) for p = 0..P-1 (both (P, D)).

        In pieces of rows (:data:`ROWWISE_ELEMS` differences each): every pair's value
        depends only on its two rows, so the pieces give the values of one pass over all
        pairs without its (P, D) temporary.
        """
        n, dim = memory_rows.shape[0], memory_rows.shape[1]
        step = max(1, ROWWISE_ELEMS // max(dim, 1))
        with np.errstate(over="ignore", invalid="ignore"):
            if n <= step or query_rows.shape[0] != n:
                d = self._rowwise_piece(memory_rows, query_rows)
            else:
                d = np.empty(n)
                for a in range(0, n, step):
                    d[a : a + step] = self._rowwise_piece(memory_rows[a : a + step], query_rows[a : a + step])
        return self._rescued(d, lambda i: memory_rows[i], lambda i: query_rows[i])

    def _rowwise_piece(self, memory_rows: np.ndarray, query_rows: np.ndarray) -> np.ndarray:
        if memory_rows.shape[1] > ROW_MAJOR_CHANNELS:
            return self._reduce_rows(np.subtract(memory_rows, query_rows, order="C"))
        return self._reduce(np.subtract(memory_rows.T, query_rows.T, order="C"))

    def _rescued(self, d: np.ndarray, rows_a: Callable[[np.ndarray], np.ndarray],
                 rows_b: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """``d`` with the pairs whose canonical sum overflowed recomputed without overflow.

        States beyond about 1e150 (only a caller's arrays, never a log's: readings x scale
        stay below 1e45) square to inf; the Euclidean distances of such pairs are computed
        on the rows scaled by a power of two (exact) and scaled back: a representable
        distance is returned as such, a larger one is ``inf``, as the squared ones are. Pairs
        that did not overflow keep their canonical bits; a row holding NaN gives NaN as before.
        """
        bad = ~np.isfinite(d)
        if not bad.any() or self.name not in ("euclidean", "scaled"):
            return d
        idx = np.flatnonzero(bad)
        xa = np.asarray(rows_a(idx), dtype=np.float64)
        xb = np.asarray(rows_b(idx), dtype=np.float64)
        ok = np.isfinite(xa).all(axis=1) & np.isfinite(xb).all(axis=1)
        if not ok.any():
            return d
        xa, xb, idx = xa[ok], xb[ok], idx[ok]
        w = self.weights if self.weights is not None else np.ones(xa.shape[1])
        # 2**e above every |x| * max(w, 1) of the row: after ldexp(x, -e) each weighted
        # difference is below 2 in magnitude (ldexp is exact and never forms 2**-e itself).
        e = (np.frexp(np.maximum(np.abs(xa).max(axis=1), np.abs(xb).max(axis=1)))[1]
             + int(np.frexp(max(float(w.max()), 1.0))[1]))[:, None]
        diff = (np.ldexp(xa, -e) - np.ldexp(xb, -e)) * w[None, :]
        with np.errstate(over="ignore"):
            out = np.ldexp(np.sqrt(np.einsum("ij,ij->i", diff, diff)), e[:, 0])
        d = d.copy()
        d[idx] = out
        return d

    def gathered(self, memory: np.ndarray, memory_t: np.ndarray | None, mem_idx: np.ndarray, queries: np.ndarray,
                 q_idx: np.ndarray) -> np.ndarray:
        """d(memory[mem_idx[p]], queries[q_idx[p]]), the same values as :meth:`to_point`.

        ``memory_t`` is ``memory.T`` made C-contiguous (needed for few channels).
        """
        with np.errstate(over="ignore", invalid="ignore"):
            if memory.shape[1] > ROW_MAJOR_CHANNELS:
                # in cache-sized pieces: fresh multi-100-MB temporaries cost more in page faults
                out = np.empty(len(mem_idx))
                step = max(1, (1 << 17) // memory.shape[1])
                for a in range(0, len(mem_idx), step):
                    diff = memory[mem_idx[a : a + step]]
                    diff -= queries[q_idx[a : a + step]]
                    out[a : a + step] = self._reduce_rows(diff)
            else:
                assert memory_t is not None
                diff_t = memory_t[:, mem_idx]
                diff_t -= np.ascontiguousarray(queries.T)[:, q_idx]
                out = self._reduce(diff_t)
        return self._rescued(out, lambda i: memory[mem_idx[i]], lambda i: queries[q_idx[i]])

    # -- screening support ---------------------------------------------------------------
    @property
    def minkowski_p(self) -> int:
        """The Minkowski p of the transformed space screening works in (1 or 2)."""
        if self.name == "chebyshev":
            raise ModelError("distance: chebyshev is for the pair analysis; the model's screening needs L1 or L2")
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
    """The :class:`Distance` called ``name`` (``weights`` only for ``scaled``).

    >>> import numpy as np
    >>> as_distance("manhattan").rowwise(np.array([[1.0, 2.0]]), np.array([[0.0, 4.0]]))
    array([3.])
    """
    return Distance(name, weights)


# ----------------------------------------------------------------- raw scans (pair analysis)

CHUNK = 4096
"""Rows per block in :func:`paired` (bounds the temporaries on 10^6-step tables)."""


def finite_cap(*arrays: np.ndarray) -> tuple[float, bool]:
    """(largest finite reading of ``arrays``, whether every reading is finite), in row blocks.

    The cap stands in for +inf ("no return within range_max") in :func:`paired`; 0.0 when
    there is no finite reading.

    >>> import numpy as np
    >>> finite_cap(np.array([[1.0, np.inf], [7.0, 2.0]]), np.array([[np.nan, 3.0]]))
    (7.0, False)
    """
    cap = -np.inf
    finite = True
    for arr in arrays:
        for lo in range(0, len(arr), CHUNK):
            block = arr[lo : lo + CHUNK]
            if not block.size:
                continue
            if np.isfinite(block).all():
                cap = max(cap, float(block.max()))
                continue
            finite = False
            fin = block[np.isfinite(block)]
            if fin.size:
                cap = max(cap, float(fin.max()))
    return (cap if np.isfinite(cap) else 0.0), finite


def _capped(block: np.ndarray, cap: float) -> np.ndarray:
    if np.isfinite(block).all():
        return block
    out = np.array(block, dtype=np.float64)
    out[np.isposinf(out)] = cap
    out[np.isneginf(out)] = np.nan
    return out


def _rows(arr: np.ndarray, rows: np.ndarray, buf: np.ndarray) -> np.ndarray:
    """``arr[rows]`` as a view when the rows are consecutive, else gathered into ``buf``."""
    if len(rows) and rows[-1] - rows[0] == len(rows) - 1 and (len(rows) < 2 or (np.diff(rows) == 1).all()):
        return arr[rows[0] : rows[-1] + 1]
    return np.take(arr, rows, axis=0, out=buf[: len(rows)])


def paired(
    dist: Distance,
    a: np.ndarray,
    b: np.ndarray,
    rows_a: np.ndarray,
    rows_b: np.ndarray,
    *,
    cap: float | None = None,
    finite: bool | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> tuple[np.ndarray, int]:
    """``d(a[rows_a[k]], b[rows_b[k]])`` for every k, in row blocks; returns (distances, NaN cells).

    On finite rows this is :meth:`Distance.rowwise` of the gathered rows, bit for bit. +inf
    readings are replaced by ``cap`` (default: the largest finite reading of a and b), -inf
    counts as invalid; invalid (NaN) cells are left out of the sum and counted, and a row of
    only invalid cells gives NaN. ``finite=True`` promises that a and b hold no inf/NaN.

    >>> import numpy as np
    >>> a = np.array([[1.0, np.inf, 2.0], [np.nan, 1.0, 1.0]])
    >>> paired(as_distance("manhattan"), a, np.ones((2, 3)), [0, 1], [0, 1], cap=10.0)
    (array([10.,  0.]), 1)
    """
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    rows_a = np.asarray(rows_a, dtype=np.int64)
    rows_b = np.asarray(rows_b, dtype=np.int64)
    n = len(rows_a)
    out = np.empty(n, dtype=np.float64)
    if cap is None or finite is None:
        fa, fb = np.isfinite(a), np.isfinite(b)
        finite = bool(fa.all() and fb.all())
        if cap is None:
            va, vb = a[fa], b[fb]
            cap = float(max(va.max() if va.size else 0.0, vb.max() if vb.size else 0.0))
    width = a.shape[1]
    buf_a = np.empty((min(n, CHUNK), width))
    buf_b = np.empty((min(n, CHUNK), width))
    diff_buf = np.empty((min(n, CHUNK), width))
    n_nan = 0
    for lo in range(0, n, CHUNK):
        hi = min(n, lo + CHUNK)
        xa = _rows(a, rows_a[lo:hi], buf_a)
        xb = _rows(b, rows_b[lo:hi], buf_b)
        allbad = None
        if finite:
            diff = np.subtract(xa, xb, out=diff_buf[: hi - lo])
        else:
            diff = np.subtract(_capped(xa, cap), _capped(xb, cap), out=diff_buf[: hi - lo])
            bad = np.isnan(diff)
            if bad.any():
                n_nan += int(bad.sum())
                allbad = bad.all(axis=1)
                diff[bad] = 0.0
        d = dist.of_differences(diff)
        if allbad is not None:
            d[allbad] = np.nan
        out[lo:hi] = d
        if on_progress is not None:
            on_progress(hi, n)
    return out, n_nan


__all__ = [
    "DISTANCES",
    "MODEL_DISTANCES",
    "PAIR_DISTANCES",
    "Distance",
    "as_distance",
    "finite_cap",
    "paired",
]
