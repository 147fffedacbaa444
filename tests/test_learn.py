"""`revtool learn` through real MCAP logs written with tests/logfactory.py."""

from __future__ import annotations

import json

import numpy as np
import pytest
from logfactory import write_log

from revtool.files import modelfile
from revtool.reversibility import ReversibilityModel
from revtool.reversibility.synthetic import KHEPERA_ACTIONS, REVERSE, khepera_like


def _log(path, n=900, seed=0, **kw):
    tab = khepera_like(n, seed=seed)
    return write_log(path, (tab.state_before, tab.state_after), list(tab.action_names()), collisions=tab.collision,
                     action_set=KHEPERA_ACTIONS, reverse=REVERSE, episodes=tab.episode, scale=1000.0, **kw), tab


@pytest.fixture(scope="module")
def klog(tmp_path_factory):
    return _log(tmp_path_factory.mktemp("logs") / "k.mcap")


def _one_error(code, err, expect_code=1):
    assert code == expect_code, err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_learn_writes_model_and_json(cli, klog, tmp_path):
    path, tab = klog
    out = tmp_path / "k.rmodel"
    code, stdout, err = cli("learn", str(path), "-o", str(out), "--json", "--quiet")
    assert code == 0, err
    s = json.loads(stdout)
    assert s["output"] == str(out) and s["kind"] == "reversibility"
    assert s["thresholds"]["eps_rev"]["method"].startswith("otsu") and s["eps_rev"] > 0 and s["eps_orig"] > 0
    assert set(s["metrics"]["reversibilities_per_action"]) == {"F", "B", "L", "R"}
    assert sum(s["metrics"]["reversibilities_per_action"].values()) == s["metrics"]["reversibilities"] > 300
    assert len(s["channels"]) == 8 and s["scale"] == 1000.0
    assert s["online"]["success_rate"] > 0.6
    manifest, arrays = modelfile.load(out, "reversibility")
    assert manifest["provenance"]["sources"][0]["sha256"] == modelfile.sha256_file(path)
    assert manifest["thresholds"]["eps_rev"]["value"] == s["eps_rev"]
    assert arrays["s_init"].shape == (s["metrics"]["reversibilities"], 8)
    # the saved model equals a model fitted on the table directly (float32 ranges in the log)
    direct = ReversibilityModel.fit(tab)
    assert len(direct) == s["metrics"]["reversibilities"]
    assert np.allclose(direct.eps_rev, s["eps_rev"], rtol=1e-4)


def test_learn_paper_setting(cli, klog, tmp_path):
    path, _ = klog
    out = tmp_path / "p.rmodel"
    code, stdout, err = cli("learn", str(path), "-o", str(out), "--eps-orig", "11000", "--eps-rev", "10000",
                            "--distance", "sqeuclidean", "--scale", "1000", "--json", "-q")
    assert code == 0, err
    s = json.loads(stdout)
    assert (s["eps_orig"], s["eps_rev"], s["distance"]) == (11000.0, 10000.0, "sqeuclidean")
    assert s["thresholds"]["eps_orig"]["method"] == "given"
    model = ReversibilityModel.load(out)
    assert model.scale == 1000.0  # --scale is applied by the reading layer (the params hold none)


def test_learn_noise_aware_and_human_output(cli, klog, tmp_path):
    path, _ = klog
    code, out, err = cli("learn", str(path), "-o", str(tmp_path / "n.rmodel"), "--predictor", "noise-aware")
    assert code == 0, err
    assert "reversibilities from 900 steps" in out and "wrote" in err
    code, quiet_out, quiet_err = cli("learn", str(path), "-o", str(tmp_path / "n.rmodel"), "--predictor", "noise-aware", "-q", "--force")
    assert code == 0 and quiet_err == "" and quiet_out == out  # -q: nothing on stderr, the result unchanged
    assert ReversibilityModel.load(tmp_path / "n.rmodel").dist.name == "scaled"


def test_learn_pairs_files(cli, klog, tmp_path):
    path, _ = klog
    pairs = tmp_path / "pairs.json"
    # only F/B are pairs now: no L/R reversibilities
    pairs.write_text(json.dumps({"format": "revtool-reverse-pairs", "version": 1, "kind": "discrete", "reverse": {"F": "B", "B": "F"}}))
    code, stdout, err = cli("learn", str(path), "-o", str(tmp_path / "fb.rmodel"), "--pairs", str(pairs), "--json", "-q")
    assert code == 0, err
    per = json.loads(stdout)["metrics"]["reversibilities_per_action"]
    assert per["L"] == 0 and per["R"] == 0 and per["F"] > 0
    rule = tmp_path / "rule.json"
    rule.write_text(json.dumps({"format": "revtool-reverse-pairs", "version": 1, "kind": "continuous",
                                "rule": {"translation": {"slope": -1.0, "intercept": 0.0}, "rotation": {"slope": -1.0, "intercept": 0.0}},
                                "tolerance": {"translation": 0.001, "rotation": 0.01}}))
    code, stdout, err = cli("learn", str(path), "-o", str(tmp_path / "rule.rmodel"), "--pairs", str(rule), "--json", "-q")
    assert code == 0, err
    assert json.loads(stdout)["actions"]["reverse"] == REVERSE


def test_learn_refuses_overwrite(cli, klog, tmp_path):
    path, _ = klog
    out = tmp_path / "k.rmodel"
    assert cli("learn", str(path), "-o", str(out), "-q")[0] == 0
    before = out.read_bytes()
    code, _, err = cli("learn", str(path), "-o", str(out), "-q", "--eps-rev", "3")
    _one_error(code, err)
    assert out.read_bytes() == before
    assert cli("learn", str(path), "-o", str(out), "-q", "--eps-rev", "3", "--force")[0] == 0
    assert ReversibilityModel.load(out).eps_rev == 3.0


def _bad(tmp_path):
    unknown = tmp_path / "unknown.json"
    unknown.write_text(json.dumps({"format": "revtool-reverse-pairs", "version": 1, "kind": "discrete", "reverse": {"F": "X"}}))
    no_rev = write_log(tmp_path / "norev.mcap", np.arange(48.0).reshape(6, 8), ["F"] * 5, action_set=KHEPERA_ACTIONS)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    return unknown, no_rev, empty


def test_learn_bad_input(cli, klog, tmp_path):
    path, _ = klog
    unknown, no_rev, empty = _bad(tmp_path)
    out = tmp_path / "out.rmodel"
    cases = [
        (("learn", str(empty), "-o", str(out)), 1, "empty"),
        (("learn", str(no_rev), "-o", str(out)), 1, "0 reversals in 5 steps (no step is followed by its reverse"),
        (("learn", str(path), "-o", str(out), "--pairs", str(unknown)), 1, "unknown action"),
        (("learn", str(path), "-o", str(out), "--pairs", str(tmp_path / "missing.json")), 1, "no such file"),
        (("learn", str(tmp_path / "missing.mcap"), "-o", str(out)), 1, "missing.mcap"),
        (("learn", str(path), "-o", str(out), "--eps-orig", "abc"), 2, "eps-orig"),
        (("learn", str(path), "-o", str(out), "--eps-rev", "-3"), 2, "eps-rev"),
        (("learn", str(path), "-o", str(out), "--distance", "cosine"), 2, "distance"),
        (("learn", str(path), "-o", str(out), "--predictor", "magic"), 2, "predictor"),
    ]
    for args, expect, word in cases:
        code, _, err = cli(*args)
        _one_error(code, err, expect)
        assert word.lower() in err.lower(), err
        assert not out.exists()
    assert not list(tmp_path.glob(".out.rmodel*"))
