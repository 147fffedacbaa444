"""The incremental learner gives online_assess's answers row by row, from the stream alone."""

from __future__ import annotations

import numpy as np
import pytest

from revtool.reversibility import ReversibilityModel, ReversibilityParams, online_assess
from revtool.reversibility.incremental import OnlineLearner
from revtool.reversibility.params import resolve
from revtool.reversibility.synthetic import khepera_like


def _stream(table, learner):
    """Assess each row's action before observing the row; return (v_rev, prediction, n_selected)."""
    n = len(table)
    v, p, k = np.full(n, np.nan), np.full(n, -1, np.int8), np.zeros(n, np.int64)
    for i in range(n):
        a = int(table.action_id[i])
        vv, pp, nn = learner.assess_arrays(table.state_before[i : i + 1], [a])
        v[i], p[i], k[i] = vv[0], pp[0], nn[0]
        learner.observe(table.state_before[i], a, table.state_after[i], int(table.episode[i]))
    return v, p, k


def _same(v, ref):
    return np.array_equal(np.isnan(v), np.isnan(ref)) and np.array_equal(v[~np.isnan(v)], ref[~np.isnan(ref)])


@pytest.mark.slow
@pytest.mark.parametrize(("distance", "eps_orig", "eps_rev"), [
    ("euclidean", 30.0, 5.0), ("sqeuclidean", 900.0, 25.0), ("manhattan", 60.0, 10.0)])
def test_stream_answers_equal_the_online_pass(distance, eps_orig, eps_rev):
    table = khepera_like(900, seed=3)
    params = ReversibilityParams(eps_orig=eps_orig, eps_rev=eps_rev, distance=distance, exact=True)
    ref = online_assess(table, params)
    learner = OnlineLearner(table.action_set, table.n_channels, params)
    v, p, k = _stream(table, learner)
    assert _same(v, ref.v_rev) and np.array_equal(p, ref.prediction) and np.array_equal(k, ref.n_selected)
    assert (p == 1).any() and (p == 0).any() and (p == -1).any()
    # trees were built (the tail was outgrown) and gave the same answers as brute force
    assert any(b.n_tree > 0 for b in learner.memory._buckets.values())


def test_ties_and_weighted_channels_follow_memory_order():
    table = khepera_like(600, seed=5)
    # integer-valued states make exact distance ties; a scaled distance with given weights
    table = type(table)(**{**table.__dict__, "state_before": np.round(table.state_before / 5) * 5,
                           "state_after": np.round(table.state_after / 5) * 5})
    params = ReversibilityParams(eps_orig=15.0, eps_rev=4.0, distance="scaled", weights=(1, 2, 1, 1, 0.5, 1, 1, 3),
                                 exact=True)
    ref = online_assess(table, params)
    v, p, _ = _stream(table, OnlineLearner(table.action_set, table.n_channels, params))
    assert _same(v, ref.v_rev) and np.array_equal(p, ref.prediction)


def test_prior_experience_is_available_from_the_first_row():
    train, test = khepera_like(700, seed=1), khepera_like(400, seed=2)
    params = ReversibilityParams(exact=True)
    prior = ReversibilityModel.fit(train, params)
    ref = online_assess(test, params, prior=prior)
    learner = OnlineLearner(test.action_set, test.n_channels, params, prior=prior)
    v, p, _ = _stream(test, learner)
    assert _same(v, ref.v_rev) and np.array_equal(p, ref.prediction)
    assert learner.n_prior == len(prior) and (p[:3] >= 0).all()


def test_auto_thresholds_come_from_the_past_only():
    table = khepera_like(500, seed=4)
    params = ReversibilityParams()
    learner = OnlineLearner(table.action_set, table.n_channels, params, min_reversibilities=16)
    first_prediction = None
    for i in range(len(table)):
        a = int(table.action_id[i])
        before = learner.resolutions
        if learner.assess_arrays(table.state_before[i : i + 1], [a])[1][0] >= 0 and first_prediction is None:
            first_prediction = i
        learner.observe(table.state_before[i], a, table.state_after[i], int(table.episode[i]))
        if learner.resolutions > before:  # just resolved: from exactly the reversibilities so far
            rev = learner.memory.reversibilities()
            expect = resolve(params, rev)
            assert (learner.eps_orig, learner.eps_rev) == (expect.eps_orig, expect.eps_rev)
            assert rev.step.max() < i  # completed before this row ended
    assert learner.resolutions >= 4  # 16, 32, 64, 128, ...
    assert first_prediction is not None and first_prediction > 16  # no prediction before the first resolution


def test_bad_input_is_a_model_error():
    table = khepera_like(10, seed=0)
    learner = OnlineLearner(table.action_set, table.n_channels, ReversibilityParams(eps_orig=1.0, eps_rev=1.0))
    with pytest.raises(Exception, match="channel"):
        learner.observe(np.zeros(3), 0, np.zeros(3))
    with pytest.raises(Exception, match="unknown action"):
        learner.assess_arrays(np.zeros((1, 8)), ["X"])
    with pytest.raises(Exception, match="NaN"):
        learner.observe(np.full(8, np.nan), 0, np.zeros(8))
