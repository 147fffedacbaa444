"""Channel relevance: per-channel weights learned from the reversibilities (thesis §6.2,
"dropping irrelevant channels"; docs/evaluate.md, issue 14).

The noise-aware predictor (:func:`.thresholds.noise_weights`) scales every channel by its
noise after an undo, but a channel can be quiet and still carry nothing about failures (a
beam that points away from every wall). This predictor asks the log which channels tell
a failed undo from one that held, self-supervised (no collision label is read):

1. split the reversibilities into *failed* and *held* with the noise-aware distance and
   its automatic ε_rev (:func:`.thresholds.auto_eps_rev`): ``d_rev > ε_rev`` failed;
2. per channel c, the relevance ``r_c = max(0, 2·AUC_c − 1)``, where ``AUC_c`` is the
   probability that a failed undo's ``|s_final,c − s_init,c|`` exceeds a held one's
   (Mann–Whitney, ties half): 0 for a channel that does not separate them, 1 for one that
   separates them perfectly;
3. weight ``w_c = r_c / σ_c`` (σ_c the noise of :func:`.thresholds.noise_weights`); channels
   with ``r_c = 0`` are dropped (weight 0).

When the split has no failed (or no held) reversibility, there is nothing to learn the
relevance from and the weights are the noise-aware ones (``info["method"]`` says so).
The distance is then the scaled Euclidean distance with those weights, so a model learned
with ``--predictor relevance`` saves, exports and runs in the numpy runtime like any
``scaled`` model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from revtool.core.distances import Distance
from revtool.core.errors import ModelError
from revtool.reversibility.memory import Reversibilities
from revtool.reversibility.thresholds import auto_eps_rev, noise_weights


def separation(x_failed: np.ndarray, x_held: np.ndarray) -> np.ndarray:
    """Per column: P(a failed value > a held value) + ½ P(equal) (the Mann–Whitney AUC).

    >>> separation(np.array([[3.0, 1.0], [4.0, 0.0]]), np.array([[1.0, 1.0], [2.0, 0.0]])).tolist()
    [1.0, 0.5]
    """
    f, h = np.asarray(x_failed, np.float64), np.asarray(x_held, np.float64)
    both = np.concatenate([f, h])
    # average ranks per column (ties share their mean rank)
    order = np.argsort(both, axis=0, kind="stable")
    sorted_vals = np.take_along_axis(both, order, axis=0)
    ranks = np.empty_like(both)
    n = len(both)
    for c in range(both.shape[1]):
        v = sorted_vals[:, c]
        start = np.flatnonzero(np.r_[True, v[1:] != v[:-1]])
        end = np.r_[start[1:], n]
        mean_rank = (start + end + 1) / 2.0  # 1-based ranks start+1 .. end
        ranks[order[:, c], c] = np.repeat(mean_rank, end - start)
    nf, nh = len(f), len(h)
    u = ranks[:nf].sum(axis=0) - nf * (nf + 1) / 2.0
    return np.asarray(u / (nf * nh))


def relevance_weights(rev: Reversibilities) -> tuple[np.ndarray, dict[str, Any]]:
    """``(weights, how they were chosen)`` of the relevance predictor (module docstring).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> from revtool.reversibility.memory import extract
    >>> table = khepera_like(600, seed=1)
    >>> w, info = relevance_weights(extract(table, table.action_set.reverse_ids()))
    >>> info["failed"], info["held"], len(info["dropped_channels"]) < len(w)
    (52, 228, True)
    """
    noise_w, noise_info = noise_weights(rev)
    d_rev = Distance("scaled", noise_w).rowwise(rev.s_final, rev.s_init)
    eps, _ = auto_eps_rev(d_rev)
    failed = d_rev > eps
    nf, nh = int(failed.sum()), int((~failed).sum())
    if nf == 0 or nh == 0:
        return noise_w, {**noise_info, "method": "noise-aware weights (no failed/held split to learn relevance from)",
                         "failed": nf, "held": nh}
    diff = np.abs(rev.s_final - rev.s_init)
    auc = separation(diff[failed], diff[~failed])
    r = np.clip(2.0 * auc - 1.0, 0.0, None)
    w = np.where(noise_w > 0, r * noise_w, 0.0)
    if not np.any(w > 0):
        raise ModelError(f"relevance predictor: no state channel separates the {nf} failed from the {nh} held undos")
    return w, {"method": "relevance max(0, 2*AUC-1) of |s_final - s_init| (failed vs held undos, noise-aware split) "
                         "/ channel noise; irrelevant channels dropped",
               "failed": nf, "held": nh, "relevance": [round(float(x), 4) for x in r],
               "dropped_channels": [int(i) for i in np.flatnonzero(w <= 0)]}


__all__ = ["relevance_weights", "separation"]
