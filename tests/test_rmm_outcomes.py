"""Data acquisition -> outcome model (thesis §4.2): robot displacement stats, contact cases apart."""

from __future__ import annotations

import math

import numpy as np
import pytest

from revtool.core.errors import ModelError
from revtool.core.steptable import StepTable
from revtool.rmm import OutcomeModel, load_geometry
from revtool.rmm.dynamics import step


@pytest.fixture(scope="module")
def geom():
    return load_geometry("coverage-room-v1")


def _acquisition(geom, n=3000, slide=0.04, seed=0):
    """Random walk samples: robot displacement = nominal + known noise; some steps push the object."""
    rng = np.random.default_rng(seed)
    vec = geom.action_set.vectors()
    aid = rng.integers(0, len(vec), n)
    pb = np.column_stack([rng.uniform(1, 6, n), rng.uniform(1, 5, n), rng.uniform(-math.pi, math.pi, n)])
    noise = np.array([0.01, 0.005, 0.02])
    d = np.column_stack([vec[aid, 0], np.zeros(n), vec[aid, 1]]) + rng.normal(size=(n, 3)) * noise
    # A third of the steps have the object straight ahead/behind at 0.5 m (contact for translations).
    near = rng.random(n) < 0.33
    ahead = np.where(vec[aid, 0] < 0, -0.5, 0.5)
    rel = np.where(near[:, None], np.column_stack([ahead, rng.uniform(-0.1, 0.1, n)]), np.array([[30.0, 30.0]]))
    c, s = np.cos(pb[:, 2]), np.sin(pb[:, 2])
    ob = np.column_stack([pb[:, 0] + c * rel[:, 0] - s * rel[:, 1], pb[:, 1] + s * rel[:, 0] + c * rel[:, 1]])
    x, y, th, ox, oy, _, _ = step(pb[:, 0], pb[:, 1], pb[:, 2], ob[:, 0], ob[:, 1], d[:, 0], d[:, 1], d[:, 2],
                                  r_robot=geom.robot_radius, r_object=geom.object_radius, slide=slide)
    return aid, pb, np.column_stack([x, y, th]), ob, np.column_stack([ox, oy]), noise


def test_statistics_are_recovered(geom):
    aid, pb, pa, ob, oa, noise = _acquisition(geom)
    m = OutcomeModel.from_samples(geom, aid, pb, pa, ob, oa)
    vec = geom.action_set.vectors()
    assert m.source == "log"
    assert np.allclose(m.mean[:, 0], vec[:, 0], atol=0.003)
    assert np.allclose(m.mean[:, 2], vec[:, 1], atol=0.005)
    assert np.allclose(m.std, noise, rtol=0.15)
    trans = vec[:, 0] != 0
    # Contact cases apart: every translation pushed sometimes, rotations never.
    assert np.all(m.n_contacts[trans] > 50) and np.all(m.n_contacts[~trans] == 0)
    assert np.all(m.n_steps > 200)
    assert np.allclose(m.slide_mean[trans], 0.04, atol=0.005)
    assert np.all(m.slide_std[trans] < 0.01)
    # The object moves along the robot's motion (robot frame x), forward or backward.
    assert np.all(np.sign(m.object_mean[trans, 0]) == np.sign(vec[trans, 0]))


def test_roundtrip_and_nominal(geom):
    aid, pb, pa, ob, oa, _ = _acquisition(geom, n=600)
    m = OutcomeModel.from_samples(geom, aid, pb, pa, ob, oa)
    back = OutcomeModel.from_dict(m.to_dict())
    assert np.array_equal(back.mean, m.mean) and np.array_equal(back.slide_std, m.slide_std)
    assert np.array_equal(back.n_contacts, m.n_contacts)
    nom = OutcomeModel.nominal(geom)
    assert nom.source == "nominal" and np.all(nom.slide_mean == 0)
    assert nom.std[1, 0] == pytest.approx(0.02 * 0.6)  # F: 2 % of 0.6 m (scenario noise)
    assert nom.std[4, 2] == pytest.approx(0.02 * math.pi / 3)


def test_collisions_are_left_out(geom):
    aid, pb, pa, ob, oa, _ = _acquisition(geom, n=900)
    coll = np.zeros(len(aid), bool)
    coll[:300] = True
    pa_bad = pa.copy()
    pa_bad[:300, :2] = pb[:300, :2]  # colliding steps did not move
    m = OutcomeModel.from_samples(geom, aid, pb, pa_bad, ob, oa, collision=coll)
    ref = OutcomeModel.from_samples(geom, aid[300:], pb[300:], pa[300:], ob[300:], oa[300:])
    assert np.allclose(m.mean, ref.mean)


def test_bad_samples(geom):
    aid, pb, pa, ob, oa, _ = _acquisition(geom, n=300)
    with pytest.raises(ModelError, match="pose_after must have shape"):
        OutcomeModel.from_samples(geom, aid, pb, pa[:10], ob, oa)
    only_f = np.zeros_like(aid)
    with pytest.raises(ModelError, match="action 'F' has no step"):
        OutcomeModel.from_samples(geom, only_f, pb, pa, ob, oa)


def test_step_table_without_poses_is_a_clear_error(geom):
    n = 4
    table = StepTable(np.zeros((n, 1)), np.zeros((n, 1)), np.zeros(n), np.zeros((n, 2)), np.zeros(n, bool),
                      np.zeros(n, bool), np.arange(n), np.zeros(n), ("s0",), action_set=geom.action_set)
    with pytest.raises(ModelError, match="no pose_before, pose_after, object_before, object_after"):
        OutcomeModel.from_steps(geom, table)


def test_acquisition_in_the_simulator(geom):
    from revtool.rmm.acquire import acquire

    m = acquire("coverage-room-v1", steps=400, seed=3)
    again = acquire("coverage-room-v1", steps=400, seed=3)
    assert np.array_equal(m.mean, again.mean) and np.array_equal(m.slide_mean, again.slide_mean)  # seeded
    vec = geom.action_set.vectors()
    assert m.source == "acquisition"
    assert np.allclose(m.mean[:, 0], vec[:, 0], atol=0.01) and np.allclose(m.mean[:, 2], vec[:, 1], atol=0.02)
    trans = vec[:, 0] != 0
    assert np.all(m.n_contacts[trans] > 5)  # staged encounters push the object
    assert np.all(m.std[trans, 0] > 0)  # the scenario's actuation noise is measured
    with pytest.raises(ModelError, match="steps must be >= 1"):
        acquire(steps=0)
