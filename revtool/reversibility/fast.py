"""The fast exact online pass: k-nearest prefix + certified tail bound (docs/learn.md, 'Fast and exact').

Per forward action, queries are taken in time order. The memory of that action is
indexed by k-d trees over growing prefixes (sizes ×1.25, so the total build cost is
O(M log M)); a query at time t with m available reversibilities uses the smallest tree
covering the first m entries and discards returned entries that are not yet available
(≤ 20 % of that tree).

For a query, the tree's k-th screening distance gives β, a certified lower bound on the
exact distance of every entry not returned (rounding of the screening and of the
canonical formula covered, see ``Distance.screen_tolerance``). Returned, available
entries with exact ``d_orig < min(β, ε_orig)`` are exactly the first ``kp`` ranks of the
naive ordering (ties by memory order). Then:

- if ``ε_orig ≤ β`` the selection is complete: ``v_rev`` is the full weighted sum
  (recomputed by the canonical :func:`~.naive.weighted_vrev` when it is within rounding of
  ε_rev, or always with ``exact=True``) and ``n_selected`` is exact;
- otherwise the unknown tail ranks ``kp+1 .. m`` weigh at most
  ``Wt = Σ_{i=kp+1}^{m} i^-p`` (≤ 1/(2 kp²) for p = 3), their ``d_rev`` lie in
  ``[lo, hi]`` (min/max of the action's d_rev), so the exact ``v_rev`` lies in
  ``[min(S/W, (S+lo·Wt)/(W+Wt)), max(S/W, (S+hi·Wt)/(W+Wt))]`` with S, W the prefix sums.
  If ε_rev lies outside this interval (with a rounding margin) the decision is certain;
  otherwise the query is retried with 8× more neighbours, and finally against its whole
  available memory (then exact). The reported ``v_rev`` is S/W, within the certified
  ``bound = U − L ≤ (hi − lo)·Wt/W`` of the exact value (``stats["max_bound"]``).

Decisions are therefore identical to :mod:`.naive`; ``n_selected`` is exact where
``n_selected_exact`` is set and a lower bound elsewhere.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from revtool.core.distances import ROW_MAJOR_CHANNELS, Distance
from revtool.reversibility.memory import AssessmentMemory
from revtool.reversibility.naive import weighted_vrev

_U = float(np.finfo(np.float64).eps)
GROWTH = 1.25
MIN_TREE = 256
CHUNK_ELEMS = 1 << 22
DECIDE_ELEMS = 1 << 16  # (query, entry) pairs per piece of a decision (:meth:`_ActionPass._decide`)
GRAM_MIN_CHANNELS = ROW_MAJOR_CHANNELS
PROJ_DIMS = 12
PROJ_MIN = 3000
KQ_EXTRA = 2


def _workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


class _ActionPass:
    """All queries of one forward action."""

    def __init__(self, X: np.ndarray, dr: np.ndarray, dist: Distance, eps_orig: float, eps_rev: float, power: float,
                 exact: bool, k: int, h: np.ndarray, coord_max: float, stats: dict[str, Any]) -> None:
        self.X, self.dr, self.dist = X, dr, dist
        self.T = dist.transform(X)
        self.XT = np.ascontiguousarray(X.T) if X.shape[1] <= ROW_MAJOR_CHANNELS else None
        self.eps_orig, self.eps_rev, self.power = eps_orig, eps_rev, power
        self.exact, self.k = exact, k
        self.h = h  # h[n] = Σ_{i<=n} i^-p
        self.lo, self.hi = float(dr.min()), float(dr.max())
        self.rel, self.abs = dist.screen_tolerance(X.shape[1], coord_max)
        self.stats = stats
        self.tree: cKDTree | None = None
        self.qidx = np.zeros(0, dtype=np.int64)  # the queries' rows in the states (set by run)
        self.n_tree = 0
        # Many channels (laser scans): k-d trees degrade, screen with BLAS Gram blocks instead.
        # Many channels: BLAS Gram screening over small prefixes, then k-d trees on a PCA
        # projection once the prefix is large (Gram costs O(prefix) per query).
        self.gram = X.shape[1] > GRAM_MIN_CHANNELS and dist.minkowski_p == 2
        if self.gram:
            self.sqn = np.einsum("ij,ij->i", self.T, self.T)
            self.gamma = 8.0 * (X.shape[1] + 4) * _U
        self.proj = self.gram and len(X) > PROJ_MIN
        if self.proj:
            # Many channels: k-d trees on a PCA projection. ||V^T (x - q)|| <= ||x - q|| for an
            # orthonormal V, so the projected k-th distance is still a certified lower bound β.
            sample = self.T[:: max(1, len(self.T) // 20000)]
            self.center = sample.mean(axis=0)
            _, vecs = np.linalg.eigh(np.cov((sample - self.center).T))
            self.V = np.ascontiguousarray(vecs[:, ::-1][:, :PROJ_DIMS])
            centred = self.T - self.center  # one (M, D) temporary for both (the same values as two)
            self.P = centred @ self.V
            norms = np.sqrt(np.einsum("ij,ij->i", centred, centred))
            del centred
            self.proj_abs = 1e-9 * float(norms.max() + 1.0)

    def _tree_for(self, m: int) -> int:
        """Make sure a tree covers the first m entries; return its size."""
        M = len(self.X)
        if self.tree is not None and self.n_tree >= m:
            return self.n_tree
        n = self.n_tree or MIN_TREE
        while n < m:
            n = max(n + MIN_TREE, math.ceil(n * GROWTH))
        n = min(n, M)
        if self.proj and n > PROJ_MIN:
            self.tree = cKDTree(self.P[:n], balanced_tree=False, compact_nodes=False)
            self.stats["trees"] += 1
        elif n > MIN_TREE and not self.gram:
            self.tree = cKDTree(self.T[:n], balanced_tree=False, compact_nodes=False)
            self.stats["trees"] += 1
        self.n_tree = n
        return n

    def run(self, Q: np.ndarray, qidx: np.ndarray, m: np.ndarray, out_v: np.ndarray, out_n: np.ndarray,
            out_nx: np.ndarray, out_p: np.ndarray) -> None:
        """Assess the queries ``Q[qidx]`` (time-ordered) with ``m`` available entries each,
        writing query ``qidx[i]``'s results into ``out_*[qidx[i]]`` (no per-action copies)."""
        self.qidx = qidx
        start = 0
        nq = len(qidx)
        while start < nq:
            n_tree = self._tree_for(int(m[start]))
            stop = int(np.searchsorted(m, n_tree, side="right"))
            stop = max(stop, start + 1)
            for a in range(start, stop, 4096):
                b = min(stop, a + 4096)
                self._block(np.arange(a, b), Q, m, n_tree, out_v, out_n, out_nx, out_p)
            start = stop

    def _block(self, rows: np.ndarray, Q: np.ndarray, m: np.ndarray, n_tree: int, out_v: np.ndarray, out_n: np.ndarray,
               out_nx: np.ndarray, out_p: np.ndarray) -> None:
        if self.gram and len(rows) * n_tree > CHUNK_ELEMS:  # bound the Gram block's memory
            step = max(1, CHUNK_ELEMS // n_tree)
            for a in range(0, len(rows), step):
                self._block(rows[a : a + step], Q, m, n_tree, out_v, out_n, out_nx, out_p)
            return
        small = n_tree <= (self.k + KQ_EXTRA if self.gram else MIN_TREE)  # Gram screening needs no tree build
        kq = n_tree if (self.exact or small) else min(n_tree, self.k + KQ_EXTRA)
        todo = rows
        while len(todo):
            if kq >= n_tree:
                self.stats["brute"] += len(todo)
                step = max(1, CHUNK_ELEMS // max(n_tree * self.X.shape[1], 1))
                for a in range(0, len(todo), step):
                    part = todo[a : a + step]
                    left = self._assess_from_nearest(part, Q, m, n_tree, n_tree, out_v, out_n, out_nx, out_p)
                    assert len(left) == 0
                return
            todo = self._assess_from_nearest(todo, Q, m, n_tree, kq, out_v, out_n, out_nx, out_p)
            if len(todo):
                self.stats["escalated"] += len(todo)
            kq = min(n_tree, kq * 8)

    def _gram_screen(self, q: np.ndarray, mr: np.ndarray, n_tree: int, kq: int) -> tuple[np.ndarray, np.ndarray]:
        """kq nearest available entries by ||q||² + ||x||² − 2 q·x, and β (certified lower bound).

        The Gram value's rounding error is at most γ·(||q||² + ||x||²) (γ = 8(D+4)u covers
        the dot product, both squared norms and the canonical sum), so every entry not
        returned has exact squared norm ≥ kth − γ·(||q||² + max||x||²).
        """
        tq = self.dist.transform(q)
        qn = np.einsum("ij,ij->i", tq, tq)
        g = tq @ self.T[:n_tree].T
        g *= -2.0
        g += qn[:, None]
        g += self.sqn[None, :n_tree]
        cols = np.arange(n_tree)
        g[cols[None, :] >= mr[:, None]] = np.inf  # not yet available
        ii = np.argpartition(g, kq - 1, axis=1)[:, :kq]
        kth = np.take_along_axis(g, ii, axis=1).max(axis=1)
        slack = self.gamma * (qn + float(self.sqn[:n_tree].max()))
        r = np.sqrt(np.maximum(kth - slack, 0.0)) * (1.0 - self.rel) - self.abs
        beta = self.dist.from_norm(np.maximum(r, 0.0)) * (1.0 - 4 * _U)
        beta[~np.isfinite(kth)] = np.inf  # fewer than kq available: all of them were returned
        return ii, beta

    def _assess_from_nearest(self, rows: np.ndarray, Q: np.ndarray, m: np.ndarray, n_tree: int, kq: int,
                             out_v: np.ndarray, out_n: np.ndarray, out_nx: np.ndarray, out_p: np.ndarray) -> np.ndarray:
        """Assess queries ``rows`` from their ``kq`` nearest memory entries (one screening level).

        Writes the rows whose decision is certified into ``out_*`` and returns the others,
        which the caller retries with a larger ``kq`` (up to the whole memory).
        """
        q = Q[self.qidx[rows]]
        mr = m[rows]
        nr = len(rows)
        if kq >= n_tree:  # whole covering prefix: exact distances to every entry
            ii = np.broadcast_to(np.arange(n_tree), (nr, n_tree))
            beta = np.full(nr, np.inf)
        elif self.gram and not (self.proj and n_tree > PROJ_MIN):
            ii, beta = self._gram_screen(q, mr, n_tree, kq)
        elif self.proj:
            assert self.tree is not None  # built by _ensure for every n_tree > 0
            pq = (self.dist.transform(q) - self.center) @ self.V
            dd, ii = self.tree.query(pq, k=kq, workers=_workers())
            dd = dd.reshape(nr, kq)
            ii = ii.reshape(nr, kq)
            r = np.maximum(dd[:, -1] * (1.0 - 1e-9) - self.proj_abs - self.abs, 0.0)
            beta = self.dist.from_norm(r) * (1.0 - 4 * _U)
        else:
            assert self.tree is not None
            dd, ii = self.tree.query(self.dist.transform(q), k=kq, p=self.dist.minkowski_p, workers=_workers())
            dd = dd.reshape(nr, kq)
            ii = ii.reshape(nr, kq)
            r = np.maximum(dd[:, -1] * (1.0 - self.rel) - self.abs, 0.0)
            beta = self.dist.from_norm(r) * (1.0 - 4 * _U)
        width = ii.shape[1]
        step = max(1, DECIDE_ELEMS // width)  # rows per piece: the decision's (rows, width) temporaries stay bounded
        if nr <= step:
            return self._decide(rows, q, mr, np.asarray(ii), beta, out_v, out_n, out_nx, out_p)
        left = [self._decide(rows[a : a + step], q[a : a + step], mr[a : a + step], np.asarray(ii[a : a + step]),
                             beta[a : a + step], out_v, out_n, out_nx, out_p) for a in range(0, nr, step)]
        return np.concatenate(left)

    def _decide(self, rows: np.ndarray, q: np.ndarray, mr: np.ndarray, ii: np.ndarray, beta: np.ndarray,
                out_v: np.ndarray, out_n: np.ndarray, out_nx: np.ndarray, out_p: np.ndarray) -> np.ndarray:
        """The decisions of queries ``rows`` from their screened entries ``ii`` and bounds ``beta``
        (row by row: the same values in pieces of rows as at once); returns the undecided rows."""
        nr, width = ii.shape
        dest = self.qidx[rows]
        # canonical distances (memory - query), the same values as naive's to_point
        d_ex = self.dist.gathered(self.X, self.XT, np.asarray(ii).reshape(-1), q,
                                  np.repeat(np.arange(nr), width)).reshape(nr, width)
        valid = ii < mr[:, None]
        limit = np.minimum(beta, self.eps_orig)
        sel = valid & (d_ex < limit[:, None])
        key = np.where(sel, d_ex, np.inf)
        order = np.lexsort((ii, key), axis=-1)
        ii_s = np.take_along_axis(ii, order, axis=1)
        sel_s = np.take_along_axis(sel, order, axis=1)
        kp = sel_s.sum(axis=1)
        w = (np.arange(1, width + 1, dtype=np.float64) ** -self.power)[None, :]
        dr_s = np.where(sel_s, self.dr[ii_s], 0.0)
        S = (w * dr_s).sum(axis=1)
        W = self.h[kp]
        nsel_lb = (valid & (d_ex < self.eps_orig)).sum(axis=1)
        complete = beta >= self.eps_orig
        done = np.zeros(nr, dtype=bool)
        eta = 4.0 * (mr + width) * _U + 1e-15
        with np.errstate(invalid="ignore", divide="ignore"):
            v = S / W
        # complete selections
        c = complete & (kp == 0)
        out_v[dest[c]] = np.nan
        out_n[dest[c]] = 0
        out_nx[dest[c]] = True
        out_p[dest[c]] = -1
        done |= c
        c = complete & (kp > 0)
        near = c & (np.abs(v - self.eps_rev) <= eta * np.maximum(np.abs(v), abs(self.eps_rev)))
        recompute = np.flatnonzero(near | (c & self.exact))
        for j in recompute:
            v[j] = weighted_vrev(self.dr[ii_s[j, : kp[j]]], self.power)
        self.stats["recomputed"] += len(recompute)
        out_v[dest[c]] = v[c]
        out_n[dest[c]] = kp[c]
        out_nx[dest[c]] = True
        out_p[dest[c]] = np.where(v[c] > self.eps_rev, 1, 0)
        done |= c
        # incomplete selections: certified interval
        inc = ~complete & (kp > 0)
        if inc.any():
            Wt = self.h[mr[inc]] - self.h[kp[inc]]
            base = v[inc]
            with_lo = (S[inc] + self.lo * Wt) / (W[inc] + Wt)
            with_hi = (S[inc] + self.hi * Wt) / (W[inc] + Wt)
            L = np.minimum(base, with_lo)
            Uu = np.maximum(base, with_hi)
            marg = eta[inc] * np.maximum(np.maximum(np.abs(L), np.abs(Uu)), abs(self.eps_rev))
            irr = self.eps_rev < L - marg
            rvs = self.eps_rev >= Uu + marg
            ok = irr | rvs
            idx = np.flatnonzero(inc)[ok]
            out_v[dest[idx]] = base[ok]
            out_n[dest[idx]] = nsel_lb[idx]
            out_nx[dest[idx]] = False
            out_p[dest[idx]] = np.where(irr[ok], 1, 0)
            if ok.any():
                self.stats["max_bound"] = max(self.stats["max_bound"], float(np.max(Uu[ok] - L[ok])))
            done[idx] = True
        return rows[~done]


def _abs_max(dist: Distance, x: np.ndarray) -> float:
    """max |dist.transform(x)| (0 for no rows), in row pieces: no (N, D) temporary."""
    step = max(1, CHUNK_ELEMS // max(x.shape[1], 1))
    if not len(x):
        return 0.0
    # np.max over the pieces' maxima: a NaN anywhere gives NaN, as one np.max over all rows does
    return float(np.max([np.max(np.abs(dist.transform(x[a : a + step]))) for a in range(0, len(x), step)]))


def fast_assess(memory: AssessmentMemory, states: np.ndarray, actions: np.ndarray, times: np.ndarray, dist: Distance,
                eps_orig: float, eps_rev: float, power: float = 3.0, *, k: int = 6, exact: bool = False,
                on_progress: Callable[[int, int], None] | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
    """``(v_rev, prediction, n_selected, n_selected_exact, stats)``; decisions identical to naive."""
    n = len(actions)
    out_v = np.full(n, np.nan)
    out_n = np.zeros(n, dtype=np.int64)
    out_nx = np.ones(n, dtype=bool)
    out_p = np.full(n, -1, dtype=np.int8)
    stats: dict[str, Any] = {"method": "fast", "k": k, "exact": exact, "trees": 0, "brute": 0, "escalated": 0,
                             "recomputed": 0, "max_bound": 0.0}
    M = len(memory)
    h = np.concatenate([[0.0], np.cumsum(np.arange(1, M + 1, dtype=np.float64) ** -float(power))])
    coord_max = 0.0
    if M:
        coord_max = max(_abs_max(dist, memory.s_init), _abs_max(dist, states))
    done = 0
    acts = np.asarray(actions, dtype=np.int64)
    for a in np.unique(acts[acts >= 0]):
        mine = np.flatnonzero(memory.a_fwd == a)
        js = np.flatnonzero(acts == a)
        if len(mine) == 0:
            done += len(js)
            continue
        avail = memory.available_from[mine]
        if np.any(np.diff(avail) < 0):  # availability must follow memory order
            order = np.argsort(avail, kind="stable")
            raise ValueError(f"memory availability is not in memory order (first at {order[0]})")
        m = np.searchsorted(avail, times[js], side="right").astype(np.int64)
        o = np.argsort(m, kind="stable")
        js, m = js[o], m[o]
        has = m > 0
        js, m = js[has], m[has]
        if len(js):
            p = _ActionPass(memory.s_init[mine], memory.d_rev[mine], dist, eps_orig, eps_rev, power, exact, k, h, coord_max,
                            stats)
            p.run(states, js, m, out_v, out_n, out_nx, out_p)  # written in place: every js row is decided
            del p
        done += int((acts == a).sum())
        if on_progress is not None:
            on_progress(done, n)
    return out_v, out_p, out_n, out_nx, stats


__all__ = ["fast_assess"]
