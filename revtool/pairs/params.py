"""Names and parameters of the reverse-pair analysis (no scipy here: the CLI's ``--help`` reads them)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from revtool.core.distances import PAIR_DISTANCES
from revtool.core.epsilon import parse_eps
from revtool.core.errors import PairsError

ProgressCallback = Callable[[int, int], None]

DISTANCES = PAIR_DISTANCES
MODES = ("auto", "continuous", "discrete")
SETS = ("TT", "RR", "RT-TR")
KIND_NONE, KIND_T, KIND_R = 0, 1, 2
SET_TT, SET_RR, SET_RTTR, SET_OTHER = 0, 1, 2, -1

# The thesis' thresholds (§4.1.2), chosen by eye on readings in metres.
PAPER_EPS_T = 10.0
PAPER_EPS_R = 100.0


@dataclass(frozen=True)
class PairParams:
    """Parameters of the analysis (defaults: the documented method of the module docstring).

    >>> PairParams(eps_t=10, eps_r=100).validate()  # the thesis' by-eye thresholds
    >>> PairParams(distance="cosine").validate()
    Traceback (most recent call last):
    ...
    revtool.core.errors.PairsError: --distance: unknown distance 'cosine' (choose from manhattan, euclidean, sqeuclidean, chebyshev)
    """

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
            if v is not None:  # None: automatic
                parse_eps(v, f"--{name.replace('_', '-')}", PairsError)
        for name in ("trans_tol", "rot_tol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise PairsError(f"--{name.replace('_', '-')}: must be >= 0, got {v}")
        if not 0 < self.floor_fraction < 1:
            raise PairsError(f"floor_fraction must be in (0, 1), got {self.floor_fraction}")
        if not 0 < self.confidence < 1:
            raise PairsError(f"confidence must be in (0, 1), got {self.confidence}")


__all__ = ["DISTANCES", "KIND_NONE", "KIND_R", "KIND_T", "MODES", "PAPER_EPS_R", "PAPER_EPS_T", "SETS", "SET_OTHER",
           "SET_RR", "SET_RTTR", "SET_TT", "PairParams", "ProgressCallback"]
