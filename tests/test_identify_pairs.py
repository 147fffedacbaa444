"""`revtool identify-pairs` end to end on real MCAP logs written by tests/logfactory.py."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from logfactory import write_log
from test_pairs import SCITOS_BOX, room_table

from revtool.files import reverse_pairs

FIGS = ["fig4.7_single_actions.png", "fig4.8_TT.png", "fig4.9_RR.png", "fig4.10_RT-TR.png"]


def _log_from_table(path, tab, **kw):
    states = np.vstack([tab.state_before, tab.state_after[-1:]])
    if tab.action_set is not None:
        names = [tab.action_set.names[i] for i in tab.action_id]
        return write_log(path, states, names, action_set={a.name: a.vec for a in tab.action_set.actions}, **kw)
    labels = ["T" if v[1] == 0 else "R" for v in tab.action_vec]
    return write_log(path, states, labels, action_vecs=tab.action_vec, pattern="continuous", **kw)


@pytest.fixture(scope="module")
def continuous_log(tmp_path_factory):
    tab = room_table(3000, seed=0, sensor_noise=0.003, act_noise=0.01)
    return _log_from_table(tmp_path_factory.mktemp("logs") / "continuous.mcap", tab)


@pytest.fixture(scope="module")
def discrete_log(tmp_path_factory):
    tab = room_table(2000, seed=2, discrete=SCITOS_BOX, beams=8, width=3.0, height=3.0, margin=0.3, sensor_noise=0.002)
    return _log_from_table(
        tmp_path_factory.mktemp("logs") / "box.mcap", tab, reverse={"F": "B", "B": "F", "L": "R", "R": "L"}, pattern="random"
    )


def _one_error(code, out, err):
    assert code == 1, (code, out, err)
    assert err.startswith("error: ")
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.slow
def test_continuous_log_writes_plots_tables_and_rules(cli, continuous_log, tmp_path):
    out = tmp_path / "pairs"
    code, stdout, err = cli("identify-pairs", str(continuous_log), "-o", str(out), "--json", "--quiet")
    assert code == 0, err
    summary = json.loads(stdout)
    for f in [*FIGS, "pairs.csv", "summary.json", "reverse_pairs.json"]:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    assert (out / "fig4.8_TT.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["sets"]["TT"]["threshold"]["value"] == pytest.approx(summary["sets"]["TT"]["threshold"]["value"])
    sets = summary["sets"]
    assert sets["TT"]["rule"] and sets["RR"]["rule"] and not sets["RT-TR"]["rule"]
    assert summary["rules"]["RT-TR"] == "no rule"
    for name in ("TT", "RR"):
        assert abs(sets[name]["fit"]["slope"] + 1) < 0.1
        assert sets[name]["threshold"]["method"] == "noise-floor"
        assert sets[name]["threshold"]["paper"] in (10.0, 100.0)
        lo, hi = sets[name]["dependence"]["ci"]
        assert lo <= sets[name]["dependence"]["spearman_rho"] <= hi
    rp = reverse_pairs.read(out / "reverse_pairs.json")
    assert rp.kind == "continuous" and set(rp.rules) == {"translation", "rotation"}
    assert abs(rp.rules["translation"].slope + 1) < 0.1
    # the rule recognises an exact undo and refuses a repeat
    assert rp.is_reverse(np.array([[0.4, 0.0]]), np.array([[-0.4, 0.0]])).all()
    assert not rp.is_reverse(np.array([[0.4, 0.0]]), np.array([[0.4, 0.0]])).any()
    with (out / "pairs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == summary["pairs_analysed"] == 2999
    assert {r["set"] for r in rows} == {"TT", "RR", "RT-TR"}
    ident = [r for r in rows if r["identified"] == "1" and r["set"] == "TT"]
    assert len(ident) == sets["TT"]["n_identified"]
    assert all(float(r["d_rev"]) < sets["TT"]["threshold"]["value"] for r in ident)
    assert not list(tmp_path.glob(".pairs.*"))  # no temporary left behind


@pytest.mark.slow
def test_manual_thresholds_and_human_output(cli, continuous_log, tmp_path):
    out = tmp_path / "p"
    code, stdout, err = cli("identify-pairs", str(continuous_log), "-o", str(out), "--eps-t", "10", "--eps-r", "100")
    assert code == 0, err
    assert "TT" in stdout and "no rule" in stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["sets"]["TT"]["threshold"]["method"] == "manual"
    assert s["sets"]["TT"]["threshold"]["value"] == 10.0 and s["sets"]["RT-TR"]["threshold"]["value"] == 100.0


@pytest.mark.slow
def test_refuses_to_overwrite_without_force(cli, continuous_log, tmp_path):
    out = tmp_path / "p"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    _one_error(*cli("identify-pairs", str(continuous_log), "-o", str(out)))
    assert (out / "keep.txt").read_text() == "x"
    # --force replaces only revtool's own output folder: a foreign file is named and kept (issue 12 item 2).
    err = _one_error(*cli("identify-pairs", str(continuous_log), "-o", str(out), "--force", "--quiet"))
    assert "keep.txt" in err and (out / "keep.txt").read_text() == "x"
    (out / "keep.txt").unlink()
    assert cli("identify-pairs", str(continuous_log), "-o", str(out), "--quiet")[0] == 0  # an empty folder is fine
    code, _, err = cli("identify-pairs", str(continuous_log), "-o", str(out), "--force", "--quiet")
    assert code == 0, err
    assert (out / "summary.json").is_file() and (out / ".revtool-output.json").is_file()


@pytest.mark.slow
def test_discrete_log_finds_f_b_and_l_r(cli, discrete_log, tmp_path):
    out = tmp_path / "d"
    code, stdout, err = cli("identify-pairs", str(discrete_log), "-o", str(out), "--json")
    assert code == 0, err
    s = json.loads(stdout)
    assert s["mode"] == "discrete"
    assert s["reverse"] == {"F": "B", "B": "F", "L": "R", "R": "L"}
    assert s["matches_log"] is True
    rp = reverse_pairs.read(out / "reverse_pairs.json")
    assert rp.kind == "discrete" and dict(rp.reverse) == s["reverse"]
    assert (out / "discrete_pairs.png").is_file() and (out / "fig4.7_single_actions.png").is_file()


# --------------------------------------------------------------------------- bad input: one line, exit 1, nothing written


def test_log_without_consecutive_pairs(cli, tmp_path):
    tab = room_table(60, seed=0)
    log = write_log(
        tmp_path / "lone.mcap", (tab.state_before, tab.state_after), ["T" if v[1] == 0 else "R" for v in tab.action_vec],
        action_vecs=tab.action_vec, episodes=np.arange(60),
    )  # fmt: skip
    out = tmp_path / "o"
    code, out_s, err = cli("identify-pairs", str(log), "-o", str(out))
    _one_error(code, out_s, err)
    assert "no consecutive action pairs" in err and "lone.mcap" in err
    assert not out.exists()


def test_discrete_only_log_for_continuous_analysis(cli, discrete_log, tmp_path):
    out = tmp_path / "o"
    code, out_s, err = cli("identify-pairs", str(discrete_log), "-o", str(out), "--mode", "continuous")
    _one_error(code, out_s, err)
    assert "continuous" in err and "box.mcap" in err
    assert not out.exists()


def test_single_channel_state(cli, tmp_path):
    tab = room_table(200, seed=0).with_channels([200])
    log = _log_from_table(tmp_path / "one.mcap", tab)
    out = tmp_path / "o"
    code, out_s, err = cli("identify-pairs", str(log), "-o", str(out))
    _one_error(code, out_s, err)
    assert "1 channel" in err and "one.mcap" in err
    assert not out.exists()


def test_bad_distance_is_usage_error(cli, continuous_log, tmp_path):
    code, _, err = cli("identify-pairs", str(continuous_log), "-o", str(tmp_path / "o"), "--distance", "cosine")
    assert code == 2 and err.startswith("error: ") and "--distance" in err
    assert not (tmp_path / "o").exists()


def test_help_has_examples(cli):
    code, out, _ = cli("identify-pairs", "--help")
    assert code == 0 and "Examples" in out and "--eps-t" in out


# --------------------------------------------------------------------------- hand-off to `revtool learn --pairs`


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["khepera-triangle-v1", "scitos-box-v1"])
def test_reverse_pairs_drive_learn_to_the_scenarios_model(cli, scenario, tmp_path):
    from revtool.files import modelfile
    from sim_logger.run import run

    log = tmp_path / f"{scenario}.mcap"
    run(scenario, "random", 1500, 3, log)
    code, _, err = cli("identify-pairs", str(log), "-o", str(tmp_path / "pairs"), "--quiet")
    assert code == 0, err
    pairs = tmp_path / "pairs" / "reverse_pairs.json"
    assert json.loads(pairs.read_text())["reverse"] == {"F": "B", "B": "F", "L": "R", "R": "L"}
    code, _, err = cli("learn", str(log), "-o", str(tmp_path / "own.rmodel"), "--quiet")
    assert code == 0, err
    code, _, err = cli("learn", str(log), "--pairs", str(pairs), "-o", str(tmp_path / "found.rmodel"), "--quiet")
    assert code == 0, err
    own_manifest, own = modelfile.load(tmp_path / "own.rmodel", "reversibility")
    found_manifest, found = modelfile.load(tmp_path / "found.rmodel", "reversibility")
    assert len(own["s_init"]) > 0
    assert sorted(own) == sorted(found)
    for key in own:
        np.testing.assert_array_equal(own[key], found[key], err_msg=key)
    drop = {"provenance", "created", "output"}
    assert {k: v for k, v in own_manifest.items() if k not in drop} == {k: v for k, v in found_manifest.items() if k not in drop}
