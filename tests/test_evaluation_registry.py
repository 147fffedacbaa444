"""The evaluation method registry: methods are plugins; tables, CSV, plots and --json iterate it."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from logfactory import write_log
from test_evaluation import _wall_log, pairs_table

from revtool import evaluation as ev
from revtool.core.errors import EvaluationError
from revtool.core.steptable import StepTable
from revtool.evaluation import registry
from revtool.evaluation.qlearning import fit_qtable
from revtool.reversibility import ReversibilityModel, ReversibilityParams
from revtool.reversibility.synthetic import khepera_like

KH = {"F": (0.016, 0.0), "B": (-0.016, 0.0), "L": (0.0, 0.5236), "R": (0.0, -0.5236)}


def test_the_registered_methods():
    assert ev.names(default_only=True) == ("reversibility", "reversibility-improved", "qlearning", "trivial")
    assert ev.names()[:4] == ev.names(default_only=True) and "supervised" in ev.names()  # the rest: --methods NAME / all
    assert "temporal-order" in ev.names() and not ev.get("temporal-order").uses_labels
    q, t, r = ev.get("qlearning"), ev.get("trivial"), ev.get("reversibility")
    assert q.uses_labels and q.needs_ground_truth
    assert not r.uses_labels and not r.needs_ground_truth and not t.uses_labels and not t.needs_ground_truth
    assert len({ev.get(n).color for n in ev.names()}) == len(ev.names())
    with pytest.raises(EvaluationError, match=r"unknown method 'sarsa' \(methods: reversibility, .*trivial.*\)"):
        ev.get("sarsa")
    with pytest.raises(EvaluationError, match="registered twice"):
        ev.register(ev.Method("trivial", "again", "k", uses_labels=False, run=t.run))


def test_trivial_reference_in_every_default_evaluation():
    t = _wall_log(30)  # F always collides (15 of 30 steps)
    e = ev.evaluate(t, window=10)
    assert list(e.summary()["methods"]) == list(ev.names(default_only=True)) and "trivial" in e.runs
    run = e.runs["trivial"]
    assert run.prediction.tolist() == [0] * 30 and np.all(run.score == run.score[0])
    s = e.summary()["methods"]["trivial"]
    assert s["mean_rate"] == pytest.approx(0.5) and s["no_prediction"] == 0 and s["uses_labels"] is False
    assert s["confusion"]["collision/free"] == 15 and s["confusion"]["free/free"] == 15


def test_scores_say_larger_is_more_likely_a_collision():
    e = ev.evaluate(pairs_table(), methods=["reversibility", "qlearning"], window=6,
                    rev_params=ReversibilityParams(eps_orig=5.0, eps_rev=1.0))
    r, q = e.runs["reversibility"], e.runs["qlearning"]
    assert np.array_equal(r.score, r.value, equal_nan=True)  # v_rev
    made = q.prediction != -1
    assert np.array_equal(q.score[made], -q.value[made]) and np.isnan(q.score[~made]).all()  # -Q


def test_a_new_method_is_one_registration(monkeypatch, tmp_path):
    def always_collision(table, context):
        n = len(table)
        return ev.MethodOutput(np.ones(n, np.int8), np.full(n, 2.0), "p", np.full(n, 0.9), {"note": "pessimist"})

    monkeypatch.setitem(registry._REGISTRY, "pessimist", ev.Method("pessimist", "always 'collision'", "tab:olive",
                                                                    uses_labels=False, run=always_collision))
    assert "pessimist" in ev.names()
    t = _wall_log(20)
    e = ev.evaluate(t, window=10)  # registered after the thesis' methods: part of the default set
    assert list(e.runs)[-1] == "pessimist"
    s = e.summary()["methods"]["pessimist"]
    assert s["mean_rate"] == pytest.approx(0.5) and s["info"] == {"note": "pessimist"} and s["label"] == "always 'collision'"
    rows = list(csv.DictReader(io.StringIO(ev.predictions_csv(t, e.runs, scored=True))))
    assert rows[0]["pessimist_prediction"] == "1" and rows[0]["pessimist_p"] == "2"
    assert ev.plot_rates(e, tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


def one_reversibility_table() -> StepTable:
    """F, B (a reversal), L, F: one reversibility in the whole log; F at step 3 collides."""
    from test_qlearning import KHEPERA

    states = np.array([[10.0], [20.0], [10.0], [30.0], [30.0]])
    acts = ["F", "B", "L", "F"]
    aid = np.array([KHEPERA.index(a) for a in acts])
    coll = np.array([False, False, False, True])
    return StepTable(states[:-1], states[1:], aid, KHEPERA.vectors()[aid], coll, np.ones(4, bool), np.arange(4),
                     np.zeros(4), ("s0",), 1.0, KHEPERA, completed=np.where(coll, 0.0, 1.0))


def test_a_failing_method_does_not_take_the_others_down():
    t = one_reversibility_table()
    e = ev.evaluate(t, window=2)
    assert set(e.failed) == {"reversibility", "reversibility-improved"}
    assert "only 1 reversibility" in e.failed["reversibility-improved"]
    assert "no action has two reversibilities" in e.failed["reversibility"]
    assert list(e.runs) == ["qlearning", "trivial"]
    s = e.summary()
    assert list(s["methods"]) == list(ev.names(default_only=True))  # every method is reported, in order
    assert s["methods"]["reversibility-improved"]["error"] == e.failed["reversibility-improved"]
    assert s["methods"]["trivial"]["mean_rate"] == 0.75
    # given thresholds: the faithful predictor runs, the noise-aware one (auto in its distance) still fails
    e2 = ev.evaluate(t, window=2, rev_params=ReversibilityParams(eps_orig=5.0, eps_rev=1.0))
    assert list(e2.failed) == ["reversibility-improved"] and "reversibility" in e2.runs
    with pytest.raises(EvaluationError, match=r"reversibility-improved: .*noise-aware predictor: only 1 reversibility"):
        ev.evaluate(t, methods=["reversibility-improved"])


def test_the_cli_reports_the_failed_method(cli, tmp_path):
    t = one_reversibility_table()
    states = np.vstack([t.state_before, t.state_after[-1:]])
    log = write_log(tmp_path / "one.mcap", states, list(t.action_names()), collisions=t.collision, action_set=KH, scale=1.0,
                    completed=[0.0 if c else 1.0 for c in t.collision])
    code, out, err = cli("evaluate", str(log), "--window", "2", "--json", "-q", "--predictions", str(tmp_path / "p.csv"))
    assert code == 0, err
    s = json.loads(out)
    assert "only 1 reversibility" in s["methods"]["reversibility-improved"]["error"]
    assert s["methods"]["trivial"]["mean_rate"] == 0.75 and "window_rates" in s["methods"]["qlearning"]
    header = (tmp_path / "p.csv").read_text().splitlines()[0]
    assert "qlearning_prediction" in header and "reversibility_prediction" not in header
    code, out, err = cli("evaluate", str(log), "--window", "2")
    assert code == 0, err
    assert "failed" in out and "only 1 reversibility" in err


def test_train_fits_each_methods_prior_as_the_files_would():
    """Pre-loading from --train logs (the context's train) == from priors fitted by hand."""
    train, test = khepera_like(900, seed=4), khepera_like(400, seed=5)
    params = ReversibilityParams()
    by_train = ev.evaluate(test, train=train, rev_params=params)
    by_files = ev.evaluate(test, methods=["reversibility", "qlearning", "trivial"], rev_params=params,
                           prior_rev=ReversibilityModel.fit(train, params), prior_q=fit_qtable(train))
    for name in ("reversibility", "qlearning", "trivial"):
        assert np.array_equal(by_train.runs[name].prediction, by_files.runs[name].prediction), name
    assert by_train.summary()["qlearning"]["preloaded_cells"] > 0
    with pytest.raises(EvaluationError, match="not both"):
        ev.MethodContext(train=train, priors={"qtable": fit_qtable(train)})
    with pytest.raises(EvaluationError, match="not both"):
        ev.evaluate(test, context=ev.MethodContext(), q_params=None, train=train)
