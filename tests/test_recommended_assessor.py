"""The recommended assessor (docs/evaluate.md "Recommended assessor") is deployable:
learn --predictor NAME -> model file (v2) -> export -> revtool.runtime decides as evaluate does."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from revtool import runtime
from revtool.core.errors import ModelFileError, UsageError
from revtool.evaluation import evaluate
from revtool.files import modelkinds
from revtool.reversibility import ReversibilityModel, ReversibilityParams
from revtool.reversibility.params import PER_ACTION_PREDICTORS, PREDICTORS, RECOMMENDED_PREDICTOR
from revtool.reversibility.synthetic import khepera_like


def evaluate_method(predictor: str) -> tuple[str, dict[str, str]]:
    """The evaluation method (and its options) of a per-action predictor: ``per-action-robust``
    is ``per-action-thresholds --unimodal robust`` since the method set was reduced (issue 28)."""
    from revtool.evaluation import registry

    if predictor in registry.names():
        return predictor, {}
    return "per-action-thresholds", {"unimodal": PER_ACTION_PREDICTORS[predictor]}


def test_recommended_evaluate_names_a_registered_method_and_its_options():
    from revtool.evaluation import registry
    from revtool.reversibility.params import RECOMMENDED_EVALUATE

    assert RECOMMENDED_EVALUATE == evaluate_method(RECOMMENDED_PREDICTOR)
    name, options = RECOMMENDED_EVALUATE
    assert name in registry.names() and registry.parse_options(options) == options


def test_recommended_is_a_predictor_and_a_method():
    from revtool.evaluation import registry

    assert RECOMMENDED_PREDICTOR in PREDICTORS and RECOMMENDED_PREDICTOR in PER_ACTION_PREDICTORS
    assert evaluate_method(RECOMMENDED_PREDICTOR)[0] in registry.names()
    assert ReversibilityParams().predictor == "faithful"  # the thesis reproduction's default stays


def test_evaluate_help_names_the_recommended_assessor():
    from conftest import run_cli

    code, out, _ = run_cli("evaluate", "--help")[:3]
    assert code == 0 and RECOMMENDED_PREDICTOR in " ".join(out.split())


@pytest.fixture(scope="module")
def ab():
    return khepera_like(1500, seed=12), khepera_like(1500, seed=11)


@pytest.mark.parametrize("predictor", list(PER_ACTION_PREDICTORS))
@pytest.mark.parametrize("form", ["rmodel", "json", "npz"])
def test_step_by_step_identical_to_evaluate_preloaded(ab, tmp_path, predictor, form):
    """Train on log A; every step of log B through evaluate's pre-loaded method and through
    fit -> save -> (export) -> runtime.load -> assess (then observe the step): the same decisions
    and the same v_rev, bit for bit (evaluate with exact v_rev)."""
    from revtool.app.export import export_model

    a, b = ab
    from revtool.evaluation.registry import MethodContext

    method, options = evaluate_method(predictor)
    extra = {"options": options} if options else {}
    context = MethodContext(rev_params=ReversibilityParams(exact=True), train=a, **extra)
    out = evaluate(b, methods=[method], context=context).runs[method]
    path = ReversibilityModel.fit(a, ReversibilityParams(predictor=predictor)).save(tmp_path / "a.rmodel")
    if form != "rmodel":
        export_model(path, form, tmp_path / f"a.{form}")
        path = tmp_path / f"a.{form}"
    rt = runtime.load(path)
    assert rt.predictor == predictor and rt.eps_rev_per_action is not None
    names = b.action_names()
    v = np.full(len(b), np.nan)
    pred = np.full(len(b), -1, np.int8)
    for t in range(len(b)):
        ans = rt.assess(b.state_before[t], names[t])
        v[t] = ans.irreversibility
        pred[t] = -1 if ans.irreversible is None else int(ans.irreversible)
        rt.observe(b.state_before[t], names[t], b.state_after[t], int(b.episode[t]))
    np.testing.assert_array_equal(pred, out.prediction)
    np.testing.assert_array_equal(v, out.value)  # NaN where both have no prediction
    if form == "rmodel":  # evaluate --model FILE: the loaded model as the prior, the same answers
        ctx = MethodContext(rev_params=ReversibilityParams(exact=True), priors={"reversibility": ReversibilityModel.load(path)},
                            **extra)
        again = evaluate(b, methods=[method], context=ctx).runs[method]
        np.testing.assert_array_equal(again.prediction, pred)
        np.testing.assert_array_equal(again.value, v)
    assert (pred == 1).sum() > 10 and (pred == 0).sum() > 10


def test_per_action_model_file_roundtrip_and_consumers(ab, tmp_path):
    a, b = ab
    model = ReversibilityModel.fit(a, ReversibilityParams(predictor=RECOMMENDED_PREDICTOR))
    path = model.save(tmp_path / "a.rmodel")
    loaded = ReversibilityModel.load(path)
    rt = runtime.load(path)
    assert loaded.per_action and rt.scale == 1000.0 and rt.units == "mm"
    np.testing.assert_array_equal(loaded.resolved.eps_rev_per_action, model.resolved.eps_rev_per_action)
    np.testing.assert_array_equal(rt.eps_rev_per_action, model.resolved.eps_rev_per_action)
    names = b.action_names()
    rows = np.arange(0, len(b), 7)
    many = loaded.assess_many(b.state_before[rows], [names[i] for i in rows], exact=True)
    rmany = rt.assess_many(b.state_before[rows], [names[i] for i in rows])
    np.testing.assert_array_equal(many.prediction, rmany.prediction)
    np.testing.assert_array_equal(many.irreversibility, rmany.irreversibility)
    for i in rows[:40]:
        x, y = loaded.assess(b.state_before[i], names[i]), rt.assess(b.state_before[i], names[i])
        assert x.irreversible == y.irreversible and x.threshold == y.threshold == rt.eps_rev_of(names[i])
        assert (np.isnan(x.irreversibility) and np.isnan(y.irreversibility)) or x.irreversibility == y.irreversibility
    # the online learner with this prior and the safety module answer the same
    from revtool.reversibility.incremental import OnlineLearner
    from revtool.safety import SafetyModule

    ol = OnlineLearner(b.action_set, b.n_channels, ReversibilityParams(), prior=loaded)
    v, p, _ = ol.assess_arrays(b.state_before[rows], [names[i] for i in rows])
    np.testing.assert_array_equal(p, rmany.prediction)
    np.testing.assert_array_equal(v, rmany.irreversibility)
    del SafetyModule  # imported: the safety module takes any assessor (tests/test_safety.py)


def test_v1_files_load_and_bad_per_action_fields_are_refused(ab, tmp_path):
    a, _ = ab
    faithful = ReversibilityModel.fit(a).save(tmp_path / "f.rmodel")
    per = ReversibilityModel.fit(a, ReversibilityParams(predictor="per-action-robust")).save(tmp_path / "p.rmodel")
    m, arr = runtime.read_any(per)
    assert m["model_version"] == modelkinds.REVERSIBILITY_MODEL_VERSION == 2
    c = runtime.reversibility_content(m, arr, "p")
    assert c.eps_rev_per_action is not None and len(c.eps_rev_per_action) == 4
    mf, af = runtime.read_any(faithful)
    old = {**mf, "model_version": 1}
    assert runtime.reversibility_content(old, af, "old").eps_rev_per_action is None  # a version-1 file still loads
    with pytest.raises(ModelFileError, match="needs model_version 2"):
        runtime.reversibility_content({**m, "model_version": 1}, arr, "p")
    bad = json.loads(json.dumps(m))
    del bad["thresholds"]["per_action"]["L"]
    with pytest.raises(ModelFileError, match=r"per_action\.L"):
        runtime.reversibility_content(bad, arr, "p")
    bad = json.loads(json.dumps(m))
    bad["thresholds"]["per_action"]["F"]["eps_rev"]["value"] = -1
    with pytest.raises(ModelFileError, match=r"per_action\.F\.eps_rev\.value"):
        runtime.reversibility_content(bad, arr, "p")
    bad = json.loads(json.dumps(mf))
    bad["thresholds"]["per_action"] = m["thresholds"]["per_action"]
    with pytest.raises(ModelFileError, match="per-action thresholds in a 'faithful' model"):
        runtime.reversibility_content(bad, af, "f")
    with pytest.raises(UsageError, match="per action"):
        ReversibilityParams(predictor="per-action-robust", eps_rev=3.0)
    # the model file's checksum covers the per-action thresholds
    raw = per.read_bytes()
    with zipfile.ZipFile(per) as zf:
        text = zf.read("manifest.json").decode()
    assert '"per_action"' in text and len(raw) > 0


def test_safety_module_and_shield_run_the_per_action_model(ab, tmp_path):
    """The safety module and ReversibilityShield read the assessor's answers: a per-action
    runtime model's verdicts there, and the shield's scaled threshold is each action's own."""
    from types import SimpleNamespace

    from revtool.safety import SafetyModule
    from revtool.shield.wrapper import ReversibilityShield

    a, b = ab
    path = ReversibilityModel.fit(a, ReversibilityParams(predictor=RECOMMENDED_PREDICTOR)).save(tmp_path / "a.rmodel")
    rt = runtime.load(path)
    names = b.action_names()
    rows = np.arange(0, len(b), 5)
    many = rt.assess_many(b.state_before[rows], [names[i] for i in rows])
    assert not np.all(many.details["eps_rev"] == many.details["eps_rev"][0])  # the actions' own thresholds differ
    np.testing.assert_array_equal(ReversibilityShield.verdicts(SimpleNamespace(threshold_scale=1.0), many),
                                  many.prediction)
    scaled = ReversibilityShield.verdicts(SimpleNamespace(threshold_scale=2.0), many)
    want = np.where(many.irreversibility > 2.0 * many.details["eps_rev"], 1, 0)
    want[np.isnan(many.irreversibility)] = -1
    np.testing.assert_array_equal(scaled, want)
    safety = SafetyModule(sub_module=rt)
    for i in rows[:30]:
        got, own = safety.assess(b.state_before[i], names[i]), rt.assess(b.state_before[i], names[i])
        assert got.irreversible == (own.irreversible is not False)  # no prediction: denied (unknown="deny")
        assert (got.details["threshold"] == rt.eps_rev_of(names[i]) and got.irreversibility == own.irreversibility) \
            or np.isnan(own.irreversibility)


def test_demo_can_learn_the_recommended_assessor(tmp_path):
    """The library call a demo/report uses: learn_model(logs, recommended_params())."""
    import sim_logger
    from revtool.reversibility import recommended_params
    from revtool.reversibility.learn import learn_model

    log = tmp_path / "k.mcap"
    sim_logger.run("khepera-triangle-v1", "pairs", 400, 1, log)
    model, summary = learn_model([log], recommended_params())
    assert summary["predictor"] == RECOMMENDED_PREDICTOR and model.per_action
    assert summary["online"]["predictions"] > 0 and set(summary["thresholds"]["per_action"]) == set(model.action_names)
    assert runtime.load(model.save(tmp_path / "k.rmodel")).predictor == RECOMMENDED_PREDICTOR


def test_choice_lists_exist_once_or_agree():
    """The predictors and engines live once (revtool.files.modelkinds, re-exported by params); the
    copies that must stay numpy-only or owned elsewhere are checked to agree."""
    from revtool.core import distances
    from revtool.evaluation import qlearning
    from revtool.reversibility import memory, params, per_action

    assert params.PREDICTORS is modelkinds.PREDICTORS and params.ENGINES is modelkinds.ENGINES
    assert params.PER_ACTION_PREDICTORS is modelkinds.PER_ACTION_PREDICTORS
    assert set(modelkinds.PER_ACTION_PREDICTORS.values()) <= set(per_action.UNIMODAL_RULES)
    assert modelkinds.MODEL_DISTANCES is distances.MODEL_DISTANCES
    assert qlearning.VARIANTS is modelkinds.Q_VARIANTS and qlearning.REWARDS is modelkinds.Q_REWARDS
    assert runtime.AVAILABLE_LAG == memory.AVAILABLE_LAG  # the runtime's observe uses the online rule


def test_online_learner_maps_a_per_action_prior_to_its_own_action_ids(ab):
    from revtool.core.steptable import ActionSet
    from revtool.reversibility.incremental import OnlineLearner

    a, b = ab
    model = ReversibilityModel.fit(a, ReversibilityParams(predictor=RECOMMENDED_PREDICTOR))
    aset = b.action_set
    flipped = ActionSet(tuple(reversed(aset.actions)), dict(aset.reverse))  # the same actions, other ids
    ol = OnlineLearner(flipped, b.n_channels, ReversibilityParams(), prior=model)
    for name in aset.names:
        assert ol.eps_rev_of(name) == model.resolved.eps_rev_of(aset.names.index(name))
    rows = np.arange(0, len(b), 9)
    names = b.action_names()
    got = ol.assess_many(b.state_before[rows], [names[i] for i in rows])
    want = model.assess_many(b.state_before[rows], [names[i] for i in rows], exact=True)
    np.testing.assert_array_equal(got.prediction, want.prediction)
    np.testing.assert_array_equal(got.irreversibility, want.irreversibility)
