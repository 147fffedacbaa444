"""Discrete action sets: each action's reverse, the q minimising median d_rev(p, q) / noise floor of p.

The method (:mod:`revtool.pairs`, "Discrete action sets"): scores against the noise floor of
p, accepted only when the reverse stands out against p's own change and the runner-up
(one-sided Mann-Whitney tests).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import stats

from revtool.core.distances import finite_cap
from revtool.core.errors import PairsError
from revtool.core.steptable import StepTable
from revtool.files.reverse_pairs import ReversePairs
from revtool.pairs.params import PairParams
from revtool.pairs.results import PairsResult, PairTable, SingleResult
from revtool.pairs.steps import check_table, consecutive_pairs, nonzero_component, state_distance, step_kinds


def analyse_discrete(table: StepTable, params: PairParams | None = None, *, source: str = "log") -> PairsResult:
    """Each discrete action's reverse: the q minimising median d_rev(p, q) / noise floor of p.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # discrete actions F, B, L, R with a logged reverse table
    >>> analyse_discrete(table).reverse_pairs.reverse  # B's reverse not separated in 300 steps
    {'F': 'B', 'L': 'R', 'R': 'L'}
    """
    params = params or PairParams()
    params.validate()
    check_table(table, source)
    aset = table.action_set
    if aset is None or (table.action_id < 0).all():
        raise PairsError(f"{source}: no discrete actions (action ids); use --mode continuous")
    names = aset.names
    na = len(names)
    idx = consecutive_pairs(table)
    idx = idx[(table.action_id[idx] >= 0) & (table.action_id[idx + 1] >= 0)]
    if len(idx) == 0:
        raise PairsError(f"{source}: no consecutive action pairs (every episode has a single step)")
    cap, finite = finite_cap(table.state_before, table.state_after)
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


__all__ = ["analyse_discrete"]
