"""The world-model-free model: Fig. 4.3 semantics, naive == fast, thresholds, model files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_reversibility_helpers import FBLR, chain, table

from revtool.core.errors import ModelError, ModelFileError, UsageError
from revtool.files import modelfile
from revtool.reversibility import ReversibilityModel, ReversibilityParams, extract, online_assess
from revtool.reversibility import fast as fast_mod
from revtool.reversibility.memory import AVAILABLE_LAG
from revtool.reversibility.naive import rank_weights, weighted_vrev
from revtool.reversibility.synthetic import khepera_like
from revtool.reversibility.thresholds import auto_eps_rev, otsu


def P(**kw) -> ReversibilityParams:
    return ReversibilityParams(**kw)


# -- the thesis' worked example (§3.3.1, Fig. 3.2) -----------------------------------------
def test_thesis_proximity_example():
    # one sensor, "move 10 forward" (F) / "10 back" (B), Manhattan, eps_rev = eps_orig = 0.5
    # case 1 from 12: ((12), [+10], (2), [-10], (12)) holds; case 2 from 8: ((8), +10, (0), -10, (10)) fails
    tab = table([12, 2, 8, 0], [2, 12, 0, 10], ["F", "B", "F", "B"], episode=np.array([0, 0, 1, 1]))
    model = ReversibilityModel.fit(tab, P(eps_orig=0.5, eps_rev=0.5, distance="manhattan"))
    assert len(model) == 2 and list(model.d_rev) == [0.0, 2.0]
    a = model.assess([11.6], "F")  # selects the reversibility from 12 only
    assert (a.irreversibility, a.reward, a.prediction, a.undo, a.n_selected) == (0.0, 0.5, 0, ("B",), 1)
    b = model.assess([8.2], "F")  # selects the failed one: collision predicted
    assert b.irreversibility == 2.0 and b.prediction == 1 and b.reward == -1.5
    c = model.assess([5.0], "F")  # nothing within eps_orig: no prediction
    assert np.isnan(c.irreversibility) and c.prediction == -1 and c.n_selected == 0
    assert model.assess([12.0], "B").prediction == -1  # no reversibility starts with B


def test_rank_weights_one_over_i_cubed():
    assert np.allclose(rank_weights(4), [1, 1 / 8, 1 / 27, 1 / 64])
    assert weighted_vrev(np.array([3.0, 1.0, 0.0])) == pytest.approx((3 + 1 / 8) / (1 + 1 / 8 + 1 / 27))


def test_sorting_by_d_orig_and_weights():
    # three F/B reversibilities from states 0, 10, 20 with d_rev 4, 2, 1; query at 9 ranks them 10, 0, 20
    s = [[0], [1], [4], [10], [11], [12], [20], [21], [21]]
    tab = chain(s, ["F", "B", "L", "F", "B", "R", "F", "B"])
    model = ReversibilityModel.fit(tab, P(eps_orig=100, eps_rev=1, distance="manhattan"))
    assert sorted(model.d_rev.tolist()) == [1.0, 2.0, 4.0]
    a = model.assess([9.0], "F")
    assert a.irreversibility == pytest.approx((2 + 4 / 8 + 1 / 27) / (1 + 1 / 8 + 1 / 27))


def test_online_availability_rule_fig_4_3():
    # rows 0 (F), 1 (B) form a reversibility; it completes at s_2 and is first used at row 3
    # (B at row 1, F at row 2 would be a reversal too: a new episode starts at row 2)
    tab = table([[0.0], [1.0], [0.0], [0.0], [0.0]], [[1.0], [0.0], [0.0], [0.0], [0.0]], ["F", "B", "F", "F", "F"],
                episode=np.array([0, 0, 1, 1, 1]))
    rev = extract(tab, FBLR.reverse_ids())
    assert rev.step.tolist() == [0] and rev.available_from.tolist() == [AVAILABLE_LAG] == [3]
    for method in ("naive", "fast"):
        res = online_assess(tab, P(eps_orig=5, eps_rev=0.5, method=method))
        assert res.n_selected.tolist() == [0, 0, 0, 1, 1]
        assert res.prediction.tolist() == [-1, -1, -1, 0, 0]


def test_reversals_do_not_cross_episodes():
    tab = table([[0], [1]], [[1], [0]], ["F", "B"], episode=np.array([0, 1]))
    assert len(extract(tab, FBLR.reverse_ids())) == 0
    with pytest.raises(ModelError, match="no reversal"):
        ReversibilityModel.fit(tab, P(eps_orig=1, eps_rev=1))


# -- fast == naive -------------------------------------------------------------------------
def _compare(tab, params, prior=None):
    naive = online_assess(tab, ReversibilityParams(**{**params.to_dict(), "method": "naive"}), prior=prior)
    fast = online_assess(tab, params, prior=prior)
    exact = online_assess(tab, ReversibilityParams(**{**params.to_dict(), "exact": True}), prior=prior)
    assert np.array_equal(naive.prediction, fast.prediction)
    assert np.array_equal(naive.prediction, exact.prediction)
    has = ~np.isnan(naive.v_rev)
    assert np.array_equal(has, ~np.isnan(fast.v_rev))
    # exact: bit-identical v_rev and counts; fast: within its certified bound, counts where exact
    assert np.array_equal(naive.v_rev[has], exact.v_rev[has]) and np.array_equal(naive.n_selected, exact.n_selected)
    assert np.all(np.abs(naive.v_rev[has] - fast.v_rev[has]) <= fast.stats["max_bound"] * (1 + 1e-9) + 1e-9)
    nx = fast.n_selected_exact
    assert np.array_equal(naive.n_selected[nx], fast.n_selected[nx])
    assert np.all(fast.n_selected[~nx] <= naive.n_selected[~nx])
    return naive, fast


states_st = st.integers(2, 120).flatmap(lambda n: st.tuples(
    st.lists(st.lists(st.integers(0, 6), min_size=2, max_size=2), min_size=n + 1, max_size=n + 1),
    st.lists(st.sampled_from("FBLR"), min_size=n, max_size=n),
))


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=states_st, k=st.integers(1, 4), eps_orig=st.sampled_from([0.5, 2.0, 4.5, 100.0]),
       eps_rev=st.sampled_from([0.5, 1.0, 2.5]), distance=st.sampled_from(["euclidean", "sqeuclidean", "manhattan"]),
       pairs=st.booleans())
def test_fast_equals_naive_random_logs(monkeypatch, data, k, eps_orig, eps_rev, distance, pairs):
    monkeypatch.setattr(fast_mod, "MIN_TREE", 2)  # exercise trees, escalation and ties on tiny data
    states, actions = data
    actions = list(actions)
    if pairs:  # the Fig. 4.2 pattern: random, its reverse, random
        rev = {"F": "B", "B": "F", "L": "R", "R": "L"}
        for i in range(1, len(actions), 3):
            actions[i] = rev[actions[i - 1]]
    tab = chain(np.array(states, dtype=float), actions)
    if len(extract(tab, FBLR.reverse_ids())) == 0:
        return
    _compare(tab, P(eps_orig=eps_orig, eps_rev=eps_rev, distance=distance, k=k))


@pytest.mark.slow
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), k=st.sampled_from([1, 4, 16]),
       setting=st.sampled_from(["auto", "paper", "manhattan", "noise-aware", "scaled"]))
def test_fast_equals_naive_simulated_logs(monkeypatch, seed, k, setting):
    monkeypatch.setattr(fast_mod, "MIN_TREE", 16)
    tab = khepera_like(900, seed=seed)
    params = {
        "auto": P(k=k),
        "paper": P(eps_orig=11000, eps_rev=10000, distance="sqeuclidean", k=k),
        "manhattan": P(distance="manhattan", k=k),
        "noise-aware": P(predictor="noise-aware", k=k),
        "scaled": P(distance="scaled", k=k),
    }[setting]
    naive, _fast = _compare(tab, params)
    assert (naive.prediction >= 0).mean() > 0.5


@pytest.mark.slow
def test_fast_uses_trees_and_escalates_on_a_real_sized_log(monkeypatch):
    tab = khepera_like(6000, seed=7)
    _naive, fast = _compare(tab, P(eps_orig=11000, eps_rev=10000, distance="sqeuclidean", k=2))
    assert fast.stats["trees"] > 0 and fast.stats["escalated"] > 0
    assert fast.stats["max_bound"] > 0


def test_prior_model_is_preloaded_experience():
    train, test = khepera_like(1500, seed=1), khepera_like(600, seed=2)
    prior = ReversibilityModel.fit(train, P())
    _naive, fast = _compare(test, P(), prior=prior)
    alone = online_assess(test, P())
    assert fast.prediction[0] >= 0 and alone.prediction[0] == -1  # predictions from the first step
    assert fast.eps_rev == prior.eps_rev and fast.eps_orig == prior.eps_orig  # prior's thresholds
    assert fast.stats["prior_reversibilities"] == len(prior)


def test_permuting_channels_keeps_euclidean_predictions():
    tab = khepera_like(1200, seed=3)
    perm = np.random.default_rng(0).permutation(tab.n_channels)
    a = online_assess(tab, P(eps_orig=30, eps_rev=8))
    b = online_assess(tab.with_channels(perm), P(eps_orig=30, eps_rev=8))
    assert np.array_equal(a.prediction, b.prediction)


def test_paper_setting_and_scale_flag(tmp_path):
    from logfactory import write_log

    from revtool.logs import TopicMap, read_steps
    from revtool.reversibility.synthetic import KHEPERA_ACTIONS, REVERSE

    tab = khepera_like(1500, seed=4)  # readings in mm (scale 1000)
    res = online_assess(tab, P(eps_orig=11000, eps_rev=10000, distance="sqeuclidean"))
    assert res.eps_orig == 11000 and res.eps_rev == 10000
    # --scale 1 (applied where the log is read) expresses readings in metres: the same
    # squared thresholds select everything
    log = write_log(tmp_path / "k.mcap", (tab.state_before, tab.state_after), list(tab.action_names()),
                    collisions=tab.collision, action_set=KHEPERA_ACTIONS, reverse=REVERSE, scale=1000.0)
    metres = read_steps(log, TopicMap(scale=1.0))
    assert metres.scale == 1.0 and np.allclose(metres.state_before * 1000, tab.state_before, rtol=1e-6)
    res_m = online_assess(metres, P(eps_orig=11000, eps_rev=10000, distance="sqeuclidean"))
    assert (res_m.prediction == 1).sum() == 0
    ok = (res.prediction >= 0) & ((res.prediction == 1) == tab.collision)
    assert ok[len(ok) // 2 :].mean() > 0.6


# -- thresholds ----------------------------------------------------------------------------
def test_auto_eps_rev_splits_two_modes():
    rng = np.random.default_rng(0)
    d = np.concatenate([rng.lognormal(0, 0.3, 900), rng.lognormal(4, 0.3, 100)])
    eps, info = auto_eps_rev(d)
    assert 1.5 < eps < 40 and info["separability"] > 0.8  # between the modes (1 and e^4)
    assert info["fraction_above"] == pytest.approx(0.1, abs=0.01)
    eps1, info1 = auto_eps_rev(np.array([0.0, 0.0, 2.0]))
    assert eps1 == 2.0 and info1["fraction_above"] == 0.0
    cut, eta = otsu(np.array([0.0, 0.0, 1.0, 1.0]))
    assert 0 < cut < 1 and eta == pytest.approx(1.0)


def test_auto_thresholds_reported_and_sensible():
    tab = khepera_like(3000, seed=5)
    model = ReversibilityModel.fit(tab)
    th = model.resolved.thresholds
    assert th["eps_rev"]["method"].startswith("otsu") and th["eps_orig"]["method"].startswith("quantile")
    failed = model.d_rev > model.eps_rev
    collided = tab.collision[model.rev.step]
    assert (failed == collided).mean() > 0.85  # the d_rev split finds the collisions
    res = online_assess(tab)
    ok = (res.prediction >= 0) & ((res.prediction == 1) == tab.collision)
    assert ok[-1000:].mean() > 0.7


def test_noise_aware_drops_constant_channels():
    tab = khepera_like(1500, seed=6)
    const = np.hstack([tab.state_before, np.full((len(tab), 1), 5.0)])
    t2 = table(const, np.hstack([tab.state_after, np.full((len(tab), 1), 5.0)]), tab.action_id, collision=tab.collision)
    model = ReversibilityModel.fit(t2, P(predictor="noise-aware"))
    assert model.dist.name == "scaled" and model.dist.weights[-1] == 0.0
    assert model.resolved.thresholds["weights"]["dropped_channels"] == [tab.n_channels]


# -- model files ---------------------------------------------------------------------------
def test_model_roundtrip(tmp_path):
    tab = khepera_like(800, seed=8)
    model = ReversibilityModel.fit(tab, P(distance="scaled"))
    path = model.save(tmp_path / "k.rmodel")
    back = ReversibilityModel.load(path)
    assert back.eps_rev == model.eps_rev and back.eps_orig == model.eps_orig and len(back) == len(model)
    for i in range(0, 60, 7):
        assert back.assess(tab.state_before[i], int(tab.action_id[i])) == model.assess(tab.state_before[i], int(tab.action_id[i]))
    p1 = model.assess_many(tab.state_before, tab.action_id).prediction
    p2 = back.assess_many(tab.state_before, tab.action_id, exact=True).prediction
    assert np.array_equal(p1, p2)
    manifest, _ = modelfile.load(path, "reversibility")
    assert manifest["metrics"]["reversibilities"] == len(model)


def test_model_file_damage_and_newer_version(tmp_path):
    tab = khepera_like(300, seed=9)
    path = ReversibilityModel.fit(tab).save(tmp_path / "k.rmodel")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (tmp_path / "bad.rmodel").write_bytes(bytes(raw))
    with pytest.raises(ModelFileError):
        ReversibilityModel.load(tmp_path / "bad.rmodel")
    manifest, arrays = modelfile.load(path)
    newer = {k: v for k, v in manifest.items() if k not in ("format", "format_version", "kind", "revtool_version", "arrays", "arrays_sha256")}
    newer["model_version"] = 99
    modelfile.save(tmp_path / "new.rmodel", "reversibility", newer, arrays)
    with pytest.raises(ModelFileError, match="newer"):
        ReversibilityModel.load(tmp_path / "new.rmodel")


# -- bad input -----------------------------------------------------------------------------
def test_bad_inputs():
    good = khepera_like(200, seed=1)
    model = ReversibilityModel.fit(good)
    with pytest.raises(ModelError, match="channel"):
        model.assess(np.zeros(3), "F")
    with pytest.raises(ModelError, match="unknown action"):
        model.assess(good.state_before[0], "X")
    with pytest.raises(ModelError, match="NaN"):
        model.assess(np.full(8, np.nan), "F")
    sb = good.state_before.copy()
    sb[17, 3] = np.nan
    nan_tab = table(sb, good.state_after, good.action_id)
    with pytest.raises(ModelError, match=r"NaN/inf states .*step 17"):
        online_assess(nan_tab)
    with pytest.raises(ModelError, match="no steps"):
        ReversibilityModel.fit(good.select(np.zeros(0, dtype=int)))
    with pytest.raises(ModelError, match="no reversal"):
        online_assess(chain([[0], [1], [2]], ["F", "F"]))
    with pytest.raises(UsageError, match="eps_orig"):
        P(eps_orig=-1)
    with pytest.raises(UsageError, match="distance"):
        P(distance="cosine")


@pytest.mark.slow
@pytest.mark.parametrize("proj_min", [40, 10**9], ids=["pca-tree", "gram"])
def test_fast_equals_naive_many_beams(monkeypatch, proj_min):
    from revtool.reversibility.synthetic import scan_room

    monkeypatch.setattr(fast_mod, "PROJ_MIN", proj_min)
    tab = scan_room(700, seed=3, n_beams=61)
    _naive, fast = _compare(tab, P(k=2))
    assert fast.stats["escalated"] >= 0
    _compare(tab, P(distance="scaled", k=4))
    _compare(tab, P(eps_orig=1e12, eps_rev=2e6, distance="sqeuclidean", k=1))
