"""A scikit-learn estimator on arrays (docs/learn.md): ``ReversibilityEstimator``.

Samples are reversibilities, one row each: ``X = [s_init | d_rev | a_fwd]`` (D state
columns, then the observed reversal distance ``d_rev(s_init, s_final)`` ≥ 0 in the units of
the thresholds, then the forward action id, integer ≥ 0). ``action_column=True`` is the
default of both the estimator and ``reversibility_arrays`` (Fig. 4.3 selects
reversibilities of the assessed action); ``action_column=False`` on both drops the last
column (every row one action). An X without the action column given to a default estimator
is rejected (its last column, d_rev, is no action id), and so is a negative d_rev. ``fit``
stores them (the model is model-free and never sees collision labels; ``y`` is accepted and
ignored). The ``d_rev`` column is not used by predict (it exists so fit and predict share
one layout). The estimator's ``distance`` is d_orig; d_rev is whatever the column holds
(``reversibility_arrays(table, distance=...)`` computes it).

**The classifier contract.** ``classes_ = [0, 1]`` (0 no collision / reversible, 1
collision / irreversible) and ``predict(X)`` returns only these: a row the model has no
prediction for (no earlier reversibility of its action within ε_orig) is **0**, as the
thesis' safety module treats it when acting ("no prediction" is not "irreversible", the
action is allowed). Which rows abstained: ``predict_abstains(X)`` (a boolean mask);
``predict_irreversibility(X)`` gives ``v_rev`` (NaN = no prediction). So
``cross_val_score(est, X, y, scoring="f1")``, ``"balanced_accuracy"``, confusion matrices
and every other label metric read the verdict the robot acts on.

``score(X, y)`` stays the thesis' success rate (App. B §3.6): ``y`` = collision of each
row's forward step, a prediction counts as right when ``(prediction == 1) == y`` and "no
prediction" counts as **wrong** (it uses ``predict_abstains``). ``GridSearchCV(
ReversibilityEstimator(), {"eps_orig": [...], "eps_rev": [...]}, cv=...)`` uses this scorer
by default; ``success_rate_scorer`` is the same as an explicit ``scoring=`` callable.

For ranking metrics the estimator has ``decision_function`` (``v_rev − ε_rev``; rows
without a prediction score ``−ε_rev``, so ``decision_function(X) > 0`` is exactly
``predict(X) == 1``), so ``scoring="roc_auc"`` and ``"average_precision"`` work.

``reversibility_arrays(table)`` turns a step table into ``(X, y)`` in this layout.

**Preprocessing.** A transformer in front of the estimator must leave the d_rev and action
columns alone (a ``StandardScaler`` over all of X turns action ids into non-integers and
d_rev negative; the estimator refuses such X). ``state_transformer(StandardScaler())`` is a
``ColumnTransformer`` that applies a transformer to the state columns only and passes d_rev
and the action id through, in the same layout::

    make_pipeline(state_transformer(StandardScaler()), ReversibilityEstimator())

(the transformer may change the number of state columns, e.g. a PCA). ε_orig is then in
the transformed state units (``"auto"`` follows them); d_rev and ε_rev keep theirs.

It is a binary classifier to scikit-learn (``ClassifierMixin``; ``is_classifier`` is True,
so ``cross_val_score(cv=5)`` stratifies and the ``roc_auc`` scorer works on every supported
scikit-learn) that never learns from its labels: ``fit`` checks that ``y``, when given, is
binary, and does not use it. ``check_estimator`` passes on the defaults except two checks
that assume classes learned from ``y`` (``check_classifiers_classes``,
``check_classifiers_one_label``); ``expected_failed_checks(estimator)`` lists them with the
reasons, for ``check_estimator(est, expected_failed_checks=...)`` and
``parametrize_with_checks``. The estimator declares the input tags ``positive_only`` (d_rev
and the action ids are ≥ 0: generic negative data is refused with scikit-learn's "Negative
values in data" message) and, with the action column, ``categorical`` (the action ids are
integer codes), as scikit-learn's own ``CategoricalNB`` does, so that the checks fit it with
data of that kind.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.compose import ColumnTransformer
from sklearn.utils.multiclass import check_classification_targets, type_of_target
from sklearn.utils.validation import check_is_fitted, validate_data

from revtool.core.distances import Distance
from revtool.core.errors import RevtoolError
from revtool.core.steptable import StepTable
from revtool.reversibility.engine import run_engine
from revtool.reversibility.memory import AssessmentMemory, Reversibilities, extract
from revtool.reversibility.params import ReversibilityParams, resolve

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


def _check_collision_labels(y: np.ndarray) -> None:
    """``y`` of a fit: binary labels (collision 0/1 or False/True). Not used: the classes are fixed."""
    check_classification_targets(y)  # "Unknown label type: continuous ..."
    kind = type_of_target(y, input_name="y")
    if kind != "binary":
        raise ValueError(f"Only binary classification is supported. The type of the target is {kind}: y are "
                         "collision labels (0/1 or False/True)")


def state_columns(X: Any, action_column: bool = True) -> np.ndarray:
    """The indices of the state columns of ``X = [s_init | d_rev | action id]`` (all but the
    last two; ``action_column=False``: all but the last one), for a ``ColumnTransformer``.

    >>> state_columns(np.zeros((3, 10))).tolist()
    [0, 1, 2, 3, 4, 5, 6, 7]
    """
    n = np.shape(X)[1] - (2 if action_column else 1)
    return np.arange(max(n, 0))


def state_transformer(transformer: Any, *, action_column: bool = True) -> ColumnTransformer:
    """``transformer`` on the state columns only; d_rev and the action id pass through unchanged
    and stay last (the layout the estimator reads). For a Pipeline in front of the estimator.

    >>> from sklearn.pipeline import make_pipeline
    >>> from sklearn.preprocessing import StandardScaler
    >>> from revtool.reversibility.synthetic import khepera_like
    >>> X, y = reversibility_arrays(khepera_like(300, seed=1))
    >>> pipe = make_pipeline(state_transformer(StandardScaler()), ReversibilityEstimator()).fit(X, y)
    >>> Xt = pipe[0].transform(X)  # states scaled, d_rev and action ids as they were
    >>> bool(np.array_equal(Xt[:, -2:], X[:, -2:])), sorted(set(pipe.predict(X).tolist()))
    (True, [0, 1])
    """
    columns = state_columns if action_column else _state_columns_without_action
    return ColumnTransformer([("states", transformer, columns)], remainder="passthrough",
                             verbose_feature_names_out=False)


def _state_columns_without_action(X: Any) -> np.ndarray:
    return state_columns(X, action_column=False)


class ReversibilityEstimator(ClassifierMixin, BaseEstimator):  # type: ignore[misc]  # scikit-learn ships no annotations
    """The world-model-free reversibility model as a scikit-learn estimator (see the module).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> X, y = reversibility_arrays(table)
    >>> est = ReversibilityEstimator(action_column=True).fit(X)
    >>> est.predict(X[:6]).tolist(), round(est.score(X, y), 3)
    ([0, 0, 0, 1, 0, 0], 0.799)
    >>> int(est.predict_abstains(X).sum())  # rows without a prediction (predict says 0 there)
    0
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
            negative = bool(np.any(a < 0))
            if negative or np.any(a != np.round(a)):
                # "Negative values in data": scikit-learn's wording (the positive_only tag)
                raise ValueError(("Negative values in data passed to ReversibilityEstimator: " if negative else "")
                                 + "the action column (last) must hold integer action ids >= 0: X must be "
                                 "[s_init | d_rev | action id] as reversibility_arrays(table) makes it "
                                 "(without an action column: action_column=False on both; a transformer in "
                                 "front must pass the action column through: state_transformer(transformer))")
            return X[:, :-1], a.astype(np.int64)
        return X, np.zeros(len(X), dtype=np.int64)

    def fit(self, X: Any, y: Any = None) -> ReversibilityEstimator:
        """Store the reversibilities of ``X``; ``y`` (collision labels 0/1, optional) is checked and not used."""
        if y is None:
            X = validate_data(self, X, dtype=np.float64, ensure_min_samples=2)
        else:
            X, y = validate_data(self, X, y, dtype=np.float64, ensure_min_samples=2)
            _check_collision_labels(y)
        # with the action column, [d_rev | action id] alone is a state-less model (every state alike)
        need = 2
        if X.shape[1] < need:
            layout = "[s_init | d_rev | action id]" if self.action_column else "[s_init | d_rev]"
            raise ValueError(f"X must be {layout} with at least {need} columns; got {X.shape[1]} feature(s)")
        S, a = self._split(X)
        d = S.shape[1] - 1
        if np.any(S[:, d] < 0):
            raise ValueError("Negative values in data passed to ReversibilityEstimator: the d_rev column "
                             f"({'second to last' if self.action_column else 'last'}) is a distance >= 0 "
                             "(a transformer in front must pass it through: state_transformer(transformer))")
        try:
            self.params_ = ReversibilityParams(eps_orig=self.eps_orig, eps_rev=self.eps_rev, distance=self.distance,
                                               predictor=self.predictor, power=self.power, k=self.k)
        except RevtoolError as err:
            raise ValueError(str(err)) from err
        n = len(S)
        d_rev = S[:, d].copy()
        s_init = S[:, :d] if d else np.zeros((n, 1))  # state-less: one constant channel for the core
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
        q = S[:, : self.n_channels_] if self.n_channels_ else np.zeros((len(S), 1))
        r = self.resolved_
        assert r is not None  # set by fit (check_is_fitted above)
        # the one engine path of the model (revtool.reversibility.engine, the fast exact pass of params_.method)
        v, pred, _, _, _ = run_engine(self.memory_, q, a, np.full(len(q), FAR_FUTURE, dtype=np.int64), r, self.params_)
        return v, pred

    def predict(self, X: Any) -> np.ndarray:
        """A label of ``classes_`` per row: 1 irreversible (collision predicted), 0 reversible or
        no prediction (the action would be allowed; ``predict_abstains`` tells which)."""
        pred = self._assess(X)[1].astype(np.int64)
        return np.where(pred == 1, 1, 0)

    def predict_abstains(self, X: Any) -> np.ndarray:
        """True where the model has no prediction for the row (``predict`` gives 0 there;
        ``predict_irreversibility`` NaN): no earlier reversibility of its action within ε_orig."""
        pred: np.ndarray = self._assess(X)[1] < 0
        return pred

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
        """Success rate against collision labels ``y``; no prediction counts as wrong (thesis App. B §3.6)."""
        pred = self._assess(X)[1]
        yy = np.asarray(y).reshape(-1).astype(bool)
        right = (pred >= 0) & ((pred == 1) == yy)
        return float(np.average(right, weights=sample_weight))

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()  # a binary classifier (ClassifierMixin) ...
        tags.classifier_tags.multi_class = False
        tags.classifier_tags.poor_score = True  # ... that never learns from its labels (make_blobs means nothing to it)
        tags.target_tags.required = False
        tags.non_deterministic = False
        # d_rev (and the action ids) must be >= 0; the states may be negative, but generic
        # negative data is refused: scikit-learn's checks give positive_only estimators data >= 0.
        tags.input_tags.positive_only = True
        # the action ids are integer codes (as for CategoricalNB): the checks give integer data
        tags.input_tags.categorical = bool(self.action_column)
        return tags


def expected_failed_checks(estimator: ReversibilityEstimator) -> dict[str, str]:
    """scikit-learn's estimator checks that cannot apply to ``estimator``, with the reason (for
    ``check_estimator(est, expected_failed_checks=...)`` / ``parametrize_with_checks``): two
    classifier checks that assume the classes are learned from y.

    >>> sorted(expected_failed_checks(ReversibilityEstimator()))[:2]
    ['check_classifiers_classes', 'check_classifiers_one_label']
    """
    fixed = {
        "check_classifiers_classes": (
            "classes_ is always [0, 1] (no collision, collision), not learned from y: predict gives 0/1 "
            "whatever labels y has (y are collision labels; fit checks them and does not use them)"),
        "check_classifiers_one_label": (
            "the model is model-free and never learns from y: a y of one class does not make it predict that "
            "class (a log without collisions is a valid training set)"),
    }
    if estimator.action_column and _sklearn_version() < (1, 7):
        fixed["check_positive_only_tag_during_fit"] = (
            "scikit-learn 1.6's check fails on the integer data it makes for categorical estimators "
            "(X -= X.mean() cannot cast float64 into int32; 1.7 casts the mean first)")
    if estimator.action_column:
        return fixed
    return {**fixed, "check_fit_non_negative": (
        "without the action column X is [s_init | d_rev]: only d_rev (a distance) must be >= 0, the states may be "
        "negative, so X = [[-1, 1], [-1, 1]] (negative states, d_rev 1) is valid; positive_only is declared so that "
        "the other checks' data has d_rev >= 0")}


def _sklearn_version() -> tuple[int, ...]:
    import sklearn

    return tuple(int("".join(c for c in part if c.isdigit()) or 0) for part in sklearn.__version__.split(".")[:2])


def success_rate_scorer(estimator: ReversibilityEstimator, X: Any, y: Any) -> float:
    """Scorer for GridSearchCV: the success rate (no prediction counts as wrong)."""
    return estimator.score(X, y)


__all__ = ["ReversibilityEstimator", "expected_failed_checks", "reversibility_arrays", "state_columns", "state_transformer", "success_rate_scorer"]
