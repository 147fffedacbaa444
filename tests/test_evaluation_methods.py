"""The learned and self-supervised evaluation methods of issue 14 (supervised ceiling, ...)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_cli
from logfactory import write_log

from revtool import evaluation as ev
from revtool import runtime
from revtool.core.steptable import StepTable
from revtool.evaluation import prequential
from revtool.evaluation.registry import MethodContext
from revtool.reversibility import ReversibilityModel
from revtool.reversibility.synthetic import KHEPERA_ACTIONS, REVERSE, khepera_like


@pytest.fixture(scope="module")
def table() -> StepTable:
    return khepera_like(600, seed=1)


@pytest.fixture
def small_blocks(monkeypatch):
    monkeypatch.setattr(prequential, "REFIT_STEPS", 200)


def _with_collision(table: StepTable, collision: np.ndarray) -> StepTable:
    from dataclasses import replace

    return replace(table, collision=collision)


@pytest.mark.slow
def test_supervised_is_prequential(table, small_blocks):
    out = ev.run_method("supervised", table, MethodContext())
    assert out.info["refit_every"] == 200 and out.info["fits"] == 2  # blocks at 200 and 400 (nothing before 200)
    assert (out.prediction[:200] == -1).all() and np.isnan(out.score[:200]).all()
    assert (out.prediction[200:] != -1).all() and np.array_equal(out.score, out.value, equal_nan=True)
    # the block 200..399 is trained on steps < 200: labels of steps 200.. change nothing before step 400
    flipped = table.collision.copy()
    flipped[200:] = ~flipped[200:]
    other = ev.run_method("supervised", _with_collision(table, flipped), MethodContext())
    assert np.array_equal(other.score[:400], out.score[:400], equal_nan=True)
    assert not np.array_equal(other.score[400:], out.score[400:])


@pytest.mark.slow
def test_supervised_preloaded_and_a_ceiling(table, small_blocks):
    train = khepera_like(600, seed=2)
    e = ev.evaluate(table, methods=["supervised", "reversibility", "trivial"], train=train)
    s = e.summary()["methods"]["supervised"]
    assert s["uses_labels"] is True and "collision labels" in s["label"]
    assert s["info"]["preloaded_steps"] == 600 and s["no_prediction"] == 0  # trained from step 0 on
    assert s["balanced_accuracy"] > e.summary()["methods"]["reversibility"]["balanced_accuracy"] > 0.5
    again = ev.run_method("supervised", table, MethodContext(train=train))
    assert np.array_equal(again.score, e.runs["supervised"].score)  # same seed, same output


def test_supervised_needs_labels():
    m = ev.get("supervised")
    assert m.uses_labels and m.needs_ground_truth and not m.default


def test_channel_relevance_learns_export_runs_in_the_runtime(tmp_path):
    tab = khepera_like(900, seed=11)
    # a ninth channel of pure noise: it tells failed from held undos no better than chance
    noise = np.random.default_rng(3).normal(100.0, 5.0, (len(tab), 2))
    before, after = np.hstack([tab.state_before, noise[:, :1]]), np.hstack([tab.state_after, noise[:, 1:]])
    log = write_log(tmp_path / "k.mcap", (before, after), list(tab.action_names()), collisions=tab.collision,
                    action_set=KHEPERA_ACTIONS, reverse=REVERSE, scale=1000.0)
    assert run_cli("learn", str(log), "-o", str(tmp_path / "k.rmodel"), "-q", "--predictor", "relevance")[0] == 0
    assert run_cli("export", str(tmp_path / "k.rmodel"), "--format", "json", "-o", str(tmp_path / "k.json"), "-q")[0] == 0
    model = ReversibilityModel.load(tmp_path / "k.rmodel")
    info = model.resolved.thresholds["weights"]
    assert model.params.predictor == "relevance" and model.dist.name == "scaled"
    assert info["failed"] > 0 and info["relevance"][-1] < 0.2 < max(info["relevance"][:-1])
    rt = runtime.load(tmp_path / "k.json")
    for s, a in zip(before[::37], tab.action_names()[::37], strict=True):
        ref = model.assess(s, str(a))
        v, undo = rt.assess(s, str(a))
        assert undo == ref.undo
        assert (v == ref.irreversibility) or (np.isnan(v) and np.isnan(ref.irreversibility))


def test_channel_relevance_and_per_action_thresholds_in_evaluate(table):
    """The relevance weights (the former channel-relevance method: reversibility-improved --channel-weights
    relevance) and per-action-thresholds in evaluate."""
    e = ev.evaluate(table, methods=["reversibility", "per-action-thresholds"])
    s = e.summary()["methods"]
    rel = ev.evaluate(table, methods=["reversibility-improved"], context=MethodContext(options={"channel_weights": "relevance"}))
    relevance = rel.summary()["methods"]["reversibility-improved"]
    noise = ev.run_method("reversibility-improved", table, MethodContext())
    assert rel.runs["reversibility-improved"].info != noise.info  # another predictor: other weights
    for m in (relevance, s["per-action-thresholds"]):
        assert m["uses_labels"] is False and m["balanced_accuracy"] > 0.6
    per = s["per-action-thresholds"]["info"]["thresholds"]["per_action"]
    assert set(per) == {"F", "B", "L", "R"} and per["F"]["eps_rev"]["value"] != per["L"]["eps_rev"]["value"]
    assert "global" in per["L"]["eps_rev"]["method"]  # rotations: one mode of d_rev, the global ε_rev
    faithful = ev.run_method("reversibility", table, MethodContext())
    assert np.array_equal(e.runs["reversibility"].prediction, faithful.prediction)  # the reference is untouched


def test_per_action_robust_cuts_one_mode_actions_above_their_noise(table):
    """per-action-thresholds --unimodal robust (the former per-action-robust method): a one-mode action (the
    rotations here) gets max(global ε_rev, median + 3 robust sd of its own d_rev); a two-mode action keeps its
    own Otsu cut; the default (--unimodal global) is unchanged by it."""
    from revtool.reversibility.per_action import robust_noise_cut

    e = ev.evaluate(table, methods=["per-action-thresholds"])
    r = ev.evaluate(table, methods=["per-action-thresholds"], context=MethodContext(options={"unimodal": "robust"}))
    old = e.summary()["methods"]["per-action-thresholds"]["info"]["thresholds"]["per_action"]
    robust = r.summary()["methods"]["per-action-thresholds"]
    new = robust["info"]["thresholds"]["per_action"]
    assert robust["uses_labels"] is False and robust["info"]["unimodal"] == "robust"
    for a in ("L", "R"):  # one mode: the robust rule
        t = new[a]["eps_rev"]
        assert t["method"].startswith("robust noise cut") and t["value"] == max(t["global"], t["cut"])
        assert t["global"] == old[a]["eps_rev"]["value"] and t["value"] >= old[a]["eps_rev"]["value"]
    assert new["F"]["eps_rev"] == old["F"]["eps_rev"]  # two modes: the action's own cut, as before
    alone = ev.run_method("per-action-thresholds", table, MethodContext())
    assert np.array_equal(e.runs["per-action-thresholds"].prediction, alone.prediction)
    assert robust_noise_cut(np.array([5.0, 1.0, 3.0, 2.0, 4.0])) == pytest.approx(3 + 3 * 1.4826)


@pytest.mark.slow
def test_reversibility_classifier_learns_from_reversals_only(table, small_blocks):
    out = ev.run_method("reversibility-classifier", table, MethodContext())
    info = out.info
    assert info["fits"] >= 1 and 0 < info["irreversible_samples"] < info["samples"]
    assert (out.prediction[:200] == -1).all() and (out.prediction[200:] >= 0).all()  # every state, once fitted
    assert np.nanmin(out.score) >= 0 and np.nanmax(out.score) <= 1
    pre = ev.run_method("reversibility-classifier", table, MethodContext(train=khepera_like(600, seed=2)))
    assert pre.info["prior_samples"] > 0 and (pre.prediction >= 0).all()  # pre-loaded: a prediction from step 0
    s = ev.evaluate(table, methods=["reversibility-classifier"], train=khepera_like(600, seed=2)).summary()
    assert s["methods"]["reversibility-classifier"]["auroc"] > 0.7


@pytest.mark.slow
def test_no_self_supervised_method_reads_the_collision_labels(table, small_blocks):
    """Every registered method with uses_labels=False gives the same output on a table
    whose collision column is scrambled (and whose labels are marked unknown)."""
    from dataclasses import replace

    rng = np.random.default_rng(0)
    scrambled = replace(table, collision=rng.permutation(table.collision),
                        collision_known=np.zeros(len(table), bool))
    scrambled = replace(scrambled, collision=~scrambled.collision)  # not even the rate survives
    unlabelled = [n for n in ev.names() if not ev.get(n).uses_labels]
    assert {"reversibility", "reversibility-improved", "per-action-thresholds", "reversibility-classifier"} <= set(unlabelled)
    # every method with every choice of its declared options (the folded variants: --unimodal robust, ...)
    runs = [(n, {}) for n in unlabelled] + [(n, {o.name: c}) for n in unlabelled for o in ev.get(n).options
                                            for c in o.choices if c != o.default]
    assert ("per-action-thresholds", {"unimodal": "robust"}) in runs
    for name, options in runs:
        a = ev.run_method(name, table, MethodContext(options=options))
        b = ev.run_method(name, scrambled, MethodContext(options=options))
        for field in ("prediction", "value", "score"):
            assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=True), (name, options, field)
        assert a.info == b.info, (name, options)
