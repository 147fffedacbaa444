"""The one assessment contract (revtool.core.assessment): every assessor returns Assessment /
Assessments, and assess agrees with assess_many on small random models."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from revtool import runtime
from revtool.core import assessment
from revtool.core.assessment import Assessment, Assessments, Assessor, Decision, ModelFreeAssessment
from revtool.core.errors import ModelError
from revtool.reversibility import ReversibilityModel, ReversibilityParams
from revtool.reversibility.synthetic import khepera_like
from revtool.rmm import RMM, OutcomeModel, RMMAssessment, RMMParams, TabularMDP, load_geometry
from revtool.safety import SafetyModule

SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def test_docstring_examples():
    assert doctest.testmod(assessment).failed == 0


def test_record_behaves_as_the_old_pair():
    a = Assessment(3.5, False, ("B",), 10.0, {"n_selected": 2})
    v, undo = a
    assert (v, undo) == (3.5, ("B",)) and a == (3.5, ("B",)) and a[0] == 3.5 and len(a) == 2
    assert a.prediction == 0 and Assessment(math.nan, None).prediction == -1 and Assessment(11.0, True).prediction == 1
    assert Assessment(math.nan, None, ("B",)) == Assessment(math.nan, None, ("B",))  # "no prediction" twice: the same
    assert ModelFreeAssessment(3.5, False, ("B",), 10.0, {"n_selected": 2}) == a  # a subclass is a view
    assert a != Assessment(3.5, False, ("B",), 10.0, {"n_selected": 3})


def test_decision_equality_ignores_the_assessment():
    a = Assessment(3.0, False, ("B",), 10.0)
    assert Decision(True, ("B",), "ok", a) == Decision(True, ("B",), "ok")
    assert Decision(False, (), "no", keep_out=(1.0, 2.0, 0.3)) != Decision(False, (), "no")
    allowed, post = Decision(True, ("B",), "ok", a)
    assert allowed and post == ("B",)


def test_assessments_batch():
    many = Assessments(np.array([1.0, np.nan, 12.0]), np.array([0, -1, 1]), (("B",), (), ("F",)), 10.0,
                       {"n_selected": np.array([1, 0, 4])})
    assert len(many) == 3 and many.irreversible.tolist() == [False, False, True]
    assert many[2] == Assessment(12.0, True, ("F",), 10.0, {"n_selected": 4})
    assert type(many[2].details["n_selected"]) is int
    assert [a.prediction for a in many] == [0, -1, 1]
    with pytest.raises(ValueError, match="irreversibility"):
        Assessments(np.zeros(2), np.zeros(3), ((), ()))
    assert len(Assessments.of([])) == 0


def _check_consistent(assessor, states, actions, *, all_details=True):
    """``assess`` of each query == ``assess_many``'s entry (every field of the record; with
    ``all_details=False`` the batch keeps only the details every answer has)."""
    assert isinstance(assessor, Assessor)
    many = assessor.assess_many(states, actions)
    assert isinstance(many, Assessments) and len(many) == len(actions)
    assert many.irreversibility.dtype == np.float64 and many.prediction.dtype == np.int8
    for i, (s, a) in enumerate(zip(states, actions, strict=True)):
        one = assessor.assess(s, a)
        assert isinstance(one, Assessment)
        if all_details:
            assert one == many[i], (i, one, many[i])
        else:
            common = Assessment(*list(vars(one).values())[:4], {k: one.details[k] for k in many.details})
            assert common == many[i], (i, one, many[i])
        assert one.prediction == many.prediction[i]
    return many


@pytest.fixture(scope="module")
def learned():
    tab = khepera_like(400, seed=3)
    model = ReversibilityModel.fit(tab, ReversibilityParams(exact=True))
    return tab, model


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 25))
def test_model_free_model_and_runtime(learned, seed, n):
    tab, model = learned
    rng = np.random.default_rng(seed)
    rows = rng.choice(len(tab), n)
    states = tab.state_before[rows] + rng.normal(0, 2.0, (n, tab.n_channels))
    names = list(rng.choice(list(model.action_names), n))
    many = _check_consistent(model, states, names)
    assert isinstance(model.assess(states[0], names[0]), ModelFreeAssessment)
    # ids and names are the same queries
    ids = np.array([model.action_names.index(a) for a in names])
    assert np.array_equal(model.assess_many(states, ids).prediction, many.prediction)
    # the fast pass's default (v_rev within a certified bound): the same verdicts
    fast = ReversibilityModel(params=ReversibilityParams(), action_set=model.action_set, reverse_ids=model.reverse_ids,
                              channels=model.channels, scale=model.scale, rev=model.rev, resolved=model.resolved)
    assert np.array_equal(fast.assess_many(states, names).prediction, many.prediction)
    # the numpy-only runtime answers with the same records
    rt = runtime.RuntimeModel({**model.manifest(), "kind": "reversibility"}, model.arrays())
    rt_many = _check_consistent(rt, states, names)
    for i in range(n):
        assert rt.assess(states[i], names[i]) == model.assess(states[i], names[i])
    assert np.array_equal(rt_many.prediction, many.prediction)


def _random_mdp(seed: int) -> TabularMDP:
    rng = np.random.default_rng(seed)
    s, a = 4, 3
    P = rng.random((s, a, s)) * (rng.random((s, a, s)) < 0.6)
    P[..., 0] += 1e-3  # every row has an outcome
    P /= P.sum(axis=2, keepdims=True)
    R = -rng.random((s, a, s)) * 3
    return TabularMDP(P, R, ("x", "y", "z"), RMMParams(c_min=-1.0, c_rev=-4.0, max_len=3))


@SETTINGS
@given(seed=st.integers(0, 10_000), queries=st.lists(st.tuples(st.integers(0, 3), st.integers(0, 2)), min_size=1, max_size=6))
def test_tabular_rmm(seed, queries):
    mdp = _random_mdp(seed)
    states = [q[0] for q in queries]
    actions = [mdp.action_names[q[1]] for q in queries]
    many = _check_consistent(mdp, states, actions)
    for s, a, i in zip(states, actions, range(len(states)), strict=True):
        one = mdp.assess(s, a)
        assert isinstance(one, RMMAssessment)
        assert one.irreversibility == -one.C and one.irreversible == (one.C < -4.0) and one.threshold == 4.0
        assert one.reversible == (not one.irreversible) and one.super_reversible == (one.C >= -1.0)
        assert one.undo == one.undo_path == (one.path[1:] if one.path else ())
        assert mdp.assess(s, mdp.action_names.index(a)) == one  # by id
        assert many.details["C"][i] == one.C


def test_coverage_rmm():
    g = load_geometry("coverage-room-v1")
    rmm = RMM(OutcomeModel.nominal(g), room=g.room)
    states = [{"pose": (3.0, 3.0, 0.0), "object": (5.0, 5.0)}, ((0.8, 3.0, math.pi), (0.35, 3.0))]
    many = _check_consistent(rmm, states, ["F", "F"])
    assert many.prediction.tolist() == [0, 1] and many[1].irreversibility == math.inf
    with pytest.raises(ModelError, match="action id 9"):
        rmm.assess(states[0], 9)


def test_safety_module(learned):
    tab, model = learned
    sm = SafetyModule.from_rules({"sub_module": "model-free", "unknown": "allow",
                                  "rule": [{"action": "L", "decision": "deny", "name": "no left turns"}]}, model)
    states = list(tab.state_before[:30])
    actions = [model.action_names[int(a)] for a in tab.action_id[:30]]
    many = _check_consistent(sm, states, actions, all_details=False)  # rule answers have no n_selected
    for i, (s, a) in enumerate(zip(states, actions, strict=True)):
        d = sm.query(s, a)
        one = many[i]
        assert one.irreversible == (not d.allowed) and one.undo == d.post_action and one.details["reason"] == d.reason
        if a == "L":
            assert d.assessment is None and one.details["decided_by"] == "rule" and math.isnan(one.irreversibility)
        else:
            sub = model.assess(s, a)
            assert d.assessment == sub and one.details["decided_by"] == "model-free"
            assert one.irreversibility == sub.irreversibility or sub.prediction < 0


def test_safety_module_needs_an_assessor():
    class OldStyle:
        def assess(self, state, action):
            return (1.0, ("B",))

    from revtool.core.errors import RulesError

    with pytest.raises(RulesError, match="assessment contract"):
        SafetyModule(sub_module=OldStyle())


@SETTINGS
@given(seed=st.integers(0, 10_000))
def test_random_small_models_fit_and_agree(seed):
    """Models learned from small random logs (different thresholds every time)."""
    tab = khepera_like(120, seed=seed, n_channels=3)
    try:
        model = ReversibilityModel.fit(tab, ReversibilityParams(exact=True))
    except ModelError:
        assume(False)
    states = tab.state_before[::7]
    actions = tab.action_id[::7]
    _check_consistent(model, states, actions)
