"""A scikit-learn estimator on arrays (docs/learn.md): ``ReversibilityEstimator``.

Samples are reversibilities, one row each: ``X = [s_init | d_rev | a_fwd]`` (D state
columns, then the observed reversal distance ``d_rev(s_init, s_final)`` in the units of the
thresholds, then the forward action id, integer ≥ 0). ``action_column=True`` is the default
of both the estimator and ``reversibility_arrays`` (Fig. 4.3 selects reversibilities of the
assessed action); ``action_column=False`` on both drops the last column (every row one
action). An X without the action column given to a default estimator is rejected (its last
column, d_rev, is no action id). ``fit`` stores them (the model is model-free and never sees collision
labels; ``y`` is accepted and ignored). ``predict(X)`` assesses the state ``X[:, :D]``
(and action) of each row against the fitted reversibilities: 1 irreversible,
0 reversible, -1 no prediction; the ``d_rev`` column is not used by predict (it exists so
fit and predict share one layout). ``predict_irreversibility`` gives ``v_rev``.
The estimator's ``distance`` is d_orig; d_rev is whatever the column holds
(``reversibility_arrays(table, distance=...)`` computes it).

``score(X, y)`` is the thesis' success rate: ``y`` = collision of each row's forward
step, a prediction counts as right when ``(prediction == 1) == y`` and "no prediction"
counts as wrong (App. B §3.6). ``GridSearchCV(ReversibilityEstimator(), {"eps_orig": [...],
"eps_rev": [...]}, cv=...)`` uses this scorer by default; ``success_rate_scorer`` is the
same as an explicit ``scoring=`` callable.

``reversibility_arrays(table)`` turns a step table into ``(X, y)`` in this layout.

For ranking metrics the estimator has ``decision_function`` (``v_rev − ε_rev``; rows
without a prediction score ``−ε_rev``) and ``classes_ = [0, 1]`` (no collision, collision),
so ``GridSearchCV(..., scoring="roc_auc")`` and ``"average_precision"`` work.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted, validate_data

from revtool.distances import Distance
from revtool.errors import RevtoolError
from revtool.reversibility.fast import fast_assess
from revtool.reversibility.memory import AssessmentMemory, Reversibilities, extract
from revtool.reversibility.params import ReversibilityParams, resolve
from revtool.steptable import StepTable

FAR_FUTURE = np.iinfo(np.int64).max


def reversibility_arrays(table: StepTable, reverse_ids: np.ndarray | None = None, *, distance: str = "euclidean",
                         action_column: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(X, y)``: reversibilities of ``table`` as estimator rows, y = collision of the forward step.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> X, y = reversibility_arrays(table)  # one row per reversibility: s_init, d_rev, action id
    >>> X.shape, y[:4].tolist()
    ((144, 10), [False, False, False, True])
    """
    rid = table.action_set.reverse_ids() if reverse_ids is None and table.action_set else reverse_ids
    rev = extract(table, np.asarray(rid))
    d_rev = Distance(distance).rowwise(rev.s_final, rev.s_init)
    cols = [rev.s_init, d_rev[:, None]] + ([rev.a_fwd[:, None].astype(np.float64)] if action_column else [])
    return np.hstack(cols), table.collision[rev.step]


class ReversibilityEstimator(BaseEstimator):  # type: ignore[misc]  # scikit-learn ships no annotations
    """The world-model-free reversibility model as a scikit-learn estimator (see the module).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> X, y = reversibility_arrays(table)
    >>> est = ReversibilityEstimator(action_column=True).fit(X)
    >>> est.predict(X[:6]).tolist(), round(est.score(X, y), 3)
    ([0, 0, 0, 1, 0, 0], 0.799)
    """

    def __init__(self, eps_orig: float | str = "auto", eps_rev: float | str = "auto", distance: str = "euclidean",
                 predictor: str = "faithful", power: float = 3.0, action_column: bool = True, k: int = 6) -> None:
        self.eps_orig = eps_orig
        self.eps_rev = eps_rev
        self.distance = distance
        self.predictor = predictor
        self.power = power
        self.action_column = action_column
        self.k = k

    def _split(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.action_column:
            a = X[:, -1]
            if np.any(a < 0) or np.any(a != np.round(a)):
                raise ValueError("the action column (last) must hold integer action ids >= 0: X must be "
                                 "[s_init | d_rev | action id] as reversibility_arrays(table) makes it "
                                 "(without an action column: action_column=False on both)")
            return X[:, :-1], a.astype(np.int64)
        return X, np.zeros(len(X), dtype=np.int64)

    def fit(self, X: Any, y: Any = None) -> ReversibilityEstimator:
        X = validate_data(self, X, dtype=np.float64, ensure_min_samples=2)
        S, a = self._split(X)
        if S.shape[1] < 2:
            raise ValueError(f"X must be [s_init | d_rev] with at least 2 columns; got {S.shape[1]} feature(s)")
        d = S.shape[1] - 1
        try:
            self.params_ = ReversibilityParams(eps_orig=self.eps_orig, eps_rev=self.eps_rev, distance=self.distance,
                                               predictor=self.predictor, power=self.power, k=self.k)
        except RevtoolError as err:
            raise ValueError(str(err)) from err
        n = len(S)
        d_rev = S[:, d].copy()
        s_init = S[:, :d]
        # s_final is not known from the row; thresholds and noise weights only need d_rev
        # and s_init (the noise-aware weights use s_init's spread and the d_rev column).
        rev = Reversibilities(s_init, s_init.copy(), s_init.copy(), a, np.full(n, -1, np.int64), np.arange(n),
                              np.zeros(n, np.int64))
        try:
            self.resolved_ = resolve(self.params_, rev, d_rev=d_rev) if self.predictor == "faithful" else None
            if self.resolved_ is None:
                raise ValueError("ReversibilityEstimator supports predictor='faithful' (use ReversibilityModel for noise-aware)")
        except RevtoolError as err:  # library errors become ValueError for scikit-learn callers
            raise ValueError(str(err)) from err
        self.n_channels_ = d
        self.eps_orig_ = self.resolved_.eps_orig
        self.eps_rev_ = self.resolved_.eps_rev
        self.thresholds_ = self.resolved_.thresholds
        self.d_rev_ = d_rev
        self.classes_ = np.array([0, 1])  # 0 no collision (reversible), 1 collision (irreversible)
        self.memory_ = AssessmentMemory(rev.s_init, a, self.d_rev_, rev.available_from)
        return self

    def _assess(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        check_is_fitted(self, "memory_")
        X = validate_data(self, X, dtype=np.float64, reset=False)
        S, a = self._split(X)
        q = S[:, : self.n_channels_]
        r = self.resolved_
        assert r is not None  # set by fit (check_is_fitted above)
        v, pred, _, _, _ = fast_assess(self.memory_, q, a, np.full(len(q), FAR_FUTURE, dtype=np.int64), r.dist,
                                       r.eps_orig, r.eps_rev, r.power, k=int(self.k))
        return v, pred

    def predict(self, X: Any) -> np.ndarray:
        """1 irreversible (collision predicted), 0 reversible, -1 no prediction."""
        return self._assess(X)[1].astype(np.int64)

    def decision_function(self, X: Any) -> np.ndarray:
        """A collision score per row for ranking metrics (``roc_auc``, ``average_precision``):
        ``v_rev − ε_rev`` (> 0: predicted irreversible). Rows without a prediction score
        ``−ε_rev``, as if ``v_rev = 0``: nothing known to go wrong, ranked with the most
        reversible (the trivial reference "always no collision" ranks every row there)."""
        v, _ = self._assess(X)
        return np.where(np.isnan(v), 0.0, v) - self.eps_rev_

    def predict_irreversibility(self, X: Any) -> np.ndarray:
        """``v_rev`` per row (NaN = no prediction)."""
        return self._assess(X)[0]

    def score(self, X: Any, y: Any, sample_weight: Any = None) -> float:
        """Success rate against collision labels ``y``; no prediction counts as wrong."""
        pred = self.predict(X)
        yy = np.asarray(y).reshape(-1).astype(bool)
        right = (pred >= 0) & ((pred == 1) == yy)
        return float(np.average(right, weights=sample_weight))

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        tags.target_tags.required = False
        tags.non_deterministic = False
        return tags


def success_rate_scorer(estimator: ReversibilityEstimator, X: Any, y: Any) -> float:
    """Scorer for GridSearchCV: the success rate (no prediction counts as wrong)."""
    return estimator.score(X, y)


__all__ = ["ReversibilityEstimator", "reversibility_arrays", "success_rate_scorer"]
