"""`revtool evaluate` end to end on a short simulator log (sim_logger.run)."""

from __future__ import annotations

import json

import numpy as np
import pytest


@pytest.fixture(scope="module")
def khepera_log(tmp_path_factory):
    from sim_logger.run import run

    path = tmp_path_factory.mktemp("sim") / "khepera.mcap"
    run("khepera-triangle-v1", "pairs", 300, 3, path)
    return path


def test_appb_reward_equals_the_logged_one(khepera_log):
    from revtool.evaluation import qlearning as ql
    from revtool.logs import read_steps

    t = read_steps([khepera_log])
    assert t.collision.any() and np.isfinite(t.reward).all()
    assert np.allclose(ql.rewards(t, ql.QParams(reward="appB")), t.reward)
    same = ql.online_qlearning(t, ql.QParams(reward="logged")).prediction
    assert np.array_equal(same, ql.online_qlearning(t, ql.QParams(reward="appB")).prediction)


@pytest.mark.slow
def test_evaluate_simulator_log(cli, khepera_log, tmp_path):
    code, out, err = cli("evaluate", str(khepera_log), "--json", "-q", "--plots", str(tmp_path / "plots"))
    assert code == 0, err
    s = json.loads(out)
    assert s["steps"] == 300 and len(s["window_ends"]) == 3
    assert set(s["methods"]) == {"reversibility", "reversibility-improved", "qlearning", "trivial"}
    for m in s["methods"].values():
        assert 0.0 <= m["final_window_rate"] <= 1.0
        c = m["confusion"]
        assert sum(c.values()) == 300
        assert c["collision/collision"] + c["collision/free"] + c["collision/none"] == s["collisions"]
        hits = c["collision/collision"] + c["free/free"]
        assert m["mean_rate"] == pytest.approx(hits / 300)
    # Khepera readings span 0..100 mm: with the thesis tile of 168 the baseline sees one tile
    assert s["qlearning"]["cells"] <= 4
    assert s.get("warnings") and "tile" in s["warnings"][0]
