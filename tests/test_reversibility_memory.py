"""Learn + assess in bounded memory (issue 31 item 1): the pieces give the values of one pass.

Every cut of a full-size temporary (Gram blocks of the ε_orig statistic, d_rev, the fast
pass's decisions, the state checks) computes the same bytes as before; the reversal states
of an extracted model are the table's rows, not copies; and the peak RSS of learn + assess
stays a bounded multiple of the step table.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from revtool.core.distances import Distance
from revtool.core.errors import ModelError
from revtool.reversibility import ReversibilityModel, ReversibilityParams, fast, online_assess, thresholds
from revtool.reversibility.memory import Reversibilities, extract
from revtool.reversibility.prepare import check_states
from revtool.reversibility.synthetic import khepera_like, scan_room


def _one_block(xs: np.ndarray, sq: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """The Gram minimum as the code computed it before it was split into column pieces."""
    n = int(pb[-1])
    g = sq[None, :n] + sq[pb][:, None] - 2.0 * (xs[pb] @ xs[:n].T)
    g[np.arange(n)[None, :] >= pb[:, None]] = np.inf
    out: np.ndarray = g.min(axis=1)
    return out


@pytest.mark.parametrize("dim", [2, 8, 30, 421])
def test_gram_pieces_give_the_one_block_values(dim: int) -> None:
    rng = np.random.default_rng(dim)
    n = 60_000 if dim < 100 else 30_000
    xs = rng.normal(size=(n, dim)) * 1000.0
    sq = np.einsum("ij,ij->i", xs, xs)
    for rows in (1, 7, 63, 64, 100, 250, 256):
        pb = np.sort(rng.choice(np.arange(1, n), size=rows, replace=False))
        pieces = thresholds.gram_pieces(rows, int(pb[-1]))
        assert pieces[0][0] == 0 and pieces[-1][1] == int(pb[-1])
        assert all(b - a >= thresholds.GRAM_CHUNK_MIN_COLS // 2 for a, b in pieces)
        assert thresholds._gram_min(xs, sq, pb).tobytes() == _one_block(xs, sq, pb).tobytes()


def test_gram_pieces_split_only_large_blocks() -> None:
    assert thresholds.gram_pieces(63, 10**6) == [(0, 10**6)]  # few rows: one BLAS call, as before
    assert thresholds.gram_pieces(256, 10_000) == [(0, 10_000)]
    pieces = thresholds.gram_pieces(256, 100_003)
    assert len(pieces) > 1 and all(a % 1024 == 0 for a, _ in pieces)


def test_reversal_states_are_the_tables_rows() -> None:
    tab = khepera_like(3000, seed=4)
    rev = extract(tab, tab.action_set.reverse_ids())
    k = rev.step
    assert np.array_equal(rev.s_interim, tab.state_after[k]) and np.array_equal(rev.s_final, tab.state_after[k + 1])
    sub = rev.select(np.arange(0, len(rev), 3))
    assert np.array_equal(sub.s_final, rev.s_final[::3]) and np.array_equal(sub.s_init, rev.s_init[::3])
    back = pickle.loads(pickle.dumps(rev))  # sent as plain arrays
    assert np.array_equal(back.s_interim, rev.s_interim) and np.array_equal(back.s_final, rev.s_final)
    eager = Reversibilities(rev.s_init, rev.s_interim, rev.s_final, rev.a_fwd, rev.a_rev, rev.step, rev.available_from)
    assert eager.reversal_distances(Distance("euclidean")).tobytes() == rev.reversal_distances(Distance("euclidean")).tobytes()


@pytest.mark.parametrize(("make", "name"), [(lambda: khepera_like(20_000, seed=5), "euclidean"),
                                            (lambda: khepera_like(20_000, seed=5), "manhattan"),
                                            (lambda: scan_room(800, seed=3), "sqeuclidean")])
def test_reversal_distances_in_pieces(monkeypatch: pytest.MonkeyPatch, make, name: str) -> None:
    tab = make()
    rev = extract(tab, tab.action_set.reverse_ids())
    dist = Distance(name)
    whole = dist._rowwise_piece(rev.s_final, rev.s_init)  # one pass over every pair
    from revtool.core import distances
    from revtool.reversibility import memory

    monkeypatch.setattr(memory, "ROWWISE_ELEMS", 3 * tab.n_channels + 1)  # pieces of 3 rows
    monkeypatch.setattr(distances, "ROWWISE_ELEMS", 5 * tab.n_channels)
    assert rev.reversal_distances(dist).tobytes() == whole.tobytes()
    assert dist.rowwise(rev.s_final, rev.s_init).tobytes() == whole.tobytes()


def test_check_states_in_pieces_names_the_first_bad_step(monkeypatch: pytest.MonkeyPatch) -> None:
    from revtool.reversibility import prepare

    tab = khepera_like(500, seed=1)
    states = np.array(tab.state_before)
    states[[321, 322, 400], [2, 0, 5]] = [np.nan, np.inf, -np.inf]
    monkeypatch.setattr(prepare, "CHECK_ELEMS", 8 * 50)  # 50 rows a piece
    with pytest.raises(ModelError, match=r"3 step\(s\) have NaN/inf states \(first: step 321, state before, channel"):
        check_states(tab, states, "state before")
    check_states(tab, tab.state_before, "state before")


def _result_bytes(tab, params: ReversibilityParams) -> bytes:
    model = ReversibilityModel.fit(tab, params)
    res = online_assess(tab, params, resolved=model.resolved, prepared=model.prepared)
    arrays = model.arrays()
    return b"".join(np.ascontiguousarray(x).tobytes() for x in (
        res.v_rev, res.prediction, res.n_selected, res.n_selected_exact, *(arrays[k] for k in sorted(arrays))))


@pytest.mark.parametrize(("make", "params"), [
    (lambda: khepera_like(12_000, seed=2), ReversibilityParams()),
    (lambda: khepera_like(12_000, seed=2), ReversibilityParams(distance="scaled", exact=True)),
    (lambda: scan_room(1500, seed=2), ReversibilityParams()),
])
def test_decisions_in_pieces_are_the_same_bytes(monkeypatch: pytest.MonkeyPatch, make, params) -> None:
    tab = make()
    once = _result_bytes(tab, params)
    monkeypatch.setattr(fast, "DECIDE_ELEMS", 64)  # the decisions in pieces of a few rows
    assert _result_bytes(tab, params) == once


def _peak_rss() -> int | None:
    try:
        with open("/proc/self/status") as fh:
            return next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return None


def test_learn_and_assess_peak_is_bounded_by_the_table() -> None:
    """200 000 steps x 8 channels: the call adds at most 2x the step table's size to the RSS
    (measured 1.1x here, 0.6x at 10^6 steps, where the fixed-size pieces weigh less; before
    the temporaries were cut, 5.3x at 10^6)."""
    tab = khepera_like(200_000, seed=1)
    size = sum(a.nbytes for a in (tab.state_before, tab.state_after, tab.action_id, tab.action_vec, tab.collision,
                                  tab.t, tab.episode))
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pytest.skip("no VmHWM reset on this system")
    before = _peak_rss()
    if before is None:
        pytest.skip("no VmHWM on this system")
    model = ReversibilityModel.fit(tab, ReversibilityParams())
    res = online_assess(tab, ReversibilityParams(), resolved=model.resolved, prepared=model.prepared)
    peak = _peak_rss()
    assert peak is not None and len(res.prediction) == len(tab)
    assert peak - before <= 2.0 * size, f"learn + assess added {(peak - before) / 2**20:.0f} MiB for a {size / 2**20:.0f} MiB table"


@pytest.mark.parametrize("where", [0, -1])
def test_abs_max_in_pieces_keeps_a_nan_wherever_it_is(monkeypatch, where):
    """One np.max over all rows gives NaN for a NaN anywhere: so do the pieces' maxima."""
    monkeypatch.setattr(fast, "CHUNK_ELEMS", 16)
    x = np.ones((40, 4))
    x[where, 2] = np.nan
    assert np.isnan(fast._abs_max(Distance("euclidean"), x))
    assert fast._abs_max(Distance("euclidean"), np.ones((40, 4)) * -3) == 3.0
    assert fast._abs_max(Distance("euclidean"), np.zeros((0, 4))) == 0.0
