"""Reverse-action pair identification (SPEC §7; thesis §4.1.2, App. C).

Which action undoes which, found from a log alone:

1. **Single actions** (Fig. 4.7): ``d_rev(s_after, s_before)`` against the action's non-zero
   component, translations and rotations apart.
2. **Consecutive pairs** ``p, q`` (steps ``i, i+1`` of one episode) in the sets TT, RR and
   RT-TR (Figs. 4.8-4.10): ``d_rev(s_final, s_init)`` against
   ``d_act(0, p + q) = |p_trans + q_trans| + |p_rot + q_rot|``.
3. **Thresholds** chosen automatically per set (the thesis picked ε_revT = 10, ε_revR = 100
   by eye): the *robust noise floor* of ``d_rev`` at ``p + q = 0``. Take the near-zero bin
   B: the ``floor_fraction`` (5 %, at least 20, at most 2000) pairs of the set with the
   smallest d_act(0, p + q); fit a Theil-Sen line ``d_rev = floor + slope · d_act`` to B, so
   the floor is d_rev extrapolated to an exact reversal (sensing and actuation noise) and
   the residual motion inside B does not inflate it; then

       ε = floor + k · 1.4826 · MAD(residuals of B),   k = 3.

   A pair is *identified* when its ``d_rev`` is below ε. Multiplying the readings by c
   multiplies floor, residuals and ε by exactly c; a change of action units rescales only
   the slope, so ε does not depend on them either.
4. **Rule inference**: Spearman ρ of ``d_rev`` on ``d_act(0, p + q)`` with a Fisher-z
   confidence interval (standard error sqrt(1.06 / (n - 3)), Fieller et al. 1957); for the
   identified pairs, the least-squares line ``q = slope · p + intercept`` of the non-zero
   components with R². A rule is stated only when the dependence is strong (lower CI bound
   of ρ >= ``rho_strong`` = 0.5), at least ``min_identified`` = 10 pairs are identified and
   the line fits (R² >= ``r2_min`` = 0.8); otherwise "no rule", with the reason.

Discrete action sets (e.g. a ``random``-pattern Khepera log): for every action p, each
candidate q is scored by ``median d_rev(s_final, s_init)`` over the pairs (p, q) divided by
the noise floor of p, ``median d_rev(s_after, s_before)`` over p's single steps (the fraction
of p's change that is still there after q). The reverse of p is the q of lowest score,
accepted when it has at least ``min_count`` = 5 pairs, a score below ``max_residual`` = 1,
and its d_rev sample is lower both than p's own single-step changes and than the runner-up
candidate's d_rev (one-sided Mann-Whitney tests, p < ``alpha`` = 0.01). No absolute cut on
the score: in a cramped box (Khepera, ~40 % collisions) many reversals fail and the best
score is 0.2-0.7, yet the reverse stands out clearly against the other candidates.

Everything is vectorized over steps (distances computed in chunks of rows); states with
+inf ("no return", REP 117) are read as the table's largest finite reading, NaN channels
are left out of a distance and counted.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy import stats

from revtool.errors import PairsError
from revtool.reverse_pairs import LinearRule, ReversePairs
from revtool.steptable import StepTable

ProgressCallback = Callable[[int, int], None]

DISTANCES = ("manhattan", "euclidean", "sqeuclidean", "chebyshev")
MODES = ("auto", "continuous", "discrete")
SETS = ("TT", "RR", "RT-TR")
KIND_NONE, KIND_T, KIND_R = 0, 1, 2
SET_TT, SET_RR, SET_RTTR, SET_OTHER = 0, 1, 2, -1

# The thesis' thresholds (§4.1.2), chosen by eye on readings in metres.
PAPER_EPS_T = 10.0
PAPER_EPS_R = 100.0

_CHUNK = 4096


@dataclass(frozen=True)
class PairParams:
    """Parameters of the analysis (defaults: the documented method of the module docstring)."""

    distance: str = "manhattan"
    mode: str = "auto"
    eps_t: float | None = None  # override of the TT threshold (readings' units)
    eps_r: float | None = None  # override of the RR and RT-TR thresholds
    trans_tol: float = 1e-6  # |m_trans| at or below this counts as zero (m)
    rot_tol: float = 1e-6  # |m_rot| at or below this counts as zero (rad)
    floor_fraction: float = 0.05
    floor_min: int = 20
    floor_k: float = 3.0
    rho_strong: float = 0.5
    r2_min: float = 0.8
    min_identified: int = 10
    min_set: int = 10
    confidence: float = 0.95
    min_count: int = 5
    max_residual: float = 1.0
    alpha: float = 0.01

    def validate(self) -> None:
        if self.distance not in DISTANCES:
            raise PairsError(f"--distance: unknown distance {self.distance!r} (choose from {', '.join(DISTANCES)})")
        if self.mode not in MODES:
            raise PairsError(f"--mode: unknown mode {self.mode!r} (choose from {', '.join(MODES)})")
        for name in ("eps_t", "eps_r"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise PairsError(f"--{name.replace('_', '-')}: must be a positive number, got {v}")
        for name in ("trans_tol", "rot_tol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise PairsError(f"--{name.replace('_', '-')}: must be >= 0, got {v}")
        if not 0 < self.floor_fraction < 1:
            raise PairsError(f"floor_fraction must be in (0, 1), got {self.floor_fraction}")
        if not 0 < self.confidence < 1:
            raise PairsError(f"confidence must be in (0, 1), got {self.confidence}")


# --------------------------------------------------------------------------- distances


def _finite_cap(table: StepTable) -> tuple[float, bool]:
    """(largest finite reading, whether every reading is finite); the cap stands in for +inf."""
    cap = -np.inf
    finite = True
    for arr in (table.state_before, table.state_after):
        for lo in range(0, len(arr), _CHUNK):
            block = arr[lo : lo + _CHUNK]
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


def _prepare(block: np.ndarray, cap: float) -> np.ndarray:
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


def state_distance(
    a: np.ndarray,
    b: np.ndarray,
    rows_a: np.ndarray,
    rows_b: np.ndarray,
    metric: str = "manhattan",
    *,
    cap: float | None = None,
    finite: bool | None = None,
    on_progress: ProgressCallback | None = None,
) -> tuple[np.ndarray, int]:
    """``d(a[rows_a[k]], b[rows_b[k]])`` for every k, in chunks; returns (distances, NaN cells).

    +inf readings are replaced by ``cap`` (default: the largest finite reading of a and b);
    NaN cells are left out of the sum (and counted). A row of only NaN gives NaN.
    ``finite=True`` promises that a and b hold no inf/NaN (skips those checks).
    """
    if metric not in DISTANCES:
        raise PairsError(f"unknown distance {metric!r} (choose from {', '.join(DISTANCES)})")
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
    buf_a = np.empty((min(n, _CHUNK), width))
    buf_b = np.empty((min(n, _CHUNK), width))
    diff_buf = np.empty((min(n, _CHUNK), width))
    n_nan = 0
    for lo in range(0, n, _CHUNK):
        hi = min(n, lo + _CHUNK)
        xa = _rows(a, rows_a[lo:hi], buf_a)
        xb = _rows(b, rows_b[lo:hi], buf_b)
        allbad = None
        if finite:
            diff = np.subtract(xa, xb, out=diff_buf[: hi - lo])
            np.abs(diff, out=diff)
        else:
            diff = np.abs(_prepare(xa, cap) - _prepare(xb, cap))
            bad = np.isnan(diff)
            if bad.any():
                n_nan += int(bad.sum())
                allbad = bad.all(axis=1)
                diff[bad] = 0.0
        if metric == "manhattan":
            d = diff.sum(axis=1)
        elif metric == "euclidean":
            d = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        elif metric == "sqeuclidean":
            d = np.einsum("ij,ij->i", diff, diff)
        else:
            d = diff.max(axis=1) if diff.shape[1] else np.zeros(len(diff))
        if allbad is not None:
            d[allbad] = np.nan
        out[lo:hi] = d
        if on_progress is not None:
            on_progress(hi, n)
    return out, n_nan


# --------------------------------------------------------------------------- steps and pairs


def step_kinds(action_vec: np.ndarray, trans_tol: float = 1e-6, rot_tol: float = 1e-6) -> np.ndarray:
    """(N,) int8: 1 translation (m_rot zero), 2 rotation (m_trans zero), 0 neither/both."""
    v = np.asarray(action_vec, dtype=np.float64).reshape(-1, 2)
    zt = np.abs(v[:, 0]) <= trans_tol
    zr = np.abs(v[:, 1]) <= rot_tol
    kind = np.zeros(len(v), dtype=np.int8)
    kind[zr & ~zt] = KIND_T
    kind[zt & ~zr] = KIND_R
    return kind


def consecutive_pairs(table: StepTable) -> np.ndarray:
    """Indices i such that steps i and i+1 are consecutive steps of one episode."""
    n = len(table)
    if n < 2:
        return np.zeros(0, dtype=np.int64)
    same = table.episode[1:] == table.episode[:-1]
    t = table.t
    same &= t[1:] >= t[:-1]
    return np.flatnonzero(same).astype(np.int64)


def pair_sets(kind_p: np.ndarray, kind_q: np.ndarray) -> np.ndarray:
    """(M,) int8 set code: 0 TT, 1 RR, 2 RT-TR, -1 other (a step that is neither kind)."""
    s = np.full(len(kind_p), SET_OTHER, dtype=np.int8)
    s[(kind_p == KIND_T) & (kind_q == KIND_T)] = SET_TT
    s[(kind_p == KIND_R) & (kind_q == KIND_R)] = SET_RR
    mixed = ((kind_p == KIND_T) & (kind_q == KIND_R)) | ((kind_p == KIND_R) & (kind_q == KIND_T))
    s[mixed] = SET_RTTR
    return s


def nonzero_component(vec: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """The non-zero component of each action: m_trans for translations, m_rot for rotations."""
    v = np.asarray(vec, dtype=np.float64).reshape(-1, 2)
    return np.where(kind == KIND_R, v[:, 1], v[:, 0])


# --------------------------------------------------------------------------- statistics


@dataclass(frozen=True)
class Threshold:
    """A threshold on d_rev with how it was chosen."""

    value: float
    method: str  # "noise-floor" | "manual"
    floor: float = float("nan")  # d_rev at p+q = 0 (Theil-Sen intercept of the near-zero bin)
    spread: float = float("nan")  # 1.4826 * MAD of the bin's residuals
    n_bin: int = 0
    d_act_max: float = float("nan")  # largest d_act(0, p+q) in the bin
    paper: float = float("nan")  # the thesis' value, converted to this log's reading scale
    slope: float = float("nan")  # d_rev per unit d_act in the bin (Theil-Sen)
    auto_value: float = float("nan")  # the automatic value (also kept when overridden)

    @property
    def tolerance(self) -> float:
        """The residual |p+q| at which d_rev reaches the threshold on the bin's line."""
        if not (math.isfinite(self.slope) and self.slope > 0 and math.isfinite(self.value)):
            return float("nan")
        return max(self.value - self.floor, 0.0) / self.slope

    def to_dict(self) -> dict[str, Any]:
        return {
            "value": self.value,
            "method": self.method,
            "auto_value": self.auto_value,
            "noise_floor": self.floor,
            "noise_spread": self.spread,
            "n_bin": self.n_bin,
            "bin_d_act_max": self.d_act_max,
            "bin_slope": self.slope,
            "action_tolerance": self.tolerance,
            "paper": self.paper,
            "ratio_to_paper": self.value / self.paper if self.paper and math.isfinite(self.paper) else None,
        }


def noise_floor_threshold(
    d_act: np.ndarray, d_rev: np.ndarray, *, fraction: float = 0.05, minimum: int = 20, maximum: int = 2000,
    k: float = 3.0,
) -> Threshold:  # fmt: skip
    """ε = floor + k·spread from the near-zero bin (module docstring, step 3).

    The bin: the ``fraction`` of pairs with the smallest d_act (at least ``minimum``, at most
    ``maximum``). A Theil-Sen line ``d_rev = floor + slope·d_act`` through the bin extrapolates
    d_rev to p + q = 0 (floor, clipped at 0), so the residual motion inside the bin does not
    inflate the floor; spread = 1.4826·MAD of the residuals. Where the bin's d_act are all
    equal the line is undefined and floor/spread are the bin's median/MAD.
    """
    d_act = np.asarray(d_act, dtype=np.float64)
    d_rev = np.asarray(d_rev, dtype=np.float64)
    ok = np.isfinite(d_act) & np.isfinite(d_rev)
    d_act, d_rev = d_act[ok], d_rev[ok]
    n = len(d_act)
    if n == 0:
        return Threshold(float("nan"), "noise-floor")
    m = min(n, max(int(minimum), min(int(maximum), math.ceil(fraction * n))))
    order = np.argsort(d_act, kind="stable")[:m]
    x, y = d_act[order], d_rev[order]
    if m >= 3 and np.ptp(x) > 0:
        ts = stats.theilslopes(y, x, method="joint")
        resid = y - (ts.intercept + ts.slope * x)
        floor = max(float(ts.intercept), 0.0)
        spread = float(1.4826 * np.median(np.abs(resid - np.median(resid))))
        slope = float(ts.slope)
    else:
        floor = float(np.median(y))
        spread = float(1.4826 * np.median(np.abs(y - floor)))
        slope = float("nan")
    value = floor + k * spread
    return Threshold(value, "noise-floor", floor, spread, m, float(x.max()), slope=slope, auto_value=value)


@dataclass(frozen=True)
class Dependence:
    rho: float
    lo: float
    hi: float
    pvalue: float
    n: int

    def to_dict(self) -> dict[str, Any]:
        return {"spearman_rho": self.rho, "ci": [self.lo, self.hi], "pvalue": self.pvalue, "n": self.n}


def spearman_ci(x: np.ndarray, y: np.ndarray, confidence: float = 0.95) -> Dependence:
    """Spearman ρ with a Fisher-z interval (se = sqrt(1.06/(n-3)), Fieller et al. 1957)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 4 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return Dependence(float("nan"), float("nan"), float("nan"), float("nan"), n)
    res = stats.spearmanr(x, y)
    rho = float(res.statistic)
    z = math.atanh(max(min(rho, 1 - 1e-12), -1 + 1e-12))
    half = stats.norm.ppf(0.5 + confidence / 2) * math.sqrt(1.06 / (n - 3))
    return Dependence(rho, math.tanh(z - half), math.tanh(z + half), float(res.pvalue), n)


@dataclass(frozen=True)
class LineFit:
    slope: float
    intercept: float
    r2: float
    slope_se: float
    slope_ci: tuple[float, float]
    n: int
    residual_q95: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "slope": self.slope,
            "intercept": self.intercept,
            "r2": self.r2,
            "slope_se": self.slope_se,
            "slope_ci": list(self.slope_ci),
            "n": self.n,
            "residual_q95": self.residual_q95,
        }


def fit_line(p: np.ndarray, q: np.ndarray, confidence: float = 0.95) -> LineFit | None:
    """Least squares ``q = slope·p + intercept`` with R² and a t-interval of the slope."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    n = len(p)
    if n < 3 or np.ptp(p) == 0:
        return None
    pm, qm = p.mean(), q.mean()
    sxx = float(((p - pm) ** 2).sum())
    sxy = float(((p - pm) * (q - qm)).sum())
    syy = float(((q - qm) ** 2).sum())
    slope = sxy / sxx
    intercept = float(qm - slope * pm)
    resid = q - (slope * p + intercept)
    sse = float((resid**2).sum())
    r2 = 1.0 - sse / syy if syy > 0 else 0.0
    se = math.sqrt(sse / (n - 2) / sxx) if n > 2 else float("nan")
    tq = float(stats.t.ppf(0.5 + confidence / 2, n - 2))
    return LineFit(slope, intercept, r2, se, (slope - tq * se, slope + tq * se), n, float(np.quantile(np.abs(resid), 0.95)))


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class SetResult:
    """One pair set (TT, RR or RT-TR)."""

    name: str
    n: int
    threshold: Threshold
    n_identified: int
    dependence: Dependence
    fit: LineFit | None
    rule: bool
    reason: str
    words: str
    n_null: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_pairs": self.n,
            "n_left_out_null": self.n_null,
            "threshold": self.threshold.to_dict(),
            "n_identified": self.n_identified,
            "dependence": self.dependence.to_dict(),
            "fit": self.fit.to_dict() if self.fit else None,
            "rule": self.rule,
            "rule_text": self.words,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class SingleResult:
    """Single actions (Fig. 4.7): arrays plus per-kind summaries."""

    step: np.ndarray  # (K,) step index
    kind: np.ndarray  # (K,) 1 translation, 2 rotation
    component: np.ndarray  # (K,) non-zero action component
    d_rev: np.ndarray  # (K,) d_rev(s_after, s_before)
    summary: dict[str, Any]


@dataclass(frozen=True)
class PairTable:
    """Every analysed consecutive pair (columns of pairs.csv)."""

    step: np.ndarray  # (M,) index of p (q is step + 1)
    episode: np.ndarray
    set: np.ndarray  # (M,) int8 set code, or -2 for discrete pairs
    p: np.ndarray  # (M, 2)
    q: np.ndarray  # (M, 2)
    p_name: np.ndarray  # (M,) object: action labels ('' for continuous)
    q_name: np.ndarray
    d_act: np.ndarray
    d_rev: np.ndarray
    identified: np.ndarray  # (M,) bool: d_rev below the set's threshold (and informative)
    informative: np.ndarray  # (M,) bool: neither p nor q left the state unchanged


@dataclass(frozen=True)
class PairsResult:
    """The outcome of :func:`identify_pairs`."""

    mode: str  # "continuous" | "discrete"
    distance: str
    pairs: PairTable
    single: SingleResult
    sets: dict[str, SetResult]
    reverse_pairs: ReversePairs
    summary: dict[str, Any]
    discrete: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------- analysis


def _is_discrete(table: StepTable) -> bool:
    """A log of discrete actions: every step has an action id and (mostly) its set's vector."""
    aset = table.action_set
    if aset is None or len(table) == 0 or (table.action_id < 0).any() or len(aset.actions) < 2:
        return False
    ref = aset.vectors()[table.action_id]
    tol = 0.25 * np.maximum(np.abs(ref), 1e-12)
    consistent = (np.abs(table.action_vec - ref) <= tol).all(axis=1)
    return bool(consistent.mean() >= 0.9)


def _check_table(table: StepTable, source: str) -> None:
    if len(table) == 0:
        raise PairsError(f"{source}: no steps")
    if table.n_channels < 2:
        raise PairsError(
            f"{source}: the state has {table.n_channels} channel(s); pair identification needs a "
            "multi-channel state (e.g. a laser scan) - choose more channels with --channels"
        )


def _single_actions(table: StepTable, kinds: np.ndarray, params: PairParams, cap: float, finite: bool) -> SingleResult:
    steps = np.flatnonzero(kinds != KIND_NONE)
    d, _ = state_distance(table.state_after, table.state_before, steps, steps, params.distance, cap=cap, finite=finite)
    kind = kinds[steps]
    comp = nonzero_component(table.action_vec[steps], kind)
    summary: dict[str, Any] = {}
    for k, name in ((KIND_T, "translation"), (KIND_R, "rotation")):
        m = (kind == k) & np.isfinite(d)
        x, y = comp[m], d[m]
        dep = spearman_ci(np.abs(x), y, params.confidence)
        per_unit = float(np.median(y / np.abs(x))) if len(x) else float("nan")
        summary[name] = {
            "n": int(m.sum()),
            "median_d_rev": float(np.median(y)) if len(y) else float("nan"),
            "median_d_rev_per_unit": per_unit,
            "unit": "m" if k == KIND_T else "rad",
            "dependence_on_abs_component": dep.to_dict(),
        }
    t, r = summary["translation"]["median_d_rev"], summary["rotation"]["median_d_rev"]
    summary["rotation_to_translation_ratio"] = r / t if t and math.isfinite(t) and t > 0 else None
    return SingleResult(steps, kind, comp, d, summary)


def _rule_words(name: str, fit: LineFit) -> str:
    b = fit.intercept
    sign = "+" if b >= 0 else "-"
    if name == "TT":
        return f"if moved by X m, move by {fit.slope:.3f}·X {sign} {abs(b):.4f} m to undo"
    if name == "RR":
        return f"if rotated by X rad, rotate by {fit.slope:.3f}·X {sign} {abs(b):.4f} rad to undo"
    return f"q = {fit.slope:.3f}·p {sign} {abs(b):.4f} (mixed units)"


def _threshold(d_act: np.ndarray, d_rev: np.ndarray, manual: float | None, paper: float, params: PairParams) -> Threshold:
    ok = np.isfinite(d_rev)
    if ok.sum() < params.min_set:
        auto = Threshold(float("nan"), "noise-floor")
    else:
        auto = noise_floor_threshold(d_act[ok], d_rev[ok], fraction=params.floor_fraction, minimum=params.floor_min, k=params.floor_k)
    if manual is not None:
        return replace(auto, value=float(manual), method="manual", paper=paper)
    return replace(auto, paper=paper)


def _analyse_set(
    name: str, d_act: np.ndarray, d_rev: np.ndarray, pc: np.ndarray, qc: np.ndarray, informative: np.ndarray,
    manual: float | None, paper: float, params: PairParams,
) -> tuple[SetResult, np.ndarray]:  # fmt: skip
    """Threshold and fit on the informative pairs; the dependence (rho) on all pairs of the set."""
    n = len(d_act)
    ok = np.isfinite(d_rev) & informative
    thr = _threshold(d_act[ok], d_rev[ok], manual, paper, params)
    identified = ok & (d_rev < thr.value) if math.isfinite(thr.value) else np.zeros(n, dtype=bool)
    dep = spearman_ci(d_act, d_rev, params.confidence)
    fit = fit_line(pc[identified], qc[identified], params.confidence) if identified.sum() >= 3 else None
    reasons = []
    n_id = int(identified.sum())
    if n < params.min_set:
        reasons.append(f"too few pairs ({n} < {params.min_set})")
    else:
        if not (math.isfinite(dep.lo) and dep.lo >= params.rho_strong):
            reasons.append(
                f"dependence of d_rev on d_act(0, p+q) weak (Spearman rho = {dep.rho:.3f}, "
                f"{params.confidence:.0%} CI [{dep.lo:.3f}, {dep.hi:.3f}], needs lower bound >= {params.rho_strong})"
            )
        if n_id < params.min_identified:
            reasons.append(f"too few identified pairs ({n_id} < {params.min_identified})")
        elif fit is None or fit.r2 < params.r2_min:
            r2 = "n/a" if fit is None else f"{fit.r2:.3f}"
            reasons.append(f"q does not follow p linearly among identified pairs (R² = {r2} < {params.r2_min})")
    rule = not reasons
    words = _rule_words(name, fit) if rule and fit is not None else "no rule"
    return SetResult(name, n, thr, n_id, dep, fit, rule, "; ".join(reasons), words), identified


def analyse_continuous(
    table: StepTable, params: PairParams | None = None, *, source: str = "log", on_progress: ProgressCallback | None = None
) -> PairsResult:
    """Single-action and TT/RR/RT-TR pair analysis of continuous actions (module docstring)."""
    params = params or PairParams()
    params.validate()
    _check_table(table, source)
    idx = consecutive_pairs(table)
    if len(idx) == 0:
        raise PairsError(f"{source}: no consecutive action pairs (every episode has a single step)")
    vec = table.action_vec
    nz = np.abs(vec[:, 0]) > params.trans_tol
    nz_r = np.abs(vec[:, 1]) > params.rot_tol
    distinct = len(np.unique(np.round(np.concatenate([vec[nz, 0], vec[nz_r, 1] + 1e3]), 9)))
    if distinct < 10:
        what = f"discrete action set: {', '.join(table.action_set.names)}" if table.action_set else f"{len(table)} steps"
        raise PairsError(
            f"{source}: only {distinct} distinct action values ({what}); continuous analysis needs "
            "continuous actions (m_trans or m_rot varying)" + (" - use --mode discrete" if table.action_set else "")
        )
    kinds = step_kinds(vec, params.trans_tol, params.rot_tol)
    sets = pair_sets(kinds[idx], kinds[idx + 1])
    keep = sets != SET_OTHER
    idx, sets = idx[keep], sets[keep]
    if len(idx) == 0:
        raise PairsError(
            f"{source}: no consecutive pairs of pure translations/rotations (steps with both m_trans and "
            f"m_rot non-zero are left out; see --trans-tol/--rot-tol)"
        )
    cap, finite = _finite_cap(table)
    single = _single_actions(table, kinds, params, cap, finite)
    total = len(idx)

    def prog(done: int, tot: int) -> None:
        if on_progress is not None:
            on_progress(done, tot)

    d_rev, n_nan = state_distance(table.state_after, table.state_before, idx + 1, idx, params.distance, cap=cap, finite=finite, on_progress=prog)
    p = vec[idx]
    q = vec[idx + 1]
    s = p + q
    d_act = np.abs(s[:, 0]) + np.abs(s[:, 1])  # d_act(0, p+q), Manhattan (§4.1.2)
    pc = nonzero_component(p, kinds[idx])
    qc = nonzero_component(q, kinds[idx + 1])
    # Each step's own effect d_rev(s_after, s_before): a pair in which p or q left the state
    # unchanged (e.g. both stalled against a wall) "returns" without undoing anything, so it
    # says nothing about reversal and is left out of the thresholds, rho, and the fit.
    d_step = np.full(len(table), np.nan)
    d_step[single.step] = single.d_rev
    scale = float(table.scale) if table.scale else 1.0
    manual = {SET_TT: params.eps_t, SET_RR: params.eps_r, SET_RTTR: params.eps_r}
    paper = {SET_TT: PAPER_EPS_T * scale, SET_RR: PAPER_EPS_R * scale, SET_RTTR: PAPER_EPS_R * scale}
    # Pass 1: per-kind thresholds from all pairs flag the steps without effect; pass 2 (below):
    # thresholds, rho and fits from the informative pairs only.
    step_null = np.zeros(len(table), dtype=bool)
    for code, kind in ((SET_TT, KIND_T), (SET_RR, KIND_R)):
        m = sets == code
        eps = _threshold(d_act[m], d_rev[m], manual[code], paper[code], params).value
        if math.isfinite(eps):
            step_null |= (kinds == kind) & (d_step < eps)
    informative = ~(step_null[idx] | step_null[idx + 1])
    identified = np.zeros(total, dtype=bool)
    results: dict[str, SetResult] = {}
    for code, name in enumerate(SETS):
        m = sets == code
        res, ident = _analyse_set(
            name, d_act[m], d_rev[m], pc[m], qc[m], informative[m], manual[code], paper[code], params
        )
        res = replace(res, n_null=int((m & ~informative).sum()))
        identified[np.flatnonzero(m)[ident]] = True
        results[name] = res
    rules: dict[str, LinearRule] = {}
    for name, key in (("TT", "translation"), ("RR", "rotation")):
        r = results[name]
        if r.rule and r.fit is not None:
            tol = r.threshold.tolerance
            rules[key] = LinearRule(r.fit.slope, r.fit.intercept, tol if math.isfinite(tol) else r.fit.residual_q95)
    rp = ReversePairs("continuous", rules=rules)
    empty = np.full(total, "", dtype=object)
    pairs = PairTable(idx, table.episode[idx], sets, p, q, empty, empty, d_act, d_rev, identified, informative)
    summary = {
        "mode": "continuous",
        "distance": params.distance,
        "d_act": "manhattan: |p_trans+q_trans| + |p_rot+q_rot|",
        "steps": len(table),
        "channels": table.n_channels,
        "scale": scale,
        "pairs_analysed": total,
        "pairs_left_out": int((~keep).sum()),
        "nan_cells": n_nan,
        "threshold_method": (
            f"noise floor: median + {params.floor_k:g}*1.4826*MAD of d_rev over the {params.floor_fraction:.0%} "
            f"(>= {params.floor_min}) pairs of each set with the smallest d_act(0, p+q)"
        ),
        "single_actions": single.summary,
        "sets": {name: r.to_dict() for name, r in results.items()},
        "rules": {name: r.words for name, r in results.items()},
        "reverse_pairs": rp.to_dict(),
    }
    return PairsResult("continuous", params.distance, pairs, single, results, rp, summary)


def analyse_discrete(table: StepTable, params: PairParams | None = None, *, source: str = "log") -> PairsResult:
    """Each discrete action's reverse: the q minimising median d_rev(p, q) / noise floor of p."""
    params = params or PairParams()
    params.validate()
    _check_table(table, source)
    aset = table.action_set
    if aset is None or (table.action_id < 0).all():
        raise PairsError(f"{source}: no discrete actions (action ids); use --mode continuous")
    names = aset.names
    na = len(names)
    idx = consecutive_pairs(table)
    idx = idx[(table.action_id[idx] >= 0) & (table.action_id[idx + 1] >= 0)]
    if len(idx) == 0:
        raise PairsError(f"{source}: no consecutive action pairs (every episode has a single step)")
    cap, finite = _finite_cap(table)
    steps = np.flatnonzero(table.action_id >= 0)
    d1, _ = state_distance(table.state_after, table.state_before, steps, steps, params.distance, cap=cap, finite=finite)
    d_rev, n_nan = state_distance(table.state_after, table.state_before, idx + 1, idx, params.distance, cap=cap, finite=finite)
    a_p, a_q = table.action_id[idx], table.action_id[idx + 1]
    floor = np.full(na, np.nan)
    for a in range(na):
        sel = d1[table.action_id[steps] == a]
        sel = sel[np.isfinite(sel)]
        if len(sel):
            floor[a] = float(np.median(sel))
    med = np.full((na, na), np.nan)
    count = np.zeros((na, na), dtype=np.int64)
    order = np.lexsort((a_q, a_p))
    code = a_p[order] * na + a_q[order]
    bounds = np.flatnonzero(np.diff(code)) + 1
    for grp in np.split(order, bounds):
        if len(grp) == 0:
            continue
        i, j = int(a_p[grp[0]]), int(a_q[grp[0]])
        vals = d_rev[grp]
        vals = vals[np.isfinite(vals)]
        count[i, j] = len(vals)
        if len(vals):
            med[i, j] = float(np.median(vals))
    with np.errstate(invalid="ignore", divide="ignore"):
        score = med / floor[:, None]
    reverse: dict[str, str] = {}
    per_action: dict[str, Any] = {}
    identified = np.zeros(len(idx), dtype=bool)
    for i, name in enumerate(names):
        cand = np.where((count[i] >= params.min_count) & np.isfinite(score[i]), score[i], np.inf)
        info: dict[str, Any] = {
            "n_single": int((table.action_id[steps] == i).sum()),
            "noise_floor": floor[i],
            "candidates": {
                names[j]: {"n": int(count[i, j]), "median_d_rev": med[i, j], "score": score[i, j]}
                for j in range(na)
                if count[i, j]
            },
        }
        ranked = np.argsort(cand, kind="stable")
        best = int(ranked[0]) if na else -1
        reason = ""
        if na == 0 or not np.isfinite(cand[best]):
            reason = f"no candidate with >= {params.min_count} pairs"
        elif cand[best] >= params.max_residual:
            reason = f"best candidate {names[best]} leaves {cand[best]:.2f} of the change (>= {params.max_residual})"
        else:
            xb = d_rev[(a_p == i) & (a_q == best)]
            xb = xb[np.isfinite(xb)]
            own = d1[table.action_id[steps] == i]
            own = own[np.isfinite(own)]
            p_own = float(stats.mannwhitneyu(xb, own, alternative="less").pvalue)
            info["pvalue_vs_single"] = p_own
            pval = 0.0
            if na > 1 and np.isfinite(cand[ranked[1]]):
                second = int(ranked[1])
                xs = d_rev[(a_p == i) & (a_q == second)]
                pval = float(stats.mannwhitneyu(xb, xs[np.isfinite(xs)], alternative="less").pvalue)
                info["runner_up"] = names[second]
            info["pvalue_vs_runner_up"] = pval
            if p_own >= params.alpha:
                reason = f"best candidate {names[best]} does not undo {name} significantly (p = {p_own:.3g})"
            elif pval >= params.alpha:
                reason = f"best candidate {names[best]} not separated from the runner-up (p = {pval:.3g})"
        if best >= 0 and np.isfinite(cand[best]):
            info["best"] = names[best]
            info["score"] = float(cand[best])
        if reason:
            info["reverse"] = None
            info["reason"] = reason
        else:
            reverse[name] = names[best]
            info["reverse"] = names[best]
            identified |= (a_p == i) & (a_q == best)
        per_action[name] = info
    rp = ReversePairs("discrete", reverse=reverse)
    single_kind = step_kinds(table.action_vec[steps], params.trans_tol, params.rot_tol)
    single = SingleResult(
        steps, single_kind, nonzero_component(table.action_vec[steps], single_kind), d1,
        {"per_action_noise_floor": {names[a]: floor[a] for a in range(na)}},
    )  # fmt: skip
    nm = np.array(names, dtype=object)
    s = table.action_vec[idx] + table.action_vec[idx + 1]
    pairs = PairTable(
        idx, table.episode[idx], np.full(len(idx), -2, dtype=np.int8), table.action_vec[idx], table.action_vec[idx + 1],
        nm[a_p], nm[a_q], np.abs(s[:, 0]) + np.abs(s[:, 1]), d_rev, identified, np.ones(len(idx), dtype=bool),
    )  # fmt: skip
    own = dict(aset.reverse)
    summary = {
        "mode": "discrete",
        "distance": params.distance,
        "steps": len(table),
        "channels": table.n_channels,
        "scale": float(table.scale),
        "pairs_analysed": len(idx),
        "nan_cells": n_nan,
        "method": (
            "reverse(p) = argmin_q median d_rev(s_final, s_init) over pairs (p, q) / median d_rev(s_after, "
            f"s_before) of p; accepted with >= {params.min_count} pairs, score < {params.max_residual}, "
            f"and d_rev below p's single-step change and below the runner-up (one-sided Mann-Whitney p < {params.alpha})"
        ),
        "actions": list(names),
        "median_d_rev": {names[i]: {names[j]: med[i, j] for j in range(na)} for i in range(na)},
        "per_action": per_action,
        "reverse": reverse,
        "log_reverse": own,
        "matches_log": (reverse == own) if own else None,
        "reverse_pairs": rp.to_dict(),
    }
    return PairsResult(
        "discrete", params.distance, pairs, single, {}, rp, summary, {"median": med, "count": count, "names": names, "single_ids": table.action_id[steps]},
    )


def identify_pairs(
    table: StepTable, params: PairParams | None = None, *, source: str = "log", on_progress: ProgressCallback | None = None
) -> PairsResult:
    """Run the analysis the log calls for (``params.mode``: auto, continuous or discrete)."""
    params = params or PairParams()
    params.validate()
    mode = params.mode
    if mode == "auto":
        mode = "discrete" if _is_discrete(table) else "continuous"
    if mode == "discrete":
        return analyse_discrete(table, params, source=source)
    return analyse_continuous(table, params, source=source, on_progress=on_progress)


__all__ = [
    "DISTANCES",
    "PAPER_EPS_R",
    "PAPER_EPS_T",
    "SETS",
    "Dependence",
    "LineFit",
    "PairParams",
    "PairTable",
    "PairsResult",
    "SetResult",
    "SingleResult",
    "Threshold",
    "analyse_continuous",
    "analyse_discrete",
    "consecutive_pairs",
    "fit_line",
    "identify_pairs",
    "noise_floor_threshold",
    "pair_sets",
    "spearman_ci",
    "state_distance",
    "step_kinds",
]
