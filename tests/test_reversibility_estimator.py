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
    reversibility_arrays,
    success_rate_scorer,
)
from revtool.reversibility.synthetic import khepera_like


# Every applicable check passes; check_array_api_input is skipped by scikit-learn itself
# unless SCIPY_ARRAY_API is set (the estimator is numpy-only).
@parametrize_with_checks([ReversibilityEstimator(), ReversibilityEstimator(eps_orig=1.0, eps_rev=0.5, distance="manhattan")])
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
    v_model, p_model, _ = model.assess_many(tab.state_before, tab.action_id)
    assert np.array_equal(est.predict(q), p_model)
    assert np.allclose(est.predict_irreversibility(q), v_model, equal_nan=True, atol=1e-6)
    ok = (p_model >= 0) & ((p_model == 1) == tab.collision)
    assert est.score(q, tab.collision) == pytest.approx(ok.mean())
    assert success_rate_scorer(est, q, tab.collision) == est.score(q, tab.collision)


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
