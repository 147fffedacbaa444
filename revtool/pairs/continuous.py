"""Continuous actions (thesis §4.1.2, Figs. 4.7-4.10): single actions, TT/RR/RT-TR pairs, rules.

Steps 1-4 of :mod:`revtool.pairs`: d_rev of single actions against their non-zero component,
d_rev of consecutive pairs against d_act(0, p + q), the noise-floor threshold per set, and
the rule ``q = slope·p + intercept`` where the dependence is strong.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from revtool.core.distances import finite_cap
from revtool.core.errors import PairsError
from revtool.core.steptable import StepTable
from revtool.files.reverse_pairs import LinearRule, ReversePairs
from revtool.pairs.params import (
    KIND_NONE,
    KIND_R,
    KIND_T,
    PAPER_EPS_R,
    PAPER_EPS_T,
    SET_OTHER,
    SET_RR,
    SET_RTTR,
    SET_TT,
    SETS,
    PairParams,
    ProgressCallback,
)
from revtool.pairs.results import PairsResult, PairTable, SetResult, SingleResult
from revtool.pairs.statistics import LineFit, Threshold, fit_line, noise_floor_threshold, spearman_ci
from revtool.pairs.steps import check_table, consecutive_pairs, nonzero_component, pair_sets, state_distance, step_kinds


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
    """Single-action and TT/RR/RT-TR pair analysis of continuous actions (module docstring).

    >>> import shutil, tempfile, pathlib, sim_logger
    >>> from revtool.logs import read_steps
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "room.mcap"
    >>> _ = sim_logger.run("scitos-room-v1", "continuous", 80, 1, log)  # 421-beam scans, continuous actions
    >>> table = read_steps([log])
    >>> tt = analyse_continuous(table).sets["TT"]
    >>> tt.threshold.method, round(tt.threshold.value), tt.rule  # 80 steps: too few for a rule
    ('noise-floor', 144, False)
    >>> shutil.rmtree(log.parent)
    """
    params = params or PairParams()
    params.validate()
    check_table(table, source)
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
        n_t, n_r = int((kinds == KIND_T).sum()), int((kinds == KIND_R).sum())
        raise PairsError(
            f"{source}: no consecutive pairs of pure translations/rotations in {len(table)} steps ({n_t} pure "
            f"translations, {n_r} pure rotations, {len(table) - n_t - n_r} with both m_trans and m_rot non-zero, "
            "e.g. arcs, which are left out; see --trans-tol/--rot-tol)"
        )
    cap, finite = finite_cap(table.state_before, table.state_after)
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


__all__ = ["analyse_continuous"]
