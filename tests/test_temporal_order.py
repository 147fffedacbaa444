"""The temporal-order (precedence) estimator: self-supervised, online, pre-loaded (issue 14)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from revtool import evaluation as ev
from revtool.evaluation.methods import temporal
from revtool.reversibility.synthetic import khepera_like


@pytest.fixture(scope="module")
def table():
    return khepera_like(260, seed=3)


@pytest.fixture(scope="module")
def full(table):
    return temporal.run(table, ev.MethodContext())


@pytest.mark.slow
def test_never_reads_the_collision_flag(table, full):
    rng = np.random.default_rng(0)
    scrambled = dataclasses.replace(table, collision=rng.permutation(table.collision))
    a, b = full, temporal.run(scrambled, ev.MethodContext())
    assert not ev.get("temporal-order").uses_labels
    assert np.array_equal(a.prediction, b.prediction) and np.array_equal(a.score, b.score, equal_nan=True)


def test_online_uses_only_earlier_steps(table, full):
    m = 200
    head = temporal.run(table.select(np.arange(m)), ev.MethodContext())
    assert np.array_equal(full.score[:m], head.score, equal_nan=True)
    assert (full.prediction[: temporal.MIN_STEPS] == -1).all() and (full.prediction[temporal.MIN_STEPS:] >= 0).all()
    assert full.info["fits"] == 3  # at steps 100, 150, 225
    s = full.score[temporal.MIN_STEPS:]
    assert ((s >= 0) & (s <= 1)).all()
    assert np.array_equal(full.prediction[temporal.MIN_STEPS:], (s > temporal.BETA).astype(np.int8))


@pytest.mark.slow
def test_preloaded_predicts_from_the_first_step_and_is_deterministic(table):
    train = khepera_like(150, seed=4)
    a = temporal.run(table, ev.MethodContext(train=train))
    assert (a.prediction >= 0).all() and a.info["preloaded_steps"] == 150 and a.info["first_fit_step"] == 0
    b = temporal.run(table, ev.MethodContext(train=train))
    assert np.array_equal(a.score, b.score)


def test_in_evaluate_beside_the_others(table):
    s = ev.evaluate(table, methods=["temporal-order", "trivial"]).summary()["methods"]["temporal-order"]
    assert s["uses_labels"] is False and 0.0 <= s["auroc"] <= 1.0 and s["no_prediction"] == temporal.MIN_STEPS


def test_episode_boundaries_end_the_windows():
    ends = temporal._run_end(np.array([0, 0, 0, 1, 1, 2]))
    assert ends.tolist() == [3, 3, 3, 5, 5, 6]
    wide = np.arange(40.0).reshape(1, 40)
    assert temporal._pool(wide).shape == (1, temporal.MAX_FEATURES)
