"""What the pair analysis returns: per-set results, single actions, the table of analysed pairs."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from revtool.files.reverse_pairs import ReversePairs
from revtool.pairs.statistics import Dependence, LineFit, Threshold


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


__all__ = ["PairTable", "PairsResult", "SetResult", "SingleResult"]
