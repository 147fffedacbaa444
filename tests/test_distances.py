"""One d_rev for the model, its runtime and the pair analysis (revtool.core.distances)."""

from __future__ import annotations

import numpy as np
import pytest

from revtool.core.distances import DISTANCES, MODEL_DISTANCES, PAIR_DISTANCES, Distance, paired
from revtool.pairs import state_distance
from revtool.reversibility import ReversibilityModel, ReversibilityParams
from revtool.reversibility.synthetic import khepera_like, scan_room

TABLES = {"khepera-8ch": lambda: khepera_like(400, seed=3), "room-421beams": lambda: scan_room(120, seed=3)}
SHARED = sorted(set(MODEL_DISTANCES) & set(PAIR_DISTANCES))


def test_the_shared_distances():
    assert SHARED == ["euclidean", "manhattan", "sqeuclidean"]
    assert set(MODEL_DISTANCES) | set(PAIR_DISTANCES) == set(DISTANCES)


@pytest.mark.parametrize("metric", SHARED)
@pytest.mark.parametrize("make", TABLES.values(), ids=TABLES.keys())
def test_model_and_pair_analysis_give_the_same_bits(make, metric):
    """A reversibility's d_rev in the model is the pair analysis' d_rev of that step pair, bit for bit."""
    table = make()
    model = ReversibilityModel.fit(table, ReversibilityParams(distance=metric, eps_orig=1.0, eps_rev=1.0))
    k = model.rev.step
    assert len(k) > 10
    d_pairs, n_nan = state_distance(table.state_after, table.state_before, k + 1, k, metric)
    assert n_nan == 0
    assert d_pairs.tobytes() == np.asarray(model.d_rev).tobytes()


@pytest.mark.parametrize("metric", DISTANCES)
@pytest.mark.parametrize("width", [3, 8, 24, 25, 421])
def test_paired_is_rowwise_on_finite_rows(metric, width):
    rng = np.random.default_rng(width)
    a, b = rng.normal(size=(60, width)), rng.normal(size=(50, width))
    ra, rb = rng.integers(0, 60, 5000), rng.integers(0, 50, 5000)
    w = rng.random(width) if metric == "scaled" else None
    dist = Distance(metric, w)
    d, _ = paired(dist, a, b, ra, rb)
    assert d.tobytes() == dist.rowwise(a[ra], b[rb]).tobytes()
    # the runtime's query form: distances of memory rows to one state
    assert dist.to_point(a, b[0]).tobytes() == dist.rowwise(a, np.repeat(b[:1], len(a), axis=0)).tobytes()


def test_runtime_uses_the_same_formula(tmp_path):
    from revtool import runtime

    table = khepera_like(400, seed=4)
    model = ReversibilityModel.fit(table, ReversibilityParams())
    rt = runtime.load(model.save(tmp_path / "k.rmodel"))
    assert isinstance(rt.dist, Distance) and rt.dist.name == model.dist.name
    for i in range(0, 400, 37):
        for action in model.action_set.names:
            v_rt, _ = rt.assess(table.state_before[i], action)
            v_model = model.assess(table.state_before[i], action).irreversibility
            assert np.asarray(v_rt).tobytes() == np.asarray(v_model).tobytes()
