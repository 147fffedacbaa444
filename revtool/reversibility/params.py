"""Parameters of the world-model-free model and their resolution against a log."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from revtool.core.assess_core import threshold_of
from revtool.core.distances import MODEL_DISTANCES, Distance
from revtool.core.epsilon import parse_eps
from revtool.core.errors import UsageError
from revtool.files.modelkinds import ENGINES, PER_ACTION_PREDICTORS, PREDICTORS, RECOMMENDED_PREDICTOR
from revtool.reversibility import thresholds as th
from revtool.reversibility.memory import Reversibilities
from revtool.reversibility.relevance import relevance_weights

# The choice lists live once, in revtool.files.modelkinds (numpy-only: the runtime validates files with them):
# PREDICTORS — what ReversibilityParams.predictor / learn --predictor take; ENGINES — how v_rev is computed
# (ReversibilityParams.method: the fast exact pass or the naive reference); PER_ACTION_PREDICTORS — the
# predictors with per-action thresholds and their one-mode rule (revtool.reversibility.per_action);
# RECOMMENDED_PREDICTOR — the assessor docs/evaluate.md "Recommended assessor" chose by evidence.


@dataclass(frozen=True)
class ReversibilityParams:
    """How to learn and assess (docs/design.md, 'Reversibility'). Thresholds are in the units of the distance.

    - ``eps_orig`` / ``eps_rev``: ``"auto"`` (see :mod:`.thresholds`) or a number.
    - ``distance``: d_orig = d_rev, one of euclidean, sqeuclidean, manhattan, scaled.
    - ``predictor``: ``faithful`` (the thesis' algorithm with ``distance``) or
      ``noise-aware`` (thesis §6.2: scaled distance with per-channel noise weights,
      constant channels dropped; see :func:`.thresholds.noise_weights`) or ``relevance``
      (the noise weights times each channel's relevance for telling failed from held
      undos, irrelevant channels dropped; :mod:`.relevance`).
    - ``exact``: compute every ``v_rev`` as the full weighted sum (slower); otherwise
      ``v_rev`` is certified within a bound and every *decision* is still exact.
    - ``method``: the engine, ``fast`` (:mod:`.fast` via :mod:`.online`) or ``naive`` (the
      brute-force reference, :mod:`.naive`); see :data:`ENGINES`.
    - ``power``: rank weight exponent (1/i^power; 3 in the thesis).
    - ``k``: nearest neighbours per query in the fast pass's first level (it asks the
      tree for k + 2; the unknown tail weighs ≤ ~1/(2k²)). Larger k: tighter ``v_rev``
      bound, slower; decisions are exact for every k.
    - ``weights``: per-channel weights for ``distance="scaled"`` (None: 1/std per channel).

    >>> p = ReversibilityParams(eps_orig=11000, eps_rev=10000, distance="sqeuclidean")  # the paper's
    >>> p.eps_orig, p.eps_rev, p.predictor, p.method
    (11000.0, 10000.0, 'faithful', 'fast')
    """

    eps_orig: float | str = "auto"
    eps_rev: float | str = "auto"
    distance: str = "euclidean"
    predictor: str = "faithful"
    exact: bool = False
    method: str = "fast"
    power: float = 3.0
    k: int = 6
    weights: tuple[float, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "eps_orig", parse_eps(self.eps_orig, "eps_orig"))
        object.__setattr__(self, "eps_rev", parse_eps(self.eps_rev, "eps_rev"))
        if self.distance not in MODEL_DISTANCES:
            raise UsageError(f"distance: unknown distance {self.distance!r} (choose from {', '.join(MODEL_DISTANCES)})")
        if self.predictor not in PREDICTORS:
            raise UsageError(f"predictor: unknown predictor {self.predictor!r} (choose from {', '.join(PREDICTORS)})")
        if self.predictor in PER_ACTION_PREDICTORS and (self.eps_orig != "auto" or self.eps_rev != "auto"):
            raise UsageError(f"predictor {self.predictor}: thresholds are chosen per action (eps_orig and eps_rev "
                             "must be 'auto'; given numbers are global: use predictor 'faithful')")
        if self.method not in ENGINES:
            raise UsageError(f"method: unknown engine {self.method!r} (choose from {', '.join(ENGINES)})")
        if not np.isfinite(self.power) or self.power <= 0:
            raise UsageError(f"power: expected a positive number, got {self.power!r}")
        if int(self.k) < 1:
            raise UsageError(f"k: expected a positive integer, got {self.k!r}")
        if self.weights is not None:
            object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["weights"] = list(self.weights) if self.weights is not None else None
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ReversibilityParams:
        # Model files of the first milestone also hold "scale": the reading layer applies
        # it now (the model's own ``scale`` says what its states are); it is ignored here.
        known = {f for f in cls.__dataclass_fields__}
        kw = {k: v for k, v in data.items() if k in known}
        if kw.get("weights") is not None:
            kw["weights"] = tuple(kw["weights"])
        return cls(**kw)


RECOMMENDED_EVALUATE: tuple[str, dict[str, str]] = (
    "per-action-thresholds", {"unimodal": PER_ACTION_PREDICTORS[RECOMMENDED_PREDICTOR]})
"""The ``revtool evaluate`` method and method options that run the recommended assessor
(``--methods per-action-thresholds --unimodal robust``; ``EvaluateOptions(methods=(...,
name), options=opts)``, ``MethodContext(options=opts)``): the same decisions as the model
``learn --predictor RECOMMENDED_PREDICTOR`` saves (tests/test_recommended_assessor.py)."""


def recommended_params(**kwargs: Any) -> ReversibilityParams:
    """The parameters of the recommended assessor (:data:`RECOMMENDED_PREDICTOR`, docs/evaluate.md
    "Recommended assessor"), other fields as given: ``learn_model(logs, recommended_params())``
    learns what ``revtool learn --predictor per-action-robust`` saves.

    >>> recommended_params().predictor
    'per-action-robust'
    """
    return ReversibilityParams(**{**kwargs, "predictor": RECOMMENDED_PREDICTOR})


@dataclass(frozen=True, eq=False)
class Resolved:
    """Parameters made concrete for one memory: the distance object and numeric thresholds."""

    dist: Distance
    eps_orig: float
    eps_rev: float
    power: float
    thresholds: dict[str, Any]
    eps_orig_per_action: np.ndarray | None = None  # (n_actions,): the per-action predictors' thresholds
    eps_rev_per_action: np.ndarray | None = None

    def eps_orig_of(self, a: int) -> float:
        """ε_orig of action id ``a`` (the per-action one where there are some)."""
        return threshold_of(self.eps_orig_per_action, self.eps_orig, a)

    def eps_rev_of(self, a: int) -> float:
        """ε_rev of action id ``a`` (the per-action one where there are some)."""
        return threshold_of(self.eps_rev_per_action, self.eps_rev, a)


def std_weights(states: np.ndarray) -> np.ndarray:
    sd = np.std(states, axis=0) if len(states) else np.ones(states.shape[1])
    return np.where(sd > 0, 1.0 / np.where(sd > 0, sd, 1.0), 0.0)


def make_distance(params: ReversibilityParams, rev: Reversibilities) -> tuple[Distance, dict[str, Any]]:
    n = rev.n_channels
    if params.predictor == "noise-aware":
        w, info = th.noise_weights(rev)
        return Distance("scaled", w), {"distance": "scaled", "weights": info}
    if params.predictor == "relevance":
        w, info = relevance_weights(rev)
        return Distance("scaled", w), {"distance": "scaled", "weights": info}
    if params.distance == "scaled":
        if params.weights is not None:
            if len(params.weights) != n:
                raise UsageError(f"weights: {len(params.weights)} weights for {n} state channels")
            return Distance("scaled", np.asarray(params.weights)), {"distance": "scaled", "weights": {"method": "given"}}
        return Distance("scaled", std_weights(rev.s_init)), {"distance": "scaled", "weights": {"method": "1/std of s_init per channel"}}
    return Distance(params.distance), {"distance": params.distance}


def resolve(params: ReversibilityParams, rev: Reversibilities, dist: Distance | None = None,
            dist_info: dict[str, Any] | None = None, d_rev: np.ndarray | None = None) -> Resolved:
    """Choose the distance and the thresholds (``auto`` from ``rev`` alone)."""
    if dist is None:
        dist, dist_info = make_distance(params, rev)
    if d_rev is None:
        d_rev = rev.reversal_distances(dist)
    info: dict[str, Any] = {**(dist_info or {"distance": dist.name})}
    if params.eps_rev == "auto":
        eps_rev, meta = th.auto_eps_rev(d_rev)
    else:
        eps_rev, meta = float(params.eps_rev), {"method": "given"}
    info["eps_rev"] = {"value": eps_rev, **meta}
    if params.eps_orig == "auto":
        eps_orig, meta = th.auto_eps_orig(rev, dist)
    else:
        eps_orig, meta = float(params.eps_orig), {"method": "given"}
    info["eps_orig"] = {"value": eps_orig, **meta}
    return Resolved(dist, float(eps_orig), float(eps_rev), float(params.power), info)


__all__ = ["ENGINES", "PER_ACTION_PREDICTORS", "PREDICTORS", "RECOMMENDED_EVALUATE", "RECOMMENDED_PREDICTOR", "Resolved", "ReversibilityParams", "make_distance", "recommended_params", "resolve",
           "std_weights"]
