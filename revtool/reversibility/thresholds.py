"""Automatic thresholds ε_rev and ε_orig from the log alone (docs/design.md, 'Reversibility', thresholds "auto").

ε_rev — two-mode split of the reversal distances. Over all reversibilities the values
``d_rev(s_init, s_final)`` form two populations: reversals that held (sensor noise and
small slips, near 0) and reversals that failed (a collision: the forward motion stalled,
the reverse motion was executed, the robot ends elsewhere; large). The modes differ by
orders of magnitude, so the split is made on ``log10(d_rev)``: Otsu's method (the cut
maximising the between-class variance, 256 bins) on the positive values, zeros counting
into the low class. ``ε_rev = 10**cut``. The report also gives Otsu's separability
η = σ²_between / σ²_total (near 1: two clean modes, near 0: one mode) and the fraction
of reversibilities above ε_rev. With fewer than two distinct positive values there is no
second mode: ε_rev = max(d_rev) (nothing in the log failed).

ε_orig — neighbour distances. A prediction needs a reversibility whose initial state is
"near"; how near the nearest one usually is depends on the log (sensor count, scale,
room). For up to 1000 reversibilities sampled with a fixed seed, take ``d_orig`` from its
initial state to the nearest *earlier* reversibility of the same forward action (what
the online pass would have found); ε_orig = the 95th percentile of those distances, so
that about 95 % of the queries like them find support while far-away states get no
prediction.

These use the whole log (hindsight), as the thesis' manual thresholds did ("using
statistical information of the data from a particular test run", App. B §5). A model
given as ``prior`` brings its own thresholds instead.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from revtool.core.distances import Distance
from revtool.core.errors import ModelError
from revtool.reversibility.memory import Reversibilities

EPS_ORIG_QUANTILE = 0.95
EPS_ORIG_SAMPLE = 1000
OTSU_BINS = 256


def otsu(values: np.ndarray, bins: int = OTSU_BINS) -> tuple[float, float]:
    """Otsu's cut of ``values`` and its separability η in [0, 1]."""
    x = np.asarray(values, dtype=np.float64)
    lo, hi = float(x.min()), float(x.max())
    if hi <= lo:
        return hi, 0.0
    hist, edges = np.histogram(x, bins=bins, range=(lo, hi))
    p = hist / hist.sum()
    centers = 0.5 * (edges[:-1] + edges[1:])
    w0 = np.cumsum(p)
    m0 = np.cumsum(p * centers)
    mt = m0[-1]
    w1 = 1.0 - w0
    with np.errstate(divide="ignore", invalid="ignore"):
        between = (mt * w0 - m0) ** 2 / (w0 * w1)
    between[~np.isfinite(between)] = -1.0
    k = int(np.argmax(between[:-1]))
    total = float(np.sum(p * (centers - mt) ** 2))
    eta = float(between[k] / total) if total > 0 else 0.0
    return float(edges[k + 1]), min(max(eta, 0.0), 1.0)


def auto_eps_rev(d_rev: np.ndarray) -> tuple[float, dict[str, Any]]:
    """``(ε_rev, how it was chosen)`` from the reversal distances alone (the module docstring).

    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> d_rev = np.concatenate([rng.normal(1, 0.2, 100), rng.normal(10, 1, 30)])  # undone vs failed reversals
    >>> eps, how = auto_eps_rev(d_rev)
    >>> round(eps, 2), how["method"]
    (1.41, 'otsu on log10(d_rev)')
    """
    d = np.asarray(d_rev, dtype=np.float64)
    if len(d) == 0:
        raise ModelError("cannot choose eps_rev automatically: no reversibilities")
    pos = d[d > 0]
    if len(np.unique(pos)) < 2:
        eps = float(d.max())
        return eps, {"method": "max (single mode: fewer than two distinct positive d_rev)", "separability": 0.0,
                     "fraction_above": 0.0}
    logs = np.log10(pos)
    # Zeros join the low class: place them one decade below the smallest positive value.
    logs = np.concatenate([logs, np.full(len(d) - len(pos), logs.min() - 1.0)])
    cut, eta = otsu(logs)
    eps = float(10.0**cut)
    return eps, {"method": "otsu on log10(d_rev)", "separability": round(eta, 4),
                 "fraction_above": float(np.mean(d > eps))}


GRAM_CHUNK_ELEMS = 1 << 20
"""Gram elements per piece in :func:`_gram_min` (pieces are at least 8192 columns wide: 16 MiB for 256 rows)."""
GRAM_CHUNK_MIN_ROWS = 64
GRAM_CHUNK_MIN_COLS = 8192


def gram_pieces(n_rows: int, n_cols: int) -> list[tuple[int, int]]:
    """Column ranges ``[a, b)`` in which :func:`_gram_min` computes a Gram block of
    ``n_rows`` × ``n_cols``: one range for a block of fewer than 64 rows (already small)
    or of few columns; else pieces of at least 8192 columns, a multiple of 1024 (the last
    one absorbs a short remainder), about :data:`GRAM_CHUNK_ELEMS` elements each.

    The pieces' products are the full product's columns bit for bit (BLAS computes each
    element of a block of this many rows the same way, whatever the columns beside it:
    checked by tests/test_reversibility_memory.py); tiny blocks (few rows, or a piece with
    few columns) may take other BLAS paths, so they are never split.

    >>> gram_pieces(256, 100_000)[:2], gram_pieces(10, 100_000)
    ([(0, 8192), (8192, 16384)], [(0, 100000)])
    """
    width = max(GRAM_CHUNK_MIN_COLS, GRAM_CHUNK_ELEMS // max(n_rows, 1) // 1024 * 1024)
    if n_rows < GRAM_CHUNK_MIN_ROWS or n_cols < 2 * width:
        return [(0, n_cols)]
    edges = [*range(0, n_cols, width), n_cols]
    if edges[-1] - edges[-2] < width // 2:
        del edges[-2]
    return list(itertools.pairwise(edges))


def _gram_min(xs: np.ndarray, sq: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """Per sample row ``pb[i]``: min over the earlier rows j < pb[i] of the Gram form
    ``sq[j] + sq[pb[i]] - 2 xs[pb[i]]·xs[j]`` (inf where there is none), computed in column
    pieces (:func:`gram_pieces`) instead of one (len(pb), pb[-1]) block: the same values."""
    n = int(pb[-1])
    rows = xs[pb]
    sq_rows = sq[pb][:, None]
    best = np.full(len(pb), np.inf)
    for a, b in gram_pieces(len(pb), n):
        g = sq[None, a:b] + sq_rows
        prod = rows @ xs[a:b].T
        prod *= 2.0  # exact: (sq_j + sq_i) - 2 x_i·x_j as in one block
        g -= prod
        del prod
        g[np.arange(a, b)[None, :] >= pb[:, None]] = np.inf
        np.minimum(best, g.min(axis=1), out=best)
    return best


def nearest_earlier(rev: Reversibilities, dist: Distance, sample: int = EPS_ORIG_SAMPLE, seed: int = 0) -> np.ndarray:
    """d_orig from sampled reversibilities to their nearest earlier one of the same action."""
    rng = np.random.default_rng(seed)
    out: list[float] = []
    for a in np.unique(rev.a_fwd):
        idx = np.flatnonzero(rev.a_fwd == a)
        if len(idx) < 2:
            continue
        n_take = min(len(idx) - 1, max(1, round(sample * len(idx) / len(rev))))
        pos = np.sort(rng.choice(np.arange(1, len(idx)), size=n_take, replace=False))
        with np.errstate(over="ignore", invalid="ignore"):  # states beyond ~1e150 (a caller's arrays): see below
            xs = dist.transform(rev.s_init[idx])
            if dist.minkowski_p == 2:  # Gram blocks of 256 samples against their prefix (BLAS-3)
                sq = np.einsum("ij,ij->i", xs, xs)
                for b in range(0, len(pos), 256):
                    pb = pos[b : b + 256]
                    for p, v in zip(pb, _gram_min(xs, sq, pb), strict=True):
                        if np.isfinite(v):
                            out.append(float(dist.from_norm(np.sqrt(max(v, 0.0)))))
                        else:  # the Gram form overflowed: the exact distances (overflow-free)
                            out.append(float(dist.to_point(rev.s_init[idx[:p]], rev.s_init[idx[p]]).min()))
            else:
                for p in pos:
                    out.append(float(dist.from_norm(np.abs(xs[:p] - xs[p]).sum(axis=1).min())))
    return np.asarray(out)


def auto_eps_orig(rev: Reversibilities, dist: Distance, quantile: float = EPS_ORIG_QUANTILE) -> tuple[float, dict[str, Any]]:
    nn = nearest_earlier(rev, dist)
    if len(nn) == 0:
        raise ModelError(f"cannot choose eps_orig automatically: no action has two reversibilities ({len(rev)} in all); "
                         "give --eps-orig X (a distance in the units of --distance)")
    with np.errstate(invalid="ignore"):  # interpolating between two inf distances (beyond the float range)
        eps = float(np.quantile(nn, quantile))
    if np.isnan(eps):
        eps = float(np.quantile(nn, quantile, method="higher"))
    if eps <= 0:  # exact repeats: any positive radius selects them
        pos = nn[nn > 0]
        eps = float(pos.min()) if len(pos) else 1.0
    return eps, {"method": f"quantile {quantile} of d_orig to the nearest earlier reversibility (same action)",
                 "samples": len(nn), "median_nearest": float(np.median(nn))}


def noise_weights(rev: Reversibilities) -> tuple[np.ndarray, dict[str, Any]]:
    """Per-channel weights of the noise-aware predictor (thesis §6.2).

    Channel c gets weight 1/σ_c with σ_c = 1.4826·MAD of ``s_final_c − s_init_c`` over the
    reversibilities (a robust estimate of how much the channel differs after an undo that
    held: its noise level), floored at 1e-3 of the channel's spread of readings. Channels
    whose readings never vary in the log carry no information and get weight 0 (dropped).
    """
    if len(rev) == 0:
        raise ModelError("cannot estimate channel noise: no reversibilities")
    with np.errstate(over="ignore", invalid="ignore"):  # readings beyond ~1e307 (a caller's arrays)
        diff = rev.s_final - rev.s_init
        mad = 1.4826 * np.median(np.abs(diff - np.median(diff, axis=0)), axis=0)
        spread = rev.s_init.max(axis=0) - rev.s_init.min(axis=0)
    # sigma at least the smallest normal float: 1/sigma stays finite (a subnormal would overflow)
    sigma = np.maximum(np.maximum(mad, 1e-3 * spread), np.finfo(np.float64).tiny)
    sigma[~np.isfinite(sigma)] = np.finfo(np.float64).max
    dropped = spread <= 0
    w = np.where(dropped, 0.0, 1.0 / sigma)
    if not np.any(w > 0):
        if len(rev) == 1:  # one reversibility: no spread to measure, not a constant log
            raise ModelError("noise-aware predictor: only 1 reversibility in the log; estimating the channels' noise "
                             "needs at least 2")
        raise ModelError(f"noise-aware predictor: every state channel is constant over the log's {len(rev)} reversibilities")
    return w, {"method": "1/(1.4826*MAD of s_final - s_init), floor 1e-3 of channel spread; constant channels dropped",
               "dropped_channels": [int(i) for i in np.flatnonzero(dropped)]}


__all__ = ["auto_eps_orig", "auto_eps_rev", "nearest_earlier", "noise_weights", "otsu"]
