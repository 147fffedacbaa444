"""The fitted contact model (revtool.rmm.contact), its dynamics, and the re-planning search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from revtool.core.errors import ModelError
from revtool.rmm import OutcomeModel, load_geometry
from revtool.rmm.contact import (
    PushData,
    fit_contact,
    fitted_outcome_model,
    held_out_table,
    reference_models,
)
from revtool.rmm.dynamics import CENTRES, MOTION, Contact, step
from revtool.rmm.replan import ReturnSearch
from revtool.rmm.search import CycleSearch, plain_enumeration, replay_cost

R_ROBOT, R_OBJECT = 0.27, 0.15
FITTED = Contact(friction_deg=15.0, rear_offset=0.2, rear_radius=0.24, name="fitted")


@pytest.fixture(scope="module")
def geom():
    return load_geometry("coverage-room-v1")


def test_friction_angle_spans_motion_and_centres():
    args = (0.0, 0.0, 0.0, 0.5, 0.1, 0.6, 0.0, 0.0)
    kw = dict(r_robot=R_ROBOT, r_object=R_OBJECT)
    motion = step(*args, **kw)
    centres = step(*args, **kw, push="centres")
    # beta = 90 deg sticks like "motion" (a separate code path), beta = 0 is "centres".
    assert float(step(*args, **kw, push=Contact(90.0, name="m"))[3]) == pytest.approx(float(motion[3]))
    assert float(step(*args, **kw, push=Contact(89.999, name="m"))[4]) == pytest.approx(float(motion[4]))
    assert float(step(*args, **kw, push=Contact(0.0, name="c"))[4]) == pytest.approx(float(centres[4]))
    # In between: deflected less than frictionless, more than not at all.
    mid = float(step(*args, **kw, push=Contact(10.0, name="f"))[4])
    assert float(motion[4]) < mid < float(centres[4])
    # Within the friction cone the contact sticks: pushed straight along the motion.
    ahead = step(0.0, 0.0, 0.0, 0.5, 0.05, 0.6, 0.0, 0.0, **kw, push=Contact(15.0, name="f"))
    assert float(ahead[4]) == pytest.approx(0.05)
    assert MOTION.is_nominal and not CENTRES.is_nominal
    with pytest.raises(ValueError, match="friction"):
        Contact(friction_deg=120.0)


def test_rear_pusher_meets_the_object_first_backwards():
    kw = dict(r_robot=R_ROBOT, r_object=R_OBJECT)
    # Object 0.7 m behind: the round body (reach 0.42) touches after 0.28 m, the rear disc
    # (0.2 behind, r 0.24: reach 0.59) after 0.11 m, so it pushes 0.17 m farther.
    body = step(0.0, 0.0, 0.0, -0.7, 0.0, -0.6, 0.0, 0.0, **kw, push=CENTRES)
    rear = step(0.0, 0.0, 0.0, -0.7, 0.0, -0.6, 0.0, 0.0, **kw, push=FITTED)
    assert float(body[3]) == pytest.approx(-0.6 - 0.42)
    assert float(rear[3]) == pytest.approx(-0.6 - 0.2 - 0.39)
    # Forward motion never uses the rear disc.
    assert float(step(0.0, 0.0, 0.0, 0.7, 0.0, 0.6, 0.0, 0.0, **kw, push=FITTED)[3]) == pytest.approx(1.02)
    # A turn that sweeps the rear disc through the object is flagged; the round body never is.
    sweep = step(0.0, 0.0, 0.0, -0.2, 0.45, 0.0, 0.0, -math.radians(60), **kw, push=FITTED)
    assert bool(sweep[6]) and float(sweep[3]) == -0.2
    assert not bool(step(0.0, 0.0, 0.0, -0.2, 0.45, 0.0, 0.0, math.radians(60), **kw, push=FITTED)[6])
    assert not bool(step(0.0, 0.0, 0.0, -0.2, 0.45, 0.0, 0.0, -math.radians(60), **kw)[6])
    assert FITTED.reach(R_ROBOT, R_OBJECT) == pytest.approx(0.44 + 0.15)


@pytest.mark.slow
@pytest.mark.parametrize("obj,action", [((0.45, 0.3), "F"), ((-0.6, 0.12), "B"), ((-0.51, -0.09), "b"), ((0.3, -0.36), "f")],
                         ids=str)
def test_search_with_the_fitted_contact_equals_plain_enumeration(geom, obj, action):
    aset = geom.action_set
    a = aset.index(action)
    kw = dict(r_robot=R_ROBOT, r_object=R_OBJECT, contact=FITTED)
    ref = plain_enumeration(aset, obj, a, max_len=7, **kw)
    got = CycleSearch(aset, max_len=7, **kw).best(obj, a)
    if math.isnan(ref.cost):
        assert math.isnan(got.cost)
        return
    assert got.cost == ref.cost or got.cost == pytest.approx(ref.cost, abs=1e-9)
    if got.found:
        assert replay_cost(aset, got.path, obj, **kw) == pytest.approx(got.cost, abs=1e-9)


def _synthetic_pushes(geom, truth: Contact, slide: np.ndarray, n: int = 240, seed: int = 0) -> PushData:
    """Pushes "logged" from a known contact model: the fit must find it again."""
    rng = np.random.default_rng(seed)
    vec = geom.action_set.vectors()
    trans = [i for i, v in enumerate(vec) if v[0] != 0.0]
    aid = np.array([trans[k % len(trans)] for k in range(n)])
    th = rng.uniform(-math.pi, math.pi, n)
    pb = np.stack([3.5 + rng.uniform(-0.2, 0.2, n), 3.0 + rng.uniform(-0.2, 0.2, n), th], axis=1)
    d = vec[aid, 0]
    reach = np.where(d < 0, truth.reach(R_ROBOT, R_OBJECT), R_ROBOT + R_OBJECT)
    lat = rng.uniform(-0.9, 0.9, n) * reach
    along = np.sign(d) * (np.sqrt(reach**2 - lat**2) + rng.uniform(0.0, np.abs(d)))
    c, s = np.cos(th), np.sin(th)
    ob = np.stack([pb[:, 0] + c * along - s * lat, pb[:, 1] + s * along + c * lat], axis=1)
    x, y, t, ox, oy, _, _ = step(pb[:, 0], pb[:, 1], th, ob[:, 0], ob[:, 1], d, 0.0, 0.0, r_robot=R_ROBOT,
                                 r_object=R_OBJECT, slide=slide[aid], push=truth)
    return PushData.from_arrays(geom, aid, pb, np.stack([x, y, t], 1), ob, np.stack([ox, oy], 1))


def test_fit_recovers_a_known_contact_model(geom):
    truth = Contact(friction_deg=20.0, rear_offset=0.2, rear_radius=0.25, name="truth")
    slide = np.array([0.0, 0.03, 0.0, 0.02, 0.0, 0.0])
    train, test = _synthetic_pushes(geom, truth, slide).split(0.7, seed=1)
    fit = fit_contact(geom, train)
    assert fit.contact.friction_deg == pytest.approx(20.0, abs=2.5)
    assert fit.contact.rear_offset + fit.contact.rear_radius == pytest.approx(0.45, abs=0.03)
    rows = {(r["model"], r["action"]): r for r in held_out_table(geom, test, {**reference_models(geom), "fitted": (fit.contact, fit.slide)})}
    assert rows[("fitted", "all")]["end_err_m"] < 0.01
    assert rows[("fitted", "all")]["end_err_m"] < min(rows[(k, "all")]["end_err_m"] for k in ("centres", "motion")) / 3
    m = fitted_outcome_model(OutcomeModel.nominal(geom), fit)
    assert m.contact == fit.contact and m.slide_mean.tolist() == fit.slide.tolist()
    again = OutcomeModel.from_dict(m.to_dict())
    assert again.contact == m.contact
    with pytest.raises(ModelError, match="no logged pushes"):
        fit_contact(geom, train.subset(~train.pushed))


def test_return_search_puts_the_object_back(geom):
    model = OutcomeModel.nominal(geom)
    rs = ReturnSearch(model, geom.room, max_len=10)
    pose, obj, target = (3.0, 3.0, 0.0), (3.8, 3.0), (3.5, 3.0)  # pushed 0.3 m ahead
    plan = rs.plan(pose, obj, target)
    assert plan.found and 0 < len(plan.path) <= 10
    end, collided = rs.predict(pose, obj, plan.path)
    assert not collided and math.dist(end, target) <= rs.tol
    assert plan.cost == pytest.approx(rs.path_cost(plan.path))
    assert rs.plan(pose, target, target).path == ()  # already back: nothing to do
    assert not ReturnSearch(model, geom.room, max_len=3).plan(pose, obj, target).found  # needs more actions
