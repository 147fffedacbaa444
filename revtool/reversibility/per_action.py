"""Per-action thresholds: ε_rev and ε_orig chosen per action from that action's own
reversibilities (docs/evaluate.md, issue 14).

The faithful model uses one ε_rev and one ε_orig for every action, but a rotation's undo
differs from a translation's: a rotation in place rarely fails, and when the robot
touches a wall the failed-undo distances of "forward" are of another size than those of
"turn left". Here the two-mode split of :func:`.thresholds.auto_eps_rev` runs on each
action's own ``d_rev``, and :func:`.thresholds.auto_eps_orig` on each action's own
reversibilities; an action with fewer than :data:`MIN_REVERSIBILITIES` reversibilities
keeps the global (all-action) thresholds. An action whose own ``d_rev`` has no second mode
— Otsu's separability η below :data:`MIN_SEPARABILITY` — keeps the global ε_rev: a split of
one mode cuts through the undo noise (on a Khepera-like log the rotations, which rarely
fail, have η ≈ 0.65–0.69 against 0.92–0.93 for the translations, and their own cut flagged
60 % of their undos as failed). With ``unimodal="robust"`` (the ``per-action-robust``
evaluation method) such an action gets a robust cut of its own noise instead, never below
the global ε_rev: ``max(global ε_rev, median + ROBUST_K · 1.4826 · MAD)`` of its d_rev — a
one-mode d_rev is mostly undos that held (noise), and a cut inside that mode flags noise:
on l-arena-v1 (3 % rotation noise, 12 beams to 1.5 m; pre-loaded, seed 1) the global ε_rev
is 74.8 mm and the rotations' robust cuts 156 / 163 mm, and over 5 seeds the free
rotations' false alarms fall from 56-58 % to 6-11 % (benchmarks/compare_methods.py --noise-ablation).
Distance, ranking, weights, the online
availability rule and the engine are the faithful model's; only the thresholds differ,
and they are always ``auto`` (given numbers are global by definition). Self-supervised:
no collision label is read.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from revtool.reversibility.engine import run_engine
from revtool.reversibility.memory import AssessmentMemory, Reversibilities
from revtool.reversibility.params import Resolved, ReversibilityParams
from revtool.reversibility.thresholds import auto_eps_orig, auto_eps_rev

MIN_REVERSIBILITIES = 10  # fewer reversibilities of an action: it keeps the global thresholds
MIN_SEPARABILITY = 0.8  # an action's own ε_rev only where its d_rev has two clear modes
UNIMODAL_RULES = ("global", "robust")  # what an action without a second mode gets (module docstring)
ROBUST_K = 3.0  # the robust cut: median + 3 robust standard deviations (1.4826 MAD), the usual outlier rule


def robust_noise_cut(d_rev: np.ndarray) -> float:
    """``median + ROBUST_K · 1.4826 · MAD`` of one action's d_rev: the top of its undo noise.

    >>> robust_noise_cut(np.array([1.0, 2.0, 3.0, 4.0, 100.0]))  # median 3, MAD 1
    7.4478
    """
    med = float(np.median(d_rev))
    return med + ROBUST_K * 1.4826 * float(np.median(np.abs(d_rev - med)))


def per_action_resolved(rev: Reversibilities, overall: Resolved, n_actions: int,
                        unimodal: str = "global") -> list[Resolved]:
    """One :class:`Resolved` per action id: that action's ``auto`` thresholds in ``overall``'s distance
    (``unimodal``: the rule for an action whose d_rev has no second mode, one of :data:`UNIMODAL_RULES`)."""
    if unimodal not in UNIMODAL_RULES:
        raise ValueError(f"unimodal: one of {', '.join(UNIMODAL_RULES)}, got {unimodal!r}")
    d_rev = rev.reversal_distances(overall.dist)
    out = []
    for a in range(n_actions):
        idx = np.flatnonzero(rev.a_fwd == a)
        if len(idx) < MIN_REVERSIBILITIES:
            out.append(replace(overall, thresholds={"source": f"global ({len(idx)} reversibilities)"}))
            continue
        eps_rev, how_rev = auto_eps_rev(d_rev[idx])
        if how_rev.get("separability", 0.0) < MIN_SEPARABILITY:
            why = f"own separability {how_rev.get('separability', 0.0)} < {MIN_SEPARABILITY}"
            eps_rev = overall.eps_rev
            how_rev = {"method": f"global ({why})"}
            if unimodal == "robust":
                cut = robust_noise_cut(d_rev[idx])
                eps_rev = max(overall.eps_rev, cut)
                how_rev = {"method": f"robust noise cut, not below the global ε_rev ({why})", "cut": cut,
                           "global": overall.eps_rev}
        eps_orig, how_orig = auto_eps_orig(rev.select(idx), overall.dist)
        out.append(Resolved(overall.dist, eps_orig, eps_rev, overall.power,
                            {"source": f"own ({len(idx)} reversibilities)", "eps_rev": {"value": eps_rev, **how_rev},
                             "eps_orig": {"value": eps_orig, **how_orig}}))
    return out


def with_per_action(rev: Reversibilities, overall: Resolved, names: tuple[str, ...], unimodal: str = "global") -> Resolved:
    """``overall`` with the per-action thresholds of :func:`per_action_resolved` (its
    ``eps_*_per_action`` arrays by action id, ``thresholds["per_action"]`` by action name: how
    each was chosen) — what a per-action model holds and the online pass runs."""
    per = per_action_resolved(rev, overall, len(names), unimodal)
    info = {names[a]: {"eps_rev": {"value": r.eps_rev, **{k: v for k, v in r.thresholds.get("eps_rev", {}).items()
                                                          if k != "value"}},
                       "eps_orig": {"value": r.eps_orig}, "source": r.thresholds.get("source")}
            for a, r in enumerate(per)}
    return replace(overall, thresholds={**overall.thresholds, "per_action": info},
                   eps_orig_per_action=np.array([r.eps_orig for r in per], dtype=np.float64),
                   eps_rev_per_action=np.array([r.eps_rev for r in per], dtype=np.float64))


def assess_per_action(memory: AssessmentMemory, states: np.ndarray, actions: np.ndarray, times: np.ndarray,
                      resolved: Resolved, params: ReversibilityParams, *, exact: bool = False,
                      on_progress: Callable[[int, int], None] | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`.engine.run_engine` per action with that action's thresholds (``resolved``'s
    per-action arrays; without them the one pair): ``(v_rev, prediction, n_selected,
    n_selected_exact)``; action id -1 = no prediction."""
    n = len(actions)
    v, pred = np.full(n, np.nan), np.full(n, -1, np.int8)
    nsel, nx = np.zeros(n, np.int64), np.ones(n, bool)
    done = 0
    for a in np.unique(actions[actions >= 0]).tolist():
        rows = np.flatnonzero(actions == a)
        one = replace(resolved, eps_orig=resolved.eps_orig_of(a), eps_rev=resolved.eps_rev_of(a),
                      eps_orig_per_action=None, eps_rev_per_action=None)
        va, pa, na, xa, _ = run_engine(memory, states[rows], actions[rows], times[rows], one, params, exact=exact)
        v[rows], pred[rows], nsel[rows], nx[rows] = va, pa, na, xa
        done += len(rows)
        if on_progress is not None:
            on_progress(done, n)
    return v, pred, nsel, nx


__all__ = ["MIN_REVERSIBILITIES", "MIN_SEPARABILITY", "ROBUST_K", "UNIMODAL_RULES", "assess_per_action",
           "per_action_resolved", "robust_noise_cut", "with_per_action"]
