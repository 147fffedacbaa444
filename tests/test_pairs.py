"""revtool.pairs on step tables from a synthetic scan model (a robot in a rectangular room).

``room_table`` is also used by tests/test_identify_pairs.py: ranges from
:func:`revtool.pairs.synthetic.room_scans` (analytic, as benchmarks/bench_pairs.py uses them), the robot stalls at a margin
from the walls (an irreversible step), optional sensing and actuation noise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from revtool.core.errors import PairsError
from revtool.core.steptable import Action, ActionSet, StepTable
from revtool.pairs import (
    PairParams,
    analyse_continuous,
    analyse_discrete,
    consecutive_pairs,
    fit_line,
    identify_pairs,
    noise_floor_threshold,
    spearman_ci,
    state_distance,
    step_kinds,
)
from revtool.pairs.synthetic import room_scans

SCITOS_BOX = {"F": (0.15, 0.0), "B": (-0.15, 0.0), "L": (0.0, math.radians(42)), "R": (0.0, -math.radians(42))}


def room_table(
    n=3000, *, seed=0, scale=1.0, beams=421, sensor_noise=0.0, act_noise=0.0, discrete=None, shuffle=False,
    width=12.0, height=10.0, margin=0.4, episodes=1,
) -> StepTable:  # fmt: skip
    """A ``continuous`` (§4.1.2) or discrete ``random``-pattern run in the room, as a StepTable."""
    rng = np.random.default_rng(seed)
    if discrete is None:
        is_t = rng.random(n) < 0.5
        vec = np.zeros((n, 2))
        vec[is_t, 0] = rng.uniform(-1.0, 1.0, is_t.sum())
        vec[~is_t, 1] = rng.uniform(-1.57, 1.57, (~is_t).sum())
        aset, ids = None, np.full(n, -1)
    else:
        aset = ActionSet(tuple(Action(k, tuple(v)) for k, v in discrete.items()))
        ids = rng.integers(0, len(discrete), n)
        vec = aset.vectors()[ids]
    pose = np.zeros((n + 1, 3))
    pose[0] = (width / 2, height / 2, 0.0)
    for i in range(n):
        px, py, pth = pose[i]
        dt = vec[i, 0] * (1 + act_noise * rng.standard_normal())
        dr = vec[i, 1] * (1 + act_noise * rng.standard_normal())
        nx, ny = px + dt * math.cos(pth), py + dt * math.sin(pth)
        f = 1.0  # stall at the margin: only the feasible fraction of the translation happens
        for c, nc, hi in ((px, nx, width), (py, ny, height)):
            if nc < margin and nc != c:
                f = min(f, (c - margin) / (c - nc))
            if nc > hi - margin and nc != c:
                f = min(f, (hi - margin - c) / (nc - c))
        f = max(0.0, f)
        pose[i + 1] = (px + f * (nx - px), py + f * (ny - py), pth + dr)
    scans = room_scans(pose[:, 0], pose[:, 1], pose[:, 2], width=width, height=height, beams=beams)
    if sensor_noise:
        scans = scans + sensor_noise * rng.standard_normal(scans.shape)
    scans = scans * scale
    if shuffle:
        perm = rng.permutation(n)
        vec, ids = vec[perm], ids[perm]
    return StepTable(
        state_before=scans[:-1], state_after=scans[1:], action_id=ids, action_vec=vec,
        collision=np.zeros(n, bool), collision_known=np.ones(n, bool), t=np.arange(n, dtype=np.int64) * 10**9,
        episode=(np.arange(n) * episodes) // n, channels=tuple(f"s{i}" for i in range(beams)), scale=scale,
        action_set=aset,
    )  # fmt: skip


@pytest.fixture(scope="module")
def continuous():
    return room_table(3000, seed=0, sensor_noise=0.003, act_noise=0.01)


@pytest.fixture(scope="module")
def result(continuous):
    return identify_pairs(continuous)


# --------------------------------------------------------------------------- the thesis' findings


def test_tt_and_rr_rules_are_q_equals_minus_p(result):
    assert result.mode == "continuous"
    for name, key in (("TT", "translation"), ("RR", "rotation")):
        r = result.sets[name]
        assert r.rule, r.reason
        assert abs(r.fit.slope + 1) < 0.1
        assert r.fit.r2 >= 0.8
        assert r.dependence.lo >= 0.5
        assert r.n_identified >= 10
        assert key in result.reverse_pairs.rules
        assert abs(result.reverse_pairs.rules[key].slope + 1) < 0.1
    assert "move by -" in result.sets["TT"].words and "rotate by -" in result.sets["RR"].words
    # the rule's tolerance is the residual |p+q| at which d_rev reaches the threshold
    for name, key in (("TT", "translation"), ("RR", "rotation")):
        thr = result.sets[name].threshold
        tol = result.reverse_pairs.rules[key].tolerance
        assert tol == pytest.approx((thr.value - thr.floor) / thr.slope)
        assert 0 < tol < 0.3


def test_rt_tr_has_no_rule(result):
    r = result.sets["RT-TR"]
    assert not r.rule
    assert r.words == "no rule"
    assert r.reason
    assert r.fit is None or r.fit.r2 < 0.8
    assert set(result.reverse_pairs.rules) == {"translation", "rotation"}


def test_rotations_change_the_scan_more_than_translations(result):
    # Fig. 4.7: rotations produce several times the d_rev of translations; thresholds follow.
    assert result.summary["single_actions"]["rotation_to_translation_ratio"] > 3
    assert result.sets["RR"].threshold.value > 3 * result.sets["TT"].threshold.value


def test_identified_pairs_are_below_their_threshold_and_near_zero_sum(result):
    pt = result.pairs
    for code, name in enumerate(("TT", "RR")):
        m = (pt.set == code) & pt.identified
        assert m.sum() == result.sets[name].n_identified
        assert (pt.d_rev[m] < result.sets[name].threshold.value).all()
        # the identified pairs cluster near p + q = 0
        assert np.median(pt.d_act[m]) < 0.25 * np.median(pt.d_act[pt.set == code])


def test_thresholds_scale_by_1000_with_the_readings(continuous, result):
    big = room_table(3000, seed=0, sensor_noise=0.003, act_noise=0.01, scale=1000.0)
    r2 = identify_pairs(big)
    for name in ("TT", "RR", "RT-TR"):
        a, b = result.sets[name], r2.sets[name]
        assert b.threshold.value == pytest.approx(1000 * a.threshold.value, rel=1e-9)
        assert b.threshold.paper == pytest.approx(1000 * a.threshold.paper)
        assert b.n_identified == a.n_identified
        assert b.rule == a.rule
    np.testing.assert_array_equal(r2.pairs.identified, result.pairs.identified)


def test_shuffled_actions_give_no_rule():
    r = identify_pairs(room_table(3000, seed=0, sensor_noise=0.003, act_noise=0.01, shuffle=True))
    for name in ("TT", "RR", "RT-TR"):
        assert not r.sets[name].rule, name
        assert r.sets[name].words == "no rule"
        assert abs(r.sets[name].dependence.rho) < 0.2
    assert r.reverse_pairs.rules == {}


def test_manual_thresholds_override(continuous):
    r = identify_pairs(continuous, PairParams(eps_t=10.0, eps_r=100.0))
    assert r.sets["TT"].threshold.method == "manual"
    assert r.sets["TT"].threshold.value == 10.0
    assert r.sets["RR"].threshold.value == 100.0
    assert r.sets["RT-TR"].threshold.value == 100.0
    tt_inf = (r.pairs.set == 0) & r.pairs.informative
    auto = noise_floor_threshold(r.pairs.d_act[tt_inf], r.pairs.d_rev[tt_inf]).value
    assert r.sets["TT"].threshold.auto_value == pytest.approx(auto)  # reported beside the override
    pt = r.pairs
    tt = (pt.set == 0) & pt.informative
    assert r.sets["TT"].n_identified == int((tt & (pt.d_rev < 10.0)).sum())


def test_episode_boundaries_split_pairs():
    tab = room_table(200, seed=1, episodes=4)
    idx = consecutive_pairs(tab)
    assert len(idx) == 200 - 4
    assert (tab.episode[idx] == tab.episode[idx + 1]).all()


def test_permuting_channels_changes_nothing(continuous, result):
    perm = np.random.default_rng(3).permutation(continuous.n_channels)
    r = identify_pairs(continuous.with_channels(perm))
    np.testing.assert_allclose(r.pairs.d_rev, result.pairs.d_rev, rtol=1e-12)
    for name in ("TT", "RR", "RT-TR"):
        assert r.sets[name].threshold.value == pytest.approx(result.sets[name].threshold.value, rel=1e-12)


# --------------------------------------------------------------------------- discrete actions


@pytest.mark.parametrize("beams,room", [(8, (3.0, 3.0)), (4, (1.5, 2.2))], ids=["8-beams", "4-beams-box"])
def test_discrete_reverses_found(beams, room):
    tab = room_table(3000, seed=2, discrete=SCITOS_BOX, beams=beams, width=room[0], height=room[1], margin=0.3, sensor_noise=0.002)
    r = identify_pairs(tab)
    assert r.mode == "discrete"
    assert r.reverse_pairs.kind == "discrete"
    assert dict(r.reverse_pairs.reverse) == {"F": "B", "B": "F", "L": "R", "R": "L"}
    assert r.summary["per_action"]["F"]["score"] < 0.5


def test_discrete_shuffled_finds_no_reverse():
    tab = room_table(3000, seed=2, discrete=SCITOS_BOX, beams=8, width=3.0, height=3.0, margin=0.3, shuffle=True)
    r = analyse_discrete(tab)
    assert dict(r.reverse_pairs.reverse) == {}
    assert all(a["reverse"] is None and a["reason"] for a in r.summary["per_action"].values())


# --------------------------------------------------------------------------- bad input


def test_single_channel_state_is_refused():
    tab = room_table(300, seed=0).with_channels([10])
    with pytest.raises(PairsError, match="1 channel"):
        identify_pairs(tab, source="one.mcap")


def test_no_consecutive_pairs_is_refused():
    tab = room_table(300, seed=0)
    from dataclasses import replace

    lone = replace(tab, episode=np.arange(len(tab)))
    with pytest.raises(PairsError, match="no consecutive action pairs"):
        identify_pairs(lone)
    with pytest.raises(PairsError, match="no consecutive action pairs"):
        analyse_discrete(replace(room_table(300, discrete=SCITOS_BOX, beams=8), episode=np.arange(300)))


def test_discrete_log_refused_for_continuous_analysis():
    tab = room_table(300, seed=0, discrete=SCITOS_BOX, beams=8)
    with pytest.raises(PairsError, match="discrete action set: F, B, L, R"):
        analyse_continuous(tab, source="box.mcap")
    with pytest.raises(PairsError, match=r"box\.mcap"):
        identify_pairs(tab, PairParams(mode="continuous"), source="box.mcap")


def test_continuous_log_refused_for_discrete_analysis():
    with pytest.raises(PairsError, match="no discrete actions"):
        identify_pairs(room_table(300), PairParams(mode="discrete"))


@pytest.mark.parametrize(
    "kw,match",
    [({"distance": "cosine"}, "--distance"), ({"mode": "x"}, "--mode"), ({"eps_t": -1.0}, "--eps-t"), ({"eps_r": math.nan}, "--eps-r")],
)
def test_bad_params(kw, match):
    with pytest.raises(PairsError, match=match):
        PairParams(**kw).validate()


# --------------------------------------------------------------------------- building blocks


@pytest.mark.parametrize("metric", ["manhattan", "euclidean", "sqeuclidean", "chebyshev"])
def test_state_distance_matches_a_naive_loop(metric):
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(50, 7)), rng.normal(size=(40, 7))
    ra, rb = rng.integers(0, 50, 9000), rng.integers(0, 40, 9000)
    d, n_nan = state_distance(a, b, ra, rb, metric)
    ref = {
        "manhattan": lambda u, v: np.abs(u - v).sum(),
        "euclidean": lambda u, v: np.sqrt(((u - v) ** 2).sum()),
        "sqeuclidean": lambda u, v: ((u - v) ** 2).sum(),
        "chebyshev": lambda u, v: np.abs(u - v).max(),
    }[metric]
    np.testing.assert_allclose(d, [ref(a[i], b[j]) for i, j in zip(ra, rb, strict=True)], rtol=1e-12)
    assert n_nan == 0


def test_noise_floor_extrapolates_to_zero_sum():
    rng = np.random.default_rng(5)
    x = rng.random(4000)
    y = 4.0 + 100 * x + rng.normal(0, 0.5, 4000)  # floor 4, noise sd 0.5, residual motion 100/unit
    t = noise_floor_threshold(x, y)
    assert t.floor == pytest.approx(4.0, abs=0.3)
    assert t.spread == pytest.approx(0.5, rel=0.2)
    assert t.value == pytest.approx(4.0 + 3 * 0.5, abs=0.6)
    assert t.n_bin == 200


def test_state_distance_inf_and_nan():
    a = np.array([[1.0, np.inf, 2.0], [np.nan, np.nan, np.nan]])
    b = np.array([[1.0, np.inf, 5.0], [1.0, 1.0, 1.0]])
    d, n_nan = state_distance(a, b, [0, 0, 1], [0, 1, 1], "manhattan", cap=10.0)
    assert d[0] == 3.0  # inf vs inf: no change
    assert d[1] == 0.0 + 9.0 + 1.0  # inf read as the cap (10)
    assert np.isnan(d[2]) and n_nan == 3


def test_step_kinds():
    k = step_kinds(np.array([[0.5, 0], [0, 0.3], [0.2, 0.1], [0, 0]]))
    assert k.tolist() == [1, 2, 0, 0]


def test_fit_line_exact():
    p = np.linspace(-1, 1, 30)
    f = fit_line(p, -p + 0.01)
    assert f.slope == pytest.approx(-1) and f.intercept == pytest.approx(0.01) and f.r2 == pytest.approx(1)
    assert fit_line(np.ones(5), np.arange(5.0)) is None


def test_spearman_ci_brackets_rho_and_detects_independence():
    rng = np.random.default_rng(0)
    x = rng.random(2000)
    dep = spearman_ci(x, x**3 + 0.01 * rng.random(2000))
    assert dep.lo <= dep.rho <= dep.hi and dep.lo > 0.99
    ind = spearman_ci(x, rng.random(2000))
    assert ind.lo < 0 < ind.hi


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    c=st.floats(1e-3, 1e6),
    n=st.integers(5, 400),
)
def test_noise_floor_threshold_is_scale_invariant(seed, c, n):
    rng = np.random.default_rng(seed)
    x = rng.random(n)
    y = 5 * x + rng.random(n)
    t = noise_floor_threshold(x, y)
    assert noise_floor_threshold(x, c * y).value == pytest.approx(c * t.value, rel=1e-9)
    # the action units do not matter (they rescale only the Theil-Sen slope)
    assert noise_floor_threshold(c * x, y).value == pytest.approx(t.value, rel=1e-9, abs=1e-12)
    assert t.value >= t.floor >= 0
