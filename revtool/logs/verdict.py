"""Can this log train a reversibility model? Reversal counts and a one-line verdict (docs/logs.md).

The model learns from *reversals*: a step followed, in the same episode, by its reverse
action (thesis §3.3.1: a reversibility ``(s_init, a_fwd, s_interim, a_rev, s_final)``).

- ``reversals`` per action pair ``p->q``: consecutive steps whose actions are a reverse
  pair of the table's action set (the log's own pairs, a ``[snap]`` set's, or the ones the
  automatic action set's analysis found);
- ``candidates`` per action pair: consecutive steps whose motions cancel, whatever the
  action set says: ``|p + q| <= CANCEL x (|p| + |q|) / 2`` in units of each component's
  95th-percentile magnitude — what a reverse-pair analysis could work with.

Verdict: **enough to learn** with at least ``MIN_REVERSALS`` reversals (the automatic
thresholds need two per action and the model rarely predicts with fewer than a few dozen);
otherwise **too few**, with the count and what to record instead.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from revtool.core.steptable import StepTable

MIN_REVERSALS = 20
CANCEL = 0.25
RECORD = ("record the pairs pattern: an action, then the same motion backwards (forward then backward by the "
          "same distance, left then right by the same angle), then a random action, with a short stop between "
          "actions")  # fmt: skip


def _names(table: StepTable) -> np.ndarray:
    names = table.action_names()
    if table.action_set is None:
        return np.array(["?"] * len(table), dtype=object)
    return names


def reversal_counts(table: StepTable) -> dict[str, Any]:
    """``{"reversals": {pair: n}, "candidates": {pair: n}, "total", "candidates_total", "pairs"}``."""
    n = len(table)
    same = table.episode[1:] == table.episode[:-1] if n > 1 else np.zeros(0, bool)
    i = np.flatnonzero(same)
    names = _names(table)
    rev: Counter[str] = Counter()
    pairs: dict[str, str] = {}
    if table.action_set is not None and len(i):
        rid = table.action_set.reverse_ids()
        a, b = table.action_id[i], table.action_id[i + 1]
        ok = (a >= 0) & (b >= 0)
        hit = ok & (rid[np.clip(a, 0, None)] == b)
        rev.update(f"{names[k]}->{names[k + 1]}" for k in i[hit])
        pairs = dict(table.action_set.reverse)
    cand: Counter[str] = Counter()
    if len(i):
        vec = table.action_vec
        scale = np.quantile(np.abs(vec), 0.95, axis=0) if n else np.ones(2)
        scale = np.where(scale > 0, scale, 1.0)
        p, q = vec[i] / scale, vec[i + 1] / scale
        size = 0.5 * (np.abs(p).sum(axis=1) + np.abs(q).sum(axis=1))
        cancel = (np.abs(p + q).sum(axis=1) <= CANCEL * size) & (size > 0)
        cand.update(f"{names[k]}->{names[k + 1]}" for k in i[cancel])
    return {
        "reversals": dict(sorted(rev.items())), "total": int(sum(rev.values())),
        "candidates": dict(sorted(cand.items())), "candidates_total": int(sum(cand.values())),
        "pairs": pairs, "steps": n,
    }  # fmt: skip


def verdict(table: StepTable) -> dict[str, Any]:
    """Reversal counts plus ``learnable`` and a one-line ``line`` (module docstring)."""
    c = reversal_counts(table)
    n, total = c["steps"], c["total"]
    per = ", ".join(f"{k} {v}" for k, v in c["reversals"].items())
    if table.action_set is None:
        why = (table.meta.get("auto_actions") or {}).get("reason") or "the steps have no discrete actions"
        line = f"too few to learn: no action set ({why}); {c['candidates_total']} reversal candidates in {n} steps — {RECORD}"
        return {**c, "learnable": False, "line": line}
    if not c["pairs"]:
        line = (f"too few to learn: 0 reversals in {n} steps — no reverse pairs among the actions "
                f"({c['candidates_total']} consecutive steps whose motions cancel); {RECORD}")  # fmt: skip
        return {**c, "learnable": False, "line": line}
    if total >= MIN_REVERSALS:
        return {**c, "learnable": True, "line": f"enough to learn: {total} reversals in {n} steps ({per})"}
    if total == 0:
        pairs = ", ".join(f"{a}->{b}" for a, b in c["pairs"].items())
        line = f"too few to learn: 0 reversals in {n} steps (no step is followed by its reverse; pairs {pairs}); {RECORD}"
    else:
        line = f"too few to learn: {total} reversals in {n} steps ({per}), need {MIN_REVERSALS}; {RECORD}"
    return {**c, "learnable": False, "line": line}


__all__ = ["CANCEL", "MIN_REVERSALS", "RECORD", "reversal_counts", "verdict"]
