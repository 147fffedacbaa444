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
    assert "unknown method 'sarsa'" in one_error_line(code, err)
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
    assert "ground-truth" in line and "--model" in line and str(bag) in line
    assert not (tmp_path / "p.csv").exists()


def test_bad_options(cli, tmp_path):
    log = wall_log(tmp_path / "wall.mcap")
    code, _, err = cli("evaluate", str(log), "--tile", "abc")
    assert "--tile" in one_error_line(code, err, expect=2)
    code, _, err = cli("evaluate", str(log), "--q-variant", "appC")
    one_error_line(code, err, expect=2)
    code, _, err = cli("evaluate", str(log), "--methods", "reversibility", "--save-qtable", str(tmp_path / "q"))
    one_error_line(code, err, expect=2)


def test_help_has_examples(cli):
    code, out, _ = cli("evaluate", "--help")
    assert code == 0
    assert "Examples" in out and "--train" in out and "--predictions" in out
