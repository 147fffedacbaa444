"""Scoring semantics of revtool.evaluation, pinned on hand-made tables with known predictions."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_qlearning import KHEPERA, make_table

from revtool import evaluation as ev
from revtool.core.errors import EvaluationError
from revtool.evaluation.qlearning import QParams, fit_qtable


def test_correct_counts_no_prediction_as_wrong():
    pred = np.array([-1, -1, 0, 1, 1, 0], np.int8)
    coll = np.array([True, False, False, True, False, True])
    assert ev.correct(pred, coll).tolist() == [False, False, True, True, False, False]


def test_window_rates_full_windows_only():
    hits = np.r_[np.zeros(100), np.ones(100), np.ones(50)]
    assert ev.window_rates(hits, 100).tolist() == [0.0, 1.0]
    assert ev.window_ends(250, 100).tolist() == [100, 200]
    # shorter than one window: one window over everything
    assert ev.window_rates(np.array([1, 0, 1, 1]), 100).tolist() == [0.75]
    assert ev.window_ends(4, 100).tolist() == [4]
    with pytest.raises(EvaluationError):
        ev.window_rates(hits, 0)


def test_first_step_at_70():
    rates = np.array([0.2, 0.69, 0.7, 0.9])
    ends = np.array([100, 200, 300, 400])
    assert ev.first_step_at(rates, ends, 0.7) == 300
    assert ev.first_step_at(rates, ends, 0.95) is None


def test_confusion_counts():
    pred = np.array([1, 1, 0, -1, 0, -1], np.int8)
    coll = np.array([True, False, True, True, False, False])
    c = ev.confusion(pred, coll)
    assert c == {
        "collision/collision": 1, "collision/free": 1, "collision/none": 1,
        "free/collision": 1, "free/free": 1, "free/none": 1,
    }


def test_unknown_method():
    with pytest.raises(EvaluationError, match="unknown method 'sarsa'"):
        ev.check_methods(["qlearning", "sarsa"])
    assert ev.check_methods(["qlearning,reversibility", "qlearning"]) == ("qlearning", "reversibility")


def _wall_log(n: int = 30):
    """One state; F always collides, B never: Q-learning's every prediction is known.

    Step 0 (F) and step 1 (B) are first visits (no prediction, wrong); afterwards F is
    predicted 'collision' (right) and B 'free' (right)."""
    actions = ["F", "B"] * (n // 2)
    coll = [a == "F" for a in actions]
    return make_table([[40.0]] * n, actions, coll, completed=[0.0 if c else 1.0 for c in coll])


def test_qlearning_scores_by_hand():
    t = _wall_log(30)
    e = ev.evaluate(t, methods=["qlearning"], window=10)
    s = e.summary()
    q = s["methods"]["qlearning"]
    assert s["steps"] == 30 and s["window"] == 10 and s["collisions"] == 15
    assert q["window_rates"] == [0.8, 1.0, 1.0]
    assert q["final_window_rate"] == 1.0
    assert q["mean_rate"] == pytest.approx(28 / 30)
    assert q["first_step_at_70"] == 10
    assert q["no_prediction"] == 2
    assert q["confusion"] == {
        "collision/collision": 14, "collision/free": 0, "collision/none": 1,
        "free/collision": 0, "free/free": 14, "free/none": 1,
    }
    assert q["per_action"]["F"] == {"steps": 15, "collisions": 15, "rate": pytest.approx(14 / 15), "no_prediction": 1}
    assert q["per_action"]["B"]["rate"] == pytest.approx(14 / 15)


def test_qlearning_wrong_when_the_world_changes():
    # F collides 5 times, then never again: appB Q stays negative for a while -> wrong.
    actions = ["F"] * 10
    coll = [True] * 5 + [False] * 5
    t = make_table([[10.0]] * 10, actions, coll, completed=[0.0] * 5 + [1.0] * 5)
    e = ev.evaluate(t, methods=["qlearning"], window=5)
    # steps 1..4 right (collision predicted), step 0 none; steps 5..9: Q still < 0 -> wrong
    assert e.hits("qlearning").tolist() == [False, True, True, True, True] + [False] * 5
    assert e.rates("qlearning").tolist() == [0.8, 0.0]


def test_preloaded_q_table_predicts_from_step_0():
    prior = fit_qtable(_wall_log(20))
    e = ev.evaluate(_wall_log(10), methods=["qlearning"], prior_q=prior, window=10)
    assert e.summary()["methods"]["qlearning"]["window_rates"] == [1.0]
    assert e.summary()["qlearning"]["preloaded_cells"] == 2


def test_no_ground_truth_offers_model_predictions():
    t = make_table([[1.0]] * 3, ["F", "B", "F"], [False] * 3, known=False)
    with pytest.raises(EvaluationError, match="--model MODEL --predictions FILE"):
        ev.evaluate(t, methods=["qlearning"])


def test_train_and_test_channels_must_match():
    a = make_table([[1.0, 2.0]] * 3, ["F", "B", "F"], [False] * 3)
    b = make_table([[1.0]] * 3, ["F", "B", "F"], [False] * 3)
    with pytest.raises(EvaluationError, match="state channels"):
        ev.check_same_channels(a, b)
    ev.check_same_channels(a, a)


def test_predictions_csv_rows():
    t = _wall_log(6)
    e = ev.evaluate(t, methods=["qlearning"], window=3)
    rows = list(csv.DictReader(io.StringIO(ev.predictions_csv(t, e.runs, scored=True))))
    assert len(rows) == 6
    assert list(rows[0]) == ["step", "episode", "action", "collision", "qlearning_prediction", "qlearning_q", "qlearning_correct"]
    assert [r["action"] for r in rows] == ["F", "B"] * 3
    assert [int(r["qlearning_prediction"]) for r in rows] == [-1, -1, 1, 0, 1, 0]
    assert [int(r["qlearning_correct"]) for r in rows] == [0, 0, 1, 1, 1, 1]
    assert float(rows[2]["qlearning_q"]) < 0 < float(rows[3]["qlearning_q"])


@pytest.mark.slow
def test_plots_are_pngs(tmp_path):
    e = ev.evaluate(_wall_log(300), methods=["qlearning"], q_params=QParams(), window=100)
    p1 = ev.plot_rates(e, tmp_path / "rates.png", title="wall")
    p2 = ev.plot_confusion(e, tmp_path / "confusion.png")
    for p in (p1, p2):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(Exception, match="already exists"):
        ev.plot_rates(e, p1)
    assert not list(tmp_path.glob(".*part*"))


def test_action_set_names_in_summary():
    e = ev.evaluate(_wall_log(4), methods=["qlearning"])
    assert e.action_names == KHEPERA.names


# Boundary states of a `pairs`-like run on one channel (F, B, L repeated; collisions at
# steps 3 and 9 where F stalls): with eps_orig = 5, eps_rev = 1 (Euclidean) every
# prediction of both methods is known by hand (see the comments).
PAIRS_STATES = [10, 20, 10, 30, 30, 20, 10, 20, 10, 30, 30, 20, 10]
PAIRS_ACTIONS = ["F", "B", "L"] * 4
PAIRS_COLLISION = [i in (3, 9) for i in range(12)]
# reversibility: only F has reversibilities; step 6 (F at 10) selects (10,F,..,10) d_rev 0
# -> free (right); step 9 (F at 30) selects (30,F,..,20) d_rev 10 -> collision (right);
# step 3 (F at 30): the only reversibility starts at 10 (d_orig 20) -> none.
REV_PRED = [-1, -1, -1, -1, -1, -1, 0, -1, -1, 1, -1, -1]
# Q-learning (one tile): F's Q flips sign after each outcome and is always one step late.
Q_PRED = [-1, -1, -1, 0, 0, 0, 1, 0, 0, 0, 0, 0]


def pairs_table():
    s = np.asarray(PAIRS_STATES, float)[:, None]
    from revtool.core.steptable import StepTable

    aid = np.array([KHEPERA.index(a) for a in PAIRS_ACTIONS])
    n = len(aid)
    return StepTable(s[:-1], s[1:], aid, KHEPERA.vectors()[aid], PAIRS_COLLISION, np.ones(n, bool), np.arange(n),
                     np.zeros(n), ("s0",), 1.0, KHEPERA, completed=np.where(PAIRS_COLLISION, 0.0, 1.0))


def test_reversibility_and_qlearning_by_hand():
    from revtool.reversibility import ReversibilityParams

    t = pairs_table()
    e = ev.evaluate(t, methods=["reversibility", "qlearning"], window=6,
                    rev_params=ReversibilityParams(eps_orig=5.0, eps_rev=1.0, distance="euclidean"))
    assert e.runs["reversibility"].prediction.tolist() == REV_PRED
    assert e.runs["qlearning"].prediction.tolist() == Q_PRED
    v = e.runs["reversibility"].value
    assert v[6] == 0.0 and v[9] == 10.0 and np.isnan(v[3])
    assert e.hits("reversibility").tolist() == [i in (6, 9) for i in range(12)]
    assert e.hits("qlearning").tolist() == [False] * 4 + [True, True, False, True, True, False, True, True]
    s = e.summary()["methods"]
    assert s["reversibility"]["window_rates"] == [0.0, pytest.approx(2 / 6)]
    assert s["qlearning"]["window_rates"] == [pytest.approx(2 / 6), pytest.approx(4 / 6)]
    assert s["reversibility"]["no_prediction"] == 10
    assert s["reversibility"]["per_action"]["F"] == {"steps": 4, "collisions": 2, "rate": 0.5, "no_prediction": 2}
    assert s["reversibility"]["confusion"]["collision/collision"] == 1
    assert s["reversibility"]["confusion"]["free/free"] == 1


def test_predictions_csv_chunks_join_to_the_whole(tmp_path):
    t = pairs_table()
    e = ev.evaluate(t, methods=["qlearning"], window=6)
    whole = ev.predictions_csv(t, e.runs, scored=True)
    assert "".join(ev.outputs._csv_chunks(t, e.runs, scored=True, chunk=5)) == whole
    assert ev.write_predictions(tmp_path / "p.csv", t, e.runs, scored=True).read_text() == whole
    assert whole.count("\n") == len(t) + 1


def test_progress_reaches_total():
    from revtool.reversibility import ReversibilityParams

    calls = []
    ev.evaluate(pairs_table(), methods=["reversibility", "qlearning"], window=6, on_progress=lambda d, t: calls.append((d, t)),
                rev_params=ReversibilityParams(eps_orig=5.0, eps_rev=1.0))
    done = [d for d, _ in calls]
    assert calls[-1] == (24, 24) and done == sorted(done)


def test_threads_give_the_same_result():
    from revtool.reversibility import ReversibilityParams

    t = pairs_table()
    p = ReversibilityParams(eps_orig=5.0, eps_rev=1.0)
    one = ev.evaluate(t, window=6, rev_params=p, methods=["reversibility", "qlearning"], workers=1)
    two = ev.evaluate(t, window=6, rev_params=p, methods=["reversibility", "qlearning"], workers=2)
    assert list(two.runs) == ["reversibility", "qlearning"]
    assert one.summary() == two.summary()


@settings(max_examples=30, deadline=None)
@given(bits=st.lists(st.sampled_from([-1, 0, 1]), min_size=1, max_size=400), window=st.integers(1, 50),
       seed=st.integers(0, 1000))
def test_scoring_invariants(bits, window, seed):
    pred = np.array(bits, np.int8)
    coll = np.random.default_rng(seed).random(len(pred)) < 0.3
    hits = ev.correct(pred, coll)
    rates = ev.window_rates(hits, window)
    c = ev.confusion(pred, coll)
    assert sum(c.values()) == len(pred)
    assert c["collision/collision"] + c["free/free"] == hits.sum()
    assert not hits[pred == -1].any()
    if len(pred) >= window:
        k = len(pred) // window
        assert len(rates) == k and np.isclose(rates.mean(), hits[: k * window].mean())
    assert np.all((0 <= rates) & (rates <= 1))


def test_safety_metrics_by_hand():
    """The pairs table's predictions (above) give every metric by hand.

    reversibility: alarm at 9 (collision), nothing at 3 (a collision, no prediction = "no
    collision"): tp 1, fn 1, fp 0, tn 10. Its score v_rev is 10 at step 9, 0 at step 6, NaN
    elsewhere (ranked below every scored step): of the 20 (collision, free) pairs, step 9 beats
    all 10 free steps and step 3 ties with the 9 NaN free steps (0.5 each) and loses to step 6:
    AUROC 14.5 / 20. Precision–recall: (R 1/2, P 1), (1/2, 1/2), (1, 2/12): AP 1/2 + 1/12.
    qlearning: one alarm, at step 6 (free): tp 0, fp 1, fn 2, tn 9 — balanced accuracy 0.45,
    below the trivial reference, so the summary warns.
    """
    from revtool.reversibility import ReversibilityParams

    e = ev.evaluate(pairs_table(), methods=["reversibility", "qlearning", "trivial"], window=6,
                    rev_params=ReversibilityParams(eps_orig=5.0, eps_rev=1.0, distance="euclidean"))
    s = e.summary()
    r, q, t = (s["methods"][n] for n in ("reversibility", "qlearning", "trivial"))
    assert r["counts"] == {"tp": 1, "fp": 0, "tn": 10, "fn": 1}
    assert (r["recall"], r["precision"], r["specificity"], r["balanced_accuracy"]) == (0.5, 1.0, 1.0, 0.75)
    assert r["mcc"] == pytest.approx(10 / np.sqrt(220))
    assert r["no_prediction"] == 10 and r["no_prediction_rate"] == pytest.approx(10 / 12)
    assert r["auroc"] == pytest.approx(14.5 / 20)
    assert r["average_precision"] == pytest.approx(0.5 + 1 / 12)
    assert r["recall_at_fpr"] == 0.5 and r["false_alarm_rate"] == 0.1
    assert q["counts"] == {"tp": 0, "fp": 1, "tn": 9, "fn": 2}
    assert (q["recall"], q["precision"], q["specificity"]) == (0.0, 0.0, 0.9)
    assert q["balanced_accuracy"] == pytest.approx(0.45) and q["mcc"] == pytest.approx(-2 / np.sqrt(220))
    assert (t["recall"], t["precision"], t["balanced_accuracy"], t["mcc"], t["auroc"]) == (0.0, None, 0.5, 0.0, 0.5)
    assert [w.split(":")[0] for w in s["warnings"]] == ["qlearning"]


def test_metrics_score_only_known_steps():
    from dataclasses import replace

    from revtool.reversibility import ReversibilityParams

    t = pairs_table()
    known = np.ones(len(t), bool)
    known[3] = False  # the missed collision's ground truth unknown: scored on the other 11 steps
    e = ev.evaluate(t, methods=["reversibility"], rev_params=ReversibilityParams(eps_orig=5.0, eps_rev=1.0), window=6)
    e = replace(e, known=known)
    m = e.metrics("reversibility")
    assert m["counts"] == {"tp": 1, "fp": 0, "tn": 10, "fn": 0} and m["recall"] == 1.0 and m["scored_steps"] == 11
    assert m["auroc"] == 1.0


@pytest.mark.slow
def test_roc_plot_is_a_png(tmp_path):
    e = ev.evaluate(pairs_table(), methods=["qlearning", "trivial"], window=6)
    assert ev.plot_roc(e, tmp_path / "roc.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_v_rev_exact_flag_marks_the_certified_values():
    """Where the predictions say a v_rev is not exact it lies within the fast pass's bound of
    the exact value; elsewhere it is the exact value (``exact=True`` computes all of them)."""
    from revtool.reversibility import ReversibilityParams
    from revtool.reversibility.synthetic import khepera_like

    t = khepera_like(3000, seed=2)
    fast = ev.evaluate(t, methods=["reversibility"]).runs["reversibility"]
    exact = ev.evaluate(t, methods=["reversibility"], rev_params=ReversibilityParams(exact=True)).runs["reversibility"]
    assert exact.value_exact is None and fast.value_exact is not None
    assert np.array_equal(fast.prediction, exact.prediction)
    flagged = fast.value_exact & ~np.isnan(exact.value)
    assert np.allclose(fast.value[flagged], exact.value[flagged], rtol=1e-12, atol=0)
    assert (~fast.value_exact).any()  # the log is large enough for the bounded path
