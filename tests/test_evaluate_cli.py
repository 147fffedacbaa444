"""`revtool evaluate` on real MCAP logs written from arrays (tests/logfactory.py)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from logfactory import write_log

KH = {"F": (0.016, 0.0), "B": (-0.016, 0.0), "L": (0.0, 0.5236), "R": (0.0, -0.5236)}


def wall_log(path, n=40, d=2, value=40.0):
    """One state; F always collides (nothing completed), B never: Q-learning's predictions are
    known: steps 0 and 1 are first visits (no prediction), every later one is right."""
    acts = ["F", "B"] * (n // 2)
    coll = [a == "F" for a in acts]
    return write_log(path, np.full((n + 1, d), value), acts, collisions=coll, action_set=KH, scale=1000.0,
                     completed=[0.0 if c else 1.0 for c in coll])


def one_error_line(code, err, expect=1):
    assert code == expect, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def test_json_summary_known_values(cli, tmp_path):
    log = wall_log(tmp_path / "wall.mcap")
    code, out, err = cli("evaluate", str(log), "--methods", "qlearning", "--window", "10", "--json", "--quiet")
    assert code == 0, err
    s = json.loads(out)
    assert s["steps"] == 40 and s["window"] == 10
    q = s["methods"]["qlearning"]
    assert q["window_rates"] == [0.8, 1.0, 1.0, 1.0]
    assert q["final_window_rate"] == 1.0
    assert q["mean_rate"] == pytest.approx(38 / 40)
    assert q["first_step_at_70"] == 10
    assert q["no_prediction"] == 2
    assert q["per_action"]["F"]["collisions"] == 20
    assert s["qlearning"]["tile"] == 168.0 and s["qlearning"]["variant"] == "appB"


@pytest.mark.slow
def test_outputs_and_preloaded_qtable(cli, tmp_path):
    log = wall_log(tmp_path / "wall.mcap")
    pred, plots, qt = tmp_path / "pred.csv", tmp_path / "plots", tmp_path / "q.revtool"
    code, out, err = cli("evaluate", str(log), "--methods", "qlearning", "--window", "10", "--predictions", str(pred),
                         "--plots", str(plots), "--save-qtable", str(qt), "--quiet")
    assert code == 0, err
    rows = list(csv.DictReader(pred.open()))
    assert len(rows) == 40
    assert [int(r["qlearning_prediction"]) for r in rows[:4]] == [-1, -1, 1, 0]
    assert {r["collision"] for r in rows} == {"0", "1"}
    for png in ("success_rate.png", "confusion.png"):
        assert (plots / png).read_bytes()[:4] == b"\x89PNG"
    # pre-loaded from the saved table: right from step 0 on a fresh log
    log2 = wall_log(tmp_path / "wall2.mcap", n=20)
    code, out, err = cli("evaluate", str(log2), "--methods", "qlearning", "--qtable", str(qt), "--window", "10", "--json", "-q")
    assert code == 0, err
    assert json.loads(out)["methods"]["qlearning"]["window_rates"] == [1.0, 1.0]
    # --tile that does not match the table's tiling
    code, _, err = cli("evaluate", str(log2), "--methods", "qlearning", "--qtable", str(qt), "--tile", "10")
    assert "tiling" in one_error_line(code, err)


def test_train_preloads_qlearning(cli, tmp_path):
    train = wall_log(tmp_path / "train.mcap", n=30)
    test = wall_log(tmp_path / "test.mcap", n=20)
    code, out, err = cli("evaluate", str(test), "--train", str(train), "--methods", "qlearning", "--window", "10", "--json", "-q")
    assert code == 0, err
    s = json.loads(out)
    assert s["methods"]["qlearning"]["window_rates"] == [1.0, 1.0]
    assert s["qlearning"]["preloaded_cells"] == 2
    assert s["train"] == [str(train)]


def test_refuses_to_overwrite(cli, tmp_path):
    log = wall_log(tmp_path / "wall.mcap")
    pred = tmp_path / "pred.csv"
    pred.write_text("keep")
    code, _, err = cli("evaluate", str(log), "--methods", "qlearning", "--predictions", str(pred))
    assert "already exists" in one_error_line(code, err)
    assert pred.read_text() == "keep"
    code, _, err = cli("evaluate", str(log), "--methods", "qlearning", "--predictions", str(pred), "--force", "-q")
    assert code == 0, err
    assert pred.read_text().startswith("step,")


def test_unknown_method(cli, tmp_path):
    log = wall_log(tmp_path / "wall.mcap")
    code, _, err = cli("evaluate", str(log), "--methods", "qlearning,sarsa", "--predictions", str(tmp_path / "p.csv"))
    assert "Invalid value for '--methods': Value error, 'sarsa' is not one of 'reversibility'" in one_error_line(code, err, expect=2)
    assert not (tmp_path / "p.csv").exists()


def test_mismatched_train_channels(cli, tmp_path):
    train = wall_log(tmp_path / "train.mcap", d=3)
    test = wall_log(tmp_path / "test.mcap", d=2)
    code, _, err = cli("evaluate", str(test), "--train", str(train), "--methods", "qlearning", "--plots", str(tmp_path / "pl"))
    line = one_error_line(code, err)
    assert "--train" in line and "channels" in line
    assert not (tmp_path / "pl").exists()


def test_real_bag_without_ground_truth(cli, real_data, tmp_path):
    bag = real_data / "aces3_utaustin_300s_db3"
    code, _, err = cli("evaluate", str(bag), "--odom-topic", "/odom", "--channels", "0:180:20", "--predictions", str(tmp_path / "p.csv"))
    line = one_error_line(code, err)
    # No bumper topic and no cmd_vel: the message says that no labels can be derived, and why.
    assert "no collision labels" in line and "no cmd_vel" in line and "--model" in line and str(bag) in line
    assert not (tmp_path / "p.csv").exists()


def test_bad_options(cli, tmp_path):
    log = wall_log(tmp_path / "wall.mcap")
    code, _, err = cli("evaluate", str(log), "--tile", "abc")
    assert "--tile" in one_error_line(code, err, expect=2)
    code, _, err = cli("evaluate", str(log), "--q-variant", "appC")
    one_error_line(code, err, expect=2)
    code, _, err = cli("evaluate", str(log), "--methods", "reversibility", "--save-qtable", str(tmp_path / "q"))
    one_error_line(code, err, expect=2)
    code, _, err = cli("evaluate", str(log), "--bands", "rainbow")
    assert "--bands" in one_error_line(code, err, expect=2)
    code, _, err = cli("evaluate", str(log), "--scale", "-1")
    assert "--scale" in one_error_line(code, err, expect=2)
    code, _, err = cli("evaluate", str(log), "--qtable", str(tmp_path / "missing.revtool"))
    assert "missing.revtool" in one_error_line(code, err)
    junk = tmp_path / "junk.rmodel"
    junk.write_bytes(b"not a model")
    code, _, err = cli("evaluate", str(log), "--model", str(junk), "--predictions", str(tmp_path / "p.csv"))
    assert "junk.rmodel" in one_error_line(code, err)
    assert not (tmp_path / "p.csv").exists()


def test_help_has_examples(cli):
    code, out, _ = cli("evaluate", "--help")
    assert code == 0
    assert "Examples" in out and "--train" in out and "--predictions" in out


def pairs_log(path):
    """The hand-made `pairs` run of test_evaluation (every prediction known), as MCAP."""
    from test_evaluation import PAIRS_ACTIONS, PAIRS_COLLISION, PAIRS_STATES

    return write_log(path, np.asarray(PAIRS_STATES, float)[:, None], PAIRS_ACTIONS, collisions=PAIRS_COLLISION,
                     action_set=KH, scale=1.0, completed=[0.0 if c else 1.0 for c in PAIRS_COLLISION])


def test_reversibility_vs_qlearning_by_hand(cli, tmp_path):
    from test_evaluation import Q_PRED, REV_PRED

    log = pairs_log(tmp_path / "pairs.mcap")
    pred = tmp_path / "pred.csv"
    code, out, err = cli("evaluate", str(log), "--methods", "reversibility,qlearning", "--eps-orig", "5", "--eps-rev", "1",
                         "--distance", "euclidean", "--window", "6", "--predictions", str(pred), "--json", "-q")
    assert code == 0, err
    s = json.loads(out)
    assert s["methods"]["reversibility"]["window_rates"] == [0.0, pytest.approx(2 / 6)]
    assert s["methods"]["qlearning"]["window_rates"] == [pytest.approx(2 / 6), pytest.approx(4 / 6)]
    assert s["methods"]["reversibility"]["first_step_at_70"] is None
    assert s["reversibility"]["reversibility"]["eps_orig"] == 5.0
    rows = list(csv.DictReader(pred.open()))
    assert [int(r["reversibility_prediction"]) for r in rows] == REV_PRED
    assert [int(r["qlearning_prediction"]) for r in rows] == Q_PRED
    assert rows[9]["reversibility_v_rev"] == "10" and rows[3]["reversibility_v_rev"] == ""


def test_model_preloads_reversibility(cli, tmp_path):
    from revtool.logs import read_steps
    from revtool.reversibility import ReversibilityModel, ReversibilityParams

    log = pairs_log(tmp_path / "pairs.mcap")
    model = ReversibilityModel.fit(read_steps([log]), ReversibilityParams(eps_orig=5.0, eps_rev=1.0)).save(tmp_path / "m.rmodel")
    code, out, err = cli("evaluate", str(log), "--model", str(model), "--methods", "reversibility", "--window", "6", "--json", "-q")
    assert code == 0, err
    # pre-loaded: step 3 (F at 30) now sees the (30,F,..,20) reversibility -> collision (right)
    s = json.loads(out)["methods"]["reversibility"]
    assert s["per_action"]["F"]["rate"] == 1.0
    code, _, err = cli("evaluate", str(log), "--model", str(model), "--train", str(log))
    one_error_line(code, err, expect=2)


def test_model_predictions_on_a_real_bag(cli, real_data, tmp_path):
    from revtool.core.steptable import Action, ActionSet, StepTable
    from revtool.reversibility import ReversibilityModel, ReversibilityParams

    topics = tmp_path / "topics.toml"
    topics.write_text(
        'odom_topic = "/odom"\nchannels = "0:180:20"\nscale = 1000.0\n[snap]\n'
        'actions = [{name = "F", vec = [0.15, 0.0]}, {name = "B", vec = [-0.15, 0.0]}, {name = "L", vec = [0.0, 0.7]}, {name = "R", vec = [0.0, -0.7]}]\n'
        'reverse = {F = "B", B = "F", L = "R", R = "L"}\n'
    )
    aset = ActionSet(tuple(Action(n, v) for n, v in (("F", (0.15, 0)), ("B", (-0.15, 0)), ("L", (0, 0.7)), ("R", (0, -0.7)))),
                     {"F": "B", "B": "F", "L": "R", "R": "L"})
    rng = np.random.default_rng(0)
    n = 300
    aid = np.tile([0, 1, 2, 1, 0, 3], n // 6)
    sb = rng.uniform(1000, 8000, (n, 9))
    train = StepTable(sb, sb + rng.normal(0, 50, sb.shape), aid, aset.vectors()[aid], np.zeros(n, bool), np.ones(n, bool),
                      np.arange(n), np.zeros(n), tuple(f"beam{i}" for i in range(0, 180, 20)), 1000.0, aset)
    model = ReversibilityModel.fit(train, ReversibilityParams()).save(tmp_path / "m.rmodel")
    bag = real_data / "aces3_utaustin_300s_db3"
    pred = tmp_path / "pred.csv"
    code, out, err = cli("evaluate", str(bag), "--topic-map", str(topics), "--model", str(model), "--predictions", str(pred),
                         "--methods", "reversibility", "--json", "-q")
    assert code == 0, err
    s = json.loads(out)
    assert s["scored"] is False and s["steps"] >= 1
    rows = list(csv.DictReader(pred.open()))
    assert len(rows) == s["steps"] and all(r["collision"] == "" for r in rows)
    assert "reversibility_correct" not in rows[0]


def test_scale_applies_to_the_tile(cli, tmp_path):
    # ×1000 log rescaled to metres (--scale 1): a tile of 0.042 m is the same tiling as 42 mm.
    from test_evaluation import PAIRS_ACTIONS, PAIRS_COLLISION

    states = np.asarray([10, 50, 10, 30, 90, 20, 10, 60, 10, 30, 80, 20, 10], float)[:, None] * 4
    log = write_log(tmp_path / "p.mcap", states, PAIRS_ACTIONS, collisions=PAIRS_COLLISION, action_set=KH, scale=1000.0)
    outs = []
    for extra in (["--tile", "42"], ["--tile", "0.042", "--scale", "1"]):
        code, out, err = cli("evaluate", str(log), "--methods", "qlearning", "--window", "6", "--json", "-q", *extra)
        assert code == 0, err
        outs.append(json.loads(out)["methods"]["qlearning"])
    assert outs[0] == outs[1]
    assert outs[0]["window_rates"] != [1.0, 1.0]


def test_pairs_file(cli, tmp_path):
    log = pairs_log(tmp_path / "pairs.mcap")
    good = tmp_path / "pairs.json"
    good.write_text(json.dumps({"format": "revtool-reverse-pairs", "version": 1, "kind": "discrete", "reverse": {"L": "F"}}))
    code, out, err = cli("evaluate", str(log), "--methods", "reversibility", "--pairs", str(good), "--eps-orig", "5",
                         "--eps-rev", "1", "--window", "6", "--json", "-q")
    assert code == 0, err
    # with only L -> F as a reversal, F never has a reversibility: no F prediction at all
    assert json.loads(out)["methods"]["reversibility"]["per_action"]["F"]["no_prediction"] == 4
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "revtool-reverse-pairs", "version": 1, "kind": "discrete", "reverse": {"F": "X"}}))
    code, _, err = cli("evaluate", str(log), "--methods", "reversibility", "--pairs", str(bad))
    assert "X" in one_error_line(code, err)


def test_export_writes_the_qtable_with_its_tiling(cli, tmp_path):
    log = wall_log(tmp_path / "wall.mcap")
    qt = tmp_path / "q.revtool"
    code, _, err = cli("evaluate", str(log), "--methods", "qlearning", "--tile", "50", "--save-qtable", str(qt), "-q")
    assert code == 0, err
    code, _, err = cli("export", str(qt), "--format", "json", "-o", str(tmp_path / "q.json"), "-q")
    assert code == 0, err
    data = json.loads((tmp_path / "q.json").read_text())
    assert data["kind"] == "qtable"
    assert data["manifest"]["tiling"]["tile"] == [50.0, 50.0]
    assert data["manifest"]["params"]["variant"] == "appB"


@pytest.mark.slow
def test_safety_metrics_table_json_and_curves(cli, tmp_path):
    """The worked-out metrics of test_evaluation.test_safety_metrics_by_hand, through the CLI."""
    log = pairs_log(tmp_path / "pairs.mcap")
    pred, plots = tmp_path / "pred.csv", tmp_path / "plots"
    args = ("evaluate", str(log), "--methods", "reversibility,qlearning,trivial", "--eps-orig", "5", "--eps-rev", "1",
            "--window", "6")
    code, out, err = cli(*args, "--json", "-q", "--predictions", str(pred), "--plots", str(plots))
    assert code == 0, err
    s = json.loads(out)
    r = s["methods"]["reversibility"]
    assert {k: r[k] for k in ("recall", "precision", "specificity", "balanced_accuracy")} == {
        "recall": 0.5, "precision": 1.0, "specificity": 1.0, "balanced_accuracy": 0.75}
    assert r["mcc"] == pytest.approx(10 / np.sqrt(220)) and r["auroc"] == pytest.approx(0.725)
    assert r["average_precision"] == pytest.approx(0.5 + 1 / 12)
    assert any(w.startswith("qlearning: balanced accuracy 0.450 does not beat") for w in s["warnings"])
    assert (plots / "roc_pr.png").read_bytes()[:4] == b"\x89PNG" and s["plots"]["roc"] == str(plots / "roc_pr.png")
    rows = list(csv.DictReader(pred.open()))
    assert {r["reversibility_v_rev_exact"] for r in rows} == {"1"}  # a tiny memory: every selection complete
    code, out, err = cli(*args, "--predictions", str(pred), "--force", "--exact")
    assert code == 0, err
    assert "reversibility_v_rev_exact" not in pred.read_text().splitlines()[0]
    assert "│ 0.75 │" in out and "R@10%" in out and "qlearning *" in out
    assert "warning:" in err and "qlearning: balanced accuracy" in err
