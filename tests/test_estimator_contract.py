"""ReversibilityEstimator's scikit-learn classifier contract (issue 26 item 3).

predict gives only labels of classes_ (no prediction -> 0, the abstentions through
predict_abstains); the default estimator passes check_estimator; a transformer in front
reaches only the state columns (state_transformer), tested in a Pipeline with a
StandardScaler and cross_val_score(scoring="f1").
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import is_classifier
from sklearn.metrics import balanced_accuracy_score, f1_score
from sklearn.model_selection import GridSearchCV, KFold, cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import parametrize_with_checks

from revtool.reversibility.estimator import (
    ReversibilityEstimator,
    expected_failed_checks,
    reversibility_arrays,
    state_columns,
    state_transformer,
)
from revtool.reversibility.synthetic import khepera_like

CV = KFold(5, shuffle=True, random_state=0)


@pytest.fixture(scope="module")
def arrays():
    X, y = reversibility_arrays(khepera_like(3000, seed=21))
    return X, y


# The defaults (action column) pass every check but two classifier checks that assume classes learned
# from y (expected_failed_checks gives the reasons; check_array_api_input is skipped by scikit-learn
# itself unless SCIPY_ARRAY_API is set).
@parametrize_with_checks([ReversibilityEstimator(), ReversibilityEstimator(eps_orig=1.0, eps_rev=0.5, distance="manhattan")],
                         expected_failed_checks=expected_failed_checks)
def test_default_estimator_passes_sklearn_checks(estimator, check):
    check(estimator)


def test_only_label_learning_checks_are_expected_to_fail():
    learned = {"check_classifiers_classes", "check_classifiers_one_label"}
    old = {"check_positive_only_tag_during_fit"}  # scikit-learn 1.6's own check on integer data
    assert learned <= set(expected_failed_checks(ReversibilityEstimator())) <= learned | old
    assert set(expected_failed_checks(ReversibilityEstimator(action_column=False))) == learned | {
        "check_fit_non_negative"}
    assert is_classifier(ReversibilityEstimator())  # roc_auc / average_precision scorers need it (scikit-learn < 1.8)


def test_predict_gives_only_classes_and_abstentions_separately(arrays):
    X, y = arrays
    train, test = np.arange(0, len(X), 2), np.arange(1, len(X), 2)
    est = ReversibilityEstimator(eps_orig=2.0).fit(X[train])  # tiny ε_orig: many rows without prediction
    pred = est.predict(X[test])
    abstains = est.predict_abstains(X[test])
    assert set(np.unique(pred)) <= set(est.classes_.tolist()) and list(est.classes_) == [0, 1]
    assert 0.2 < abstains.mean() < 1.0  # abstentions exist ...
    assert np.all(pred[abstains] == 0)  # ... and read as "not irreversible" (the thesis acting on them)
    assert np.array_equal(abstains, np.isnan(est.predict_irreversibility(X[test])))
    assert np.array_equal(est.decision_function(X[test]) > 0, pred == 1)
    # score keeps the thesis' success rate: no prediction counts as wrong
    yt = y[test]
    assert est.score(X[test], yt) == pytest.approx(np.mean(~abstains & ((pred == 1) == yt)))
    assert est.score(X[test], yt) < np.mean((pred == 1) == yt)


@pytest.mark.parametrize("scoring", ["f1", "balanced_accuracy", "accuracy", "precision", "recall"])
def test_label_metrics_in_cross_val_score(arrays, scoring):
    X, y = arrays
    scores = cross_val_score(ReversibilityEstimator(), X, y, scoring=scoring, cv=CV, error_score="raise")
    assert np.all(np.isfinite(scores)) and scores.min() > 0.5
    # a tiny ε_orig leaves about 2/3 of the held-out rows without a prediction: their -1 made f1, precision
    # and recall raise "Target is multiclass" and balanced_accuracy count them as a third class (0.25-0.32)
    few = cross_val_score(ReversibilityEstimator(eps_orig=2.0), X, y, scoring=scoring, cv=CV, error_score="raise")
    assert np.all(np.isfinite(few)) and few.min() > {"f1": 0.15, "recall": 0.1}.get(scoring, 0.5)


def test_metrics_read_the_acting_verdict(arrays):
    X, y = arrays
    est = ReversibilityEstimator().fit(X[::2])
    pred = est.predict(X[1::2])
    assert f1_score(y[1::2], pred) > 0.6 and balanced_accuracy_score(y[1::2], pred) > 0.7
    grid = GridSearchCV(ReversibilityEstimator(), {"eps_orig": [2.0, 40.0]}, scoring="f1", cv=CV).fit(X, y)
    assert grid.best_params_ == {"eps_orig": 40.0}


def test_standard_scaler_pipeline_through_state_transformer(arrays):
    X, y = arrays
    pipe = make_pipeline(state_transformer(StandardScaler()), ReversibilityEstimator())
    scores = cross_val_score(pipe, X, y, scoring="f1", cv=CV, error_score="raise")
    plain = cross_val_score(ReversibilityEstimator(), X, y, scoring="f1", cv=CV)
    assert scores.min() > 0.6 and abs(scores.mean() - plain.mean()) < 0.05
    fitted = pipe.fit(X, y)
    Xt = fitted[0].transform(X)
    assert np.array_equal(Xt[:, -2:], X[:, -2:])  # d_rev and the action ids pass through unchanged
    assert np.allclose(Xt[:, :-2].mean(axis=0), 0.0, atol=1e-9)  # the states are scaled
    assert fitted[-1].n_features_in_ == X.shape[1]
    assert state_columns(X).tolist() == list(range(X.shape[1] - 2))
    # without the action column: every column but d_rev
    X2, _ = reversibility_arrays(khepera_like(600, seed=3), action_column=False)
    pipe2 = make_pipeline(state_transformer(StandardScaler(), action_column=False),
                          ReversibilityEstimator(action_column=False)).fit(X2)
    assert np.array_equal(pipe2[0].transform(X2)[:, -1], X2[:, -1])


def test_a_scaler_over_all_columns_is_refused(arrays):
    X, y = arrays
    with pytest.raises(ValueError, match="state_transformer"):
        cross_val_score(make_pipeline(StandardScaler(), ReversibilityEstimator()), X, y, scoring="f1", cv=CV,
                        error_score="raise")
    Xd = X.copy()
    Xd[0, -2] = -1.0  # a negative d_rev (e.g. centred by a scaler)
    with pytest.raises(ValueError, match="d_rev"):
        ReversibilityEstimator().fit(Xd)


def test_state_less_rows_with_the_action_column():
    """[d_rev | action id]: every state alike, the action's own record."""
    X = np.array([[0.5, 0], [0.1, 1], [2.0, 0], [0.3, 1], [3.0, 0]])
    est = ReversibilityEstimator(eps_rev=0.5).fit(X)
    assert est.n_channels_ == 0 and est.predict(X).tolist() == [1, 0, 1, 0, 1]
    with pytest.raises(ValueError, match=r"1 feature\(s\)"):
        ReversibilityEstimator().fit(X[:, :1])
