"""revtool.pairs on logs of the embedded simulator (sim_logger), read through revtool.logs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from revtool.logs import read_steps
from revtool.pairs import identify_pairs
from sim_logger.run import run


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """scitos-room-v1 (421 beams), continuous pattern (§4.1.2), 3000 steps."""
    path = tmp_path_factory.mktemp("sim") / "room.mcap"
    run("scitos-room-v1", "continuous", 3000, 1, path)
    return read_steps([path])


@pytest.fixture(scope="module")
def room_result(room):
    return identify_pairs(room, source="room.mcap")


@pytest.mark.slow
def test_sim_continuous_rules(room, room_result):
    assert room.n_channels == 421
    r = room_result
    assert r.mode == "continuous"
    for name in ("TT", "RR"):
        s = r.sets[name]
        assert s.rule, s.reason
        assert abs(s.fit.slope + 1) < 0.1
    assert not r.sets["RT-TR"].rule and r.sets["RT-TR"].words == "no rule"
    assert set(r.reverse_pairs.rules) == {"translation", "rotation"}


def test_sim_thresholds_scale_with_readings(room, room_result):
    big = replace(room, state_before=room.state_before * 1000, state_after=room.state_after * 1000, scale=1000.0 * room.scale)
    r = identify_pairs(big)
    for name in ("TT", "RR", "RT-TR"):
        assert r.sets[name].threshold.value == pytest.approx(1000 * room_result.sets[name].threshold.value, rel=1e-9)
        assert r.sets[name].rule == room_result.sets[name].rule


def test_sim_shuffled_actions_no_rule(room):
    perm = np.random.default_rng(0).permutation(len(room))
    r = identify_pairs(replace(room, action_vec=room.action_vec[perm]))
    assert not any(s.rule for s in r.sets.values())
    assert r.reverse_pairs.rules == {}


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["khepera-triangle-v1", "scitos-box-v1"])
def test_sim_discrete_random_pattern_finds_the_scenarios_pairs(scenario, tmp_path):
    path = tmp_path / f"{scenario}.mcap"
    run(scenario, "random", 1500, 1, path)
    tab = read_steps([path])
    r = identify_pairs(tab)
    assert r.mode == "discrete"
    assert dict(r.reverse_pairs.reverse) == {"F": "B", "B": "F", "L": "R", "R": "L"}
    assert dict(r.reverse_pairs.reverse) == dict(tab.action_set.reverse)
    assert r.summary["matches_log"] is True
