"""The Q-learning baseline (revtool.evaluation.qlearning): tiles, rewards, updates, pre-loading, files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from revtool.core.errors import EvaluationError, ModelFileError
from revtool.core.steptable import Action, ActionSet, StepTable, concat
from revtool.evaluation import qlearning as ql

KHEPERA = ActionSet(
    (Action("F", (0.016, 0.0)), Action("B", (-0.016, 0.0)), Action("L", (0.0, 0.5236)), Action("R", (0.0, -0.5236))),
    {"F": "B", "B": "F", "L": "R", "R": "L"},
)


def make_table(states, actions, collision, *, completed=None, reward=None, aset=KHEPERA, known=True):
    states = np.asarray(states, dtype=np.float64).reshape(len(actions), -1)
    aid = np.array([aset.index(a) for a in actions], dtype=np.int64)
    n = len(aid)
    return StepTable(
        state_before=states,
        state_after=states,
        action_id=aid,
        action_vec=aset.vectors()[aid],
        collision=np.asarray(collision, bool),
        collision_known=np.full(n, known),
        t=np.arange(n) * 10**9,
        episode=np.zeros(n, np.int64),
        channels=tuple(f"s{i}" for i in range(states.shape[1])),
        scale=1000.0,
        action_set=aset,
        completed=completed,
        reward=reward,
    )


def test_tiles_floor_and_reserved_indices():
    x = np.array([[0.0, 167.9, 168.0, -0.1, np.inf, np.nan, -np.inf]])
    t = ql.tiles(x, 168.0)[0]
    assert t[:4].tolist() == [0, 0, 1, -1]
    assert len({int(t[4]), int(t[5]), int(t[6])}) == 3
    assert abs(int(t[4])) > 10**12 and abs(int(t[6])) > 10**12
    per_channel = ql.tiles(np.array([[100.0, 100.0]]), np.array([50.0, 200.0]))[0]
    assert per_channel.tolist() == [2, 0]


def test_unique_rows_is_exact():
    rng = np.random.default_rng(1)
    rows = rng.integers(-3, 3, (2000, 5))
    first, inv = ql.unique_rows(rows)
    assert np.array_equal(rows[first[inv]], rows)
    assert len(first) == len(np.unique(rows, axis=0))


def test_appb_update_by_hand():
    # One tile, one action: rewards +1, +1, -1 (collision, nothing completed), +1.
    t = make_table([[50.0]] * 4, ["F"] * 4, [False, False, True, False], completed=[1, 1, 0, 1])
    res = ql.online_qlearning(t, ql.QParams())
    a = 0.01
    q1 = a * 1
    q2 = q1 + a * (1 - q1)
    q3 = q2 + a * (-1 - q2)
    assert res.q_before.tolist() == [0.0, q1, q2, q3]
    assert res.prediction.tolist() == [-1, 0, 0, 0]  # Q == 0 -> no prediction; Q > 0 -> no collision
    assert res.table.q.tolist() == [q3 + a * (1 - q3)]
    assert res.table.count.tolist() == [4]


def test_appa_update_and_reward_by_hand():
    # appA: Q <- alpha*r + Q, r = (|w1|+|w2|)/100 free, -5 on collision (App. A §III).
    t = make_table([[50.0]] * 3, ["F", "F", "F"], [True, False, False])
    p = ql.QParams(variant="appA", reward="appA")
    r = ql.rewards(t, p)
    w = 0.016 * 12000  # Khepera II: 1/12 mm per decoder unit
    assert r.tolist() == pytest.approx([-5.0, 2 * w / 100, 2 * w / 100])
    res = ql.online_qlearning(t, p)
    assert res.q_before.tolist() == pytest.approx([0.0, -0.5, -0.5 + 0.1 * 3.84])
    assert res.prediction.tolist() == [-1, 1, 1]  # still negative after one free step


def test_appa_rotation_reward_uses_wheel_base():
    t = make_table([[50.0]], ["L"], [False])
    r = ql.rewards(t, ql.QParams(reward="appA", wheel_base=0.053))
    arc = 0.5 * 0.053 * 0.5236 * 12000  # each wheel's arc in decoder units
    assert r[0] == pytest.approx(2 * arc / 100)


def test_appb_reward_proportional_to_unfinished_part():
    t = make_table([[1.0]] * 4, ["F"] * 4, [True, True, True, False], completed=[0.25, np.nan, 1.0, 0.9])
    r = ql.rewards(t, ql.QParams(reward="appB"))
    assert r.tolist() == pytest.approx([-0.75, -1.0, -0.05, 0.9])


def test_logged_reward_needs_values():
    t = make_table([[1.0]] * 2, ["F", "B"], [False, False], reward=[0.5, np.nan])
    with pytest.raises(EvaluationError, match="no logged reward"):
        ql.rewards(t, ql.QParams(reward="logged"))
    t2 = make_table([[1.0]] * 2, ["F", "B"], [False, True], reward=[0.5, -2.0])
    assert ql.rewards(t2, ql.QParams(reward="logged")).tolist() == [0.5, -2.0]


def test_cells_are_tile_and_action():
    # Same tile, different actions are different cells; different tiles of one action too.
    t = make_table([[10.0], [20.0], [200.0], [30.0]], ["F", "B", "F", "F"], [True, False, False, False])
    res = ql.online_qlearning(t, ql.QParams(tile=168))
    # step 3 (tile 0, F) sees step 0's collision; steps 1 and 2 are new cells.
    assert res.prediction.tolist() == [-1, -1, -1, 1]
    assert len(res.table) == 3


def test_no_ground_truth_is_an_error():
    t = make_table([[1.0]], ["F"], [False], known=False)
    with pytest.raises(EvaluationError, match="ground-truth"):
        ql.online_qlearning(t)


def test_bad_params():
    with pytest.raises(EvaluationError, match="variant"):
        ql.QParams(variant="appC")
    with pytest.raises(EvaluationError, match="tile"):
        ql.QParams(tile=0)
    with pytest.raises(EvaluationError, match="reward"):
        ql.QParams(reward="bonus")
    with pytest.raises(EvaluationError, match="3 tile sizes"):
        ql.QParams(tile=(1.0, 2.0, 3.0)).tile_sizes(2)


def _random_table(seed: int, n: int, d: int) -> StepTable:
    rng = np.random.default_rng(seed)
    states = rng.integers(0, 5, (n, d)) * 100.0
    actions = [KHEPERA.names[i] for i in rng.integers(0, 4, n)]
    return make_table(states, actions, rng.random(n) < 0.3, completed=rng.random(n))


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n=st.integers(1, 300),
    d=st.integers(1, 4),
    variant=st.sampled_from(ql.VARIANTS),
    reward=st.sampled_from(["appA", "appB"]),
    tile=st.sampled_from([50.0, 168.0, 1000.0]),
)
def test_matches_naive_reference(seed, n, d, variant, reward, tile):
    t = _random_table(seed, n, d)
    p = ql.QParams(variant=variant, reward=reward, tile=tile)
    res = ql.online_qlearning(t, p)
    ref = ql.reference_qlearning(t, p)
    assert np.array_equal(res.q_before, ref)
    assert np.array_equal(res.prediction, ql.sign_prediction(ref))


@pytest.mark.parametrize("variant", ql.VARIANTS)
def test_preloaded_table_continues_learning(variant):
    # Pre-loading the table of log A and running on log B == one pass over A then B.
    a, b = _random_table(3, 400, 3), _random_table(4, 300, 3)
    p = ql.QParams(variant=variant, tile=168)
    prior = ql.fit_qtable(a, p)
    on_b = ql.online_qlearning(b, p, prior=prior)
    both = ql.online_qlearning(concat([a, b]), p)
    assert np.array_equal(on_b.q_before, both.q_before[len(a):])
    assert len(on_b.table) == len(both.table)


def test_qtable_save_load_lookup(tmp_path):
    t = _random_table(5, 500, 3)
    p = ql.QParams(tile=(100.0, 168.0, 250.0), variant="appA", reward="appA")
    qt = ql.fit_qtable(t, p)
    path = qt.save(tmp_path / "q.revtool")
    back = ql.QTable.load(path)
    assert back.params == qt.params
    assert back.channels == qt.channels and back.action_set == qt.action_set
    assert np.array_equal(back.q, qt.q) and np.array_equal(back.tile_index, qt.tile_index)
    # lookup: the learned Q of visited cells, 0 elsewhere
    got = back.lookup(t.state_before[:50], t.action_id[:50])
    cell = {(*row.tolist(), int(a)): q for row, a, q in zip(qt.tile_index, qt.action, qt.q, strict=True)}
    want = [cell.get((*ql.tiles(s[None], np.array(p.tile))[0].tolist(), int(a)), 0.0)
            for s, a in zip(t.state_before[:50], t.action_id[:50], strict=True)]
    assert got.tolist() == want
    assert back.lookup(np.array([[1e9, 1e9, 1e9]]), np.array([0])).tolist() == [0.0]
    with pytest.raises(Exception, match="already exists"):
        qt.save(path)


def test_qtable_damaged_file(tmp_path):
    path = ql.fit_qtable(_random_table(6, 50, 2)).save(tmp_path / "q.revtool")
    import zipfile

    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("arrays.npz")
    data = bytearray(path.read_bytes())
    data[info.header_offset + 30 + len(info.filename) + info.compress_size // 2] ^= 0xFF  # inside the arrays
    bad = tmp_path / "bad.revtool"
    bad.write_bytes(bytes(data))
    with pytest.raises(ModelFileError):
        ql.QTable.load(bad)


def test_preloaded_table_must_match_channels():
    prior = ql.fit_qtable(_random_table(7, 50, 2))
    with pytest.raises(EvaluationError, match="state channels"):
        ql.online_qlearning(_random_table(8, 50, 3), prior=prior)


def test_continuous_actions_keyed_by_vector():
    aset = ActionSet((Action("F", (0.1, 0.0)),))
    n = 4
    t = StepTable(
        state_before=np.zeros((n, 1)), state_after=np.zeros((n, 1)), action_id=np.full(n, -1),
        action_vec=np.array([[0.3, 0.0], [0.2, 0.0], [0.3, -0.0], [0.2, 0.0]]),
        collision=np.array([True, False, False, False]), collision_known=np.ones(n, bool),
        t=np.arange(n), episode=np.zeros(n), channels=("s0",), action_set=aset,
    )
    res = ql.online_qlearning(t)
    assert res.prediction.tolist() == [-1, -1, 1, 0]
    keys = ql.action_keys(t)
    assert keys[0] == keys[2] and keys[1] == keys[3] and np.all(keys < 0)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10**6), perm_seed=st.integers(0, 100))
def test_channel_permutation_leaves_predictions_unchanged(seed, perm_seed):
    t = _random_table(seed, 200, 4)
    perm = np.random.default_rng(perm_seed).permutation(4)
    a = ql.online_qlearning(t, ql.QParams(tile=150)).prediction
    b = ql.online_qlearning(t.with_channels(perm), ql.QParams(tile=150)).prediction
    assert np.array_equal(a, b)
