"""ReversibilityEstimator: scikit-learn conventions, checks, GridSearchCV."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, KFold
from sklearn.utils.estimator_checks import parametrize_with_checks

from revtool.reversibility import ReversibilityModel, ReversibilityParams
from revtool.reversibility.estimator import (
    ReversibilityEstimator,
    expected_failed_checks,
    reversibility_arrays,
    success_rate_scorer,
)
from revtool.reversibility.synthetic import khepera_like


# Without the action column every applicable check passes too (the defaults: test_estimator_contract.py);
# check_fit_non_negative is expected to fail there (expected_failed_checks says why);
# check_array_api_input is skipped by scikit-learn itself unless SCIPY_ARRAY_API is set (numpy-only).
@pytest.mark.slow
@parametrize_with_checks([ReversibilityEstimator(action_column=False),
                          ReversibilityEstimator(eps_orig=1.0, eps_rev=0.5, distance="manhattan", action_column=False)],
                         expected_failed_checks=expected_failed_checks)
def test_sklearn_checks(estimator, check):
    check(estimator)


@pytest.fixture(scope="module")
def arrays():
    tab = khepera_like(3000, seed=21)
    X, y = reversibility_arrays(tab)
    return tab, X, y


def test_fit_predict_score_match_the_model(arrays):
    tab, X, y = arrays
    est = ReversibilityEstimator(eps_orig=40.0, eps_rev=7.0, action_column=True).fit(X, y)
    assert est.n_features_in_ == 10 and est.eps_rev_ == 7.0
    model = ReversibilityModel.fit(tab, ReversibilityParams(eps_orig=40.0, eps_rev=7.0))
    q = np.hstack([tab.state_before, np.zeros((len(tab), 1)), tab.action_id[:, None].astype(float)])
    many = model.assess_many(tab.state_before, tab.action_id)
    v_model, p_model = many.irreversibility, many.prediction
    assert np.array_equal(est.predict(q), np.where(p_model == 1, 1, 0))  # no prediction -> 0 ...
    assert np.array_equal(est.predict_abstains(q), p_model == -1)  # ... and said so here
    assert np.allclose(est.predict_irreversibility(q), v_model, equal_nan=True, atol=1e-6)
    ok = (p_model >= 0) & ((p_model == 1) == tab.collision)
    assert est.score(q, tab.collision) == pytest.approx(ok.mean())
    assert success_rate_scorer(est, q, tab.collision) == est.score(q, tab.collision)


@pytest.mark.slow
def test_params_clone_and_grid_search(arrays):
    _, X, y = arrays
    est = ReversibilityEstimator(action_column=True)
    assert est.get_params()["eps_orig"] == "auto"
    c = clone(est.set_params(eps_rev=5.0))
    assert c.get_params()["eps_rev"] == 5.0 and not hasattr(c, "memory_")
    grid = GridSearchCV(ReversibilityEstimator(action_column=True),
                        {"eps_orig": [2.0, 40.0], "eps_rev": [1e-3, 7.0, 1e6]}, cv=KFold(3, shuffle=True, random_state=0))
    grid.fit(X, y)
    # tiny eps_orig leaves most rows without prediction; eps_rev 1e-3/1e6 predict all-collision/none
    assert grid.best_params_ == {"eps_orig": 40.0, "eps_rev": 7.0}
    assert grid.best_score_ > 0.8


def test_bad_estimator_input(arrays):
    _, X, _ = arrays
    with pytest.raises(ValueError, match="action column"):
        ReversibilityEstimator(action_column=True).fit(np.hstack([X[:, :-1], X[:, -1:] + 0.5]))
    with pytest.raises(ValueError, match="eps_orig"):
        ReversibilityEstimator(eps_orig=-2).fit(X)
    with pytest.raises(ValueError, match="noise-aware"):
        ReversibilityEstimator(predictor="noise-aware").fit(X)


def test_default_arrays_and_estimator_agree(arrays):
    """Issue 12 item 21: the defaults agree (both with the action column); a mismatch is refused."""
    tab, X, y = arrays
    model = ReversibilityModel.fit(tab, ReversibilityParams())
    est = ReversibilityEstimator().fit(X, y)
    assert est.action_column and X.shape[1] == tab.n_channels + 2
    assert est.eps_orig_ == model.eps_orig and est.eps_rev_ == model.eps_rev
    q = np.hstack([tab.state_before, np.zeros((len(tab), 1)), tab.action_id[:, None].astype(float)])
    pred = model.assess_many(tab.state_before, tab.action_id).prediction
    assert np.array_equal(est.predict(q), np.where(pred == 1, 1, 0)) and np.array_equal(est.predict_abstains(q), pred < 0)
    assert est.score(X, y) > 0.8
    X_no_action, _ = reversibility_arrays(tab, action_column=False)
    with pytest.raises(ValueError, match="action id"):
        ReversibilityEstimator().fit(X_no_action, y)
    with pytest.raises(ValueError, match="features"):
        est.predict(X_no_action)


@pytest.mark.parametrize("scoring", ["roc_auc", "average_precision"])
def test_ranking_scorers_in_grid_search(arrays, scoring):
    from sklearn.metrics import average_precision_score, roc_auc_score

    _, X, y = arrays
    est = ReversibilityEstimator(eps_orig=40.0, eps_rev=7.0).fit(X, y)
    assert list(est.classes_) == [0, 1]
    score = est.decision_function(X)
    assert np.all(np.isfinite(score)) and np.array_equal(score > 0, est.predict(X) == 1)
    metric = {"roc_auc": roc_auc_score, "average_precision": average_precision_score}[scoring]
    assert metric(y, score) > 0.8
    grid = GridSearchCV(ReversibilityEstimator(), {"eps_orig": [2.0, 40.0]}, scoring=scoring,
                        cv=KFold(3, shuffle=True, random_state=0)).fit(X, y)
    assert grid.best_params_ == {"eps_orig": 40.0} and grid.best_score_ > 0.8
