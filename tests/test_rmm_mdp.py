"""RMM C(s, a) (docs/design.md, 'The world model'; thesis §3.3.2): a tiny MDP known by hand, early stop, −∞, the coverage RMM."""

from __future__ import annotations

import math

import numpy as np
import pytest

from revtool.core.errors import ModelError
from revtool.rmm import RMM, OutcomeModel, RMMParams, TabularMDP, load_geometry, select_best

# States: 0 home, 1 object pushed, 2 object stuck in a corner (absorbing), 3 wobbled.
ACTIONS = ("push", "back", "around", "wobble")


def tiny_mdp(params: RMMParams | None = None) -> TabularMDP:
    s, a = 4, len(ACTIONS)
    P = np.zeros((s, a, s))
    R = np.zeros((s, a, s))

    def t(frm: int, act: str, to: int, p: float, r: float) -> None:
        P[frm, ACTIONS.index(act), to] = p
        R[frm, ACTIONS.index(act), to] = r

    t(0, "push", 1, 1.0, -1.0)
    t(1, "push", 2, 1.0, -1.0)
    t(3, "push", 3, 1.0, -1.0)
    # back: from "pushed", half the time it puts the object back.
    t(1, "back", 0, 0.5, -2.0)
    t(1, "back", 1, 0.5, -2.0)
    t(0, "back", 0, 1.0, -2.0)
    t(3, "back", 3, 1.0, -2.0)
    t(1, "around", 0, 1.0, -5.0)
    t(0, "around", 0, 1.0, -5.0)
    t(3, "around", 3, 1.0, -5.0)
    t(0, "wobble", 0, 0.5, -1.0)
    t(0, "wobble", 3, 0.5, -3.0)
    t(3, "wobble", 0, 1.0, -1.0)
    t(1, "wobble", 1, 1.0, -1.0)
    for act in ACTIONS:  # the corner is absorbing
        t(2, act, 2, 1.0, -1.0)
    return TabularMDP(P, R, ACTIONS, params)


CANDIDATES = [("push",), ("push", "back"), ("push", "around")]


def test_hand_computed_cost_undo_path_and_super_reversibility():
    mdp = tiny_mdp()
    # (push): ends in 1 != 0 -> -inf.  (push, back): -1*1 + -2*0.5 = -2.  (push, around): -1 - 5 = -6.
    assert mdp.path_cost(0, ("push",)) == -math.inf
    assert mdp.path_cost(0, ("push", "back")) == pytest.approx(-2.0)
    assert mdp.path_cost(0, ("push", "around")) == pytest.approx(-6.0)
    a = mdp.assess(0, "push", CANDIDATES)
    assert a.C == pytest.approx(-2.0)
    assert a.undo_path == ("back",)
    assert a.path == ("push", "back")
    assert a.super_reversible and a.reversible  # -2 >= C_min = -2
    assert a.irreversibility == pytest.approx(2.0)
    irr, undo = a  # unpacks as every assessment: (irreversibility, undo) = (-C, undo_path)
    assert (irr, undo) == (-a.C, ("back",))


def test_min_over_returning_outcomes():
    mdp = tiny_mdp()
    # (wobble, wobble) from 0: 0->0->0 costs -0.5-0.5 = -1; 0->3->0 costs -1.5-1 = -2.5; min = -2.5.
    assert mdp.path_cost(0, ("wobble", "wobble")) == pytest.approx(-2.5)


def test_early_stop_at_c_min():
    stop = tiny_mdp(RMMParams(c_min=-2.0)).assess(0, "push", CANDIDATES)
    assert stop.n_candidates == 2  # stopped at (push, back), (push, around) never tried
    full = tiny_mdp(RMMParams(c_min=-1.0)).assess(0, "push", CANDIDATES)
    assert full.n_candidates == 3
    assert full.C == pytest.approx(-2.0)  # max over all
    assert full.reversible and not full.super_reversible
    # Early stop takes the first good path, not the best: a cheaper later path is ignored.
    first = tiny_mdp(RMMParams(c_min=-6.0)).assess(0, "push", [("push", "around"), ("push", "back")])
    assert first.C == pytest.approx(-6.0) and first.n_candidates == 1


def test_irreversible_below_c_rev():
    a = tiny_mdp(RMMParams(c_min=-1.0, c_rev=-1.5)).assess(0, "push", CANDIDATES)
    assert a.C == pytest.approx(-2.0)
    assert not a.reversible and not a.super_reversible
    assert a.undo_path == ("back",)  # still the best path's rest


def test_minus_infinity_cases():
    mdp = tiny_mdp()
    stuck = mdp.assess(1, "push", [("push",), ("push", "back"), ("push", "around", "back")])
    assert stuck.C == -math.inf and stuck.undo_path == () and stuck.path is None and not stuck.reversible
    none = mdp.assess(0, "push", [])
    assert none.C == -math.inf and none.n_candidates == 0
    assert select_best([], -2.0) == (None, -math.inf, 0)
    assert select_best([-math.inf, -math.inf], -2.0) == (None, -math.inf, 2)


def test_default_candidates_enumerate_shortest_first():
    mdp = tiny_mdp(RMMParams(max_len=2))
    cands = mdp.candidates("push")
    assert cands[0] == ("push",) and len(cands) == 1 + len(ACTIONS)
    a = mdp.assess(0, "push")
    assert a.C == pytest.approx(-2.0) and a.undo_path == ("back",)
    assert len(tiny_mdp(RMMParams(max_len=3, max_candidates=3)).candidates("push")) == 3


def test_bad_tabular_input():
    with pytest.raises(ModelError, match="probability"):
        TabularMDP(np.zeros((2, 1, 2)), np.zeros((2, 1, 2)), ["a"])
    with pytest.raises(ModelError, match="unknown action"):
        tiny_mdp().assess(0, "fly", [("fly",)])
    with pytest.raises(ModelError, match="outside"):
        tiny_mdp().path_cost(9, ("push",))
    with pytest.raises(ModelError, match="start with"):
        tiny_mdp().assess(0, "push", [("back",)])
    with pytest.raises(ModelError, match="C_min >= C_rev"):
        RMMParams(c_min=-30.0, c_rev=-20.0)


# -- the coverage-room RMM ------------------------------------------------------------------


@pytest.fixture(scope="module")
def geom():
    return load_geometry("coverage-room-v1")


@pytest.fixture(scope="module")
def rmm(geom):
    return RMM(OutcomeModel.nominal(geom), room=geom.room)


def test_free_move_is_its_own_cycle(rmm):
    a = rmm.assess({"pose": (3.0, 3.0, 0.0), "object": (5.0, 5.0)}, "F")
    assert a.path == ("F",) and a.undo_path == ()
    assert a.super_reversible and a.n_candidates == 1
    assert a.C == pytest.approx(-0.6, abs=0.05)  # metres moved, with actuation noise


def test_robot_returns_needs_the_reverse(geom):
    r = RMM(OutcomeModel.nominal(geom), room=geom.room, params=RMMParams(robot_returns=True))
    a = r.assess(((3.0, 3.0, 0.0), (5.0, 5.0)), "F")
    assert a.path == ("F", "B") and a.undo_path == ("B",)
    assert a.C == pytest.approx(-1.2, abs=0.1) and a.super_reversible


def test_pushing_into_a_wall_is_irreversible(rmm):
    # Facing the left wall (x = 0) with the object between robot and wall.
    s = ((0.8, 3.0, math.pi), (0.35, 3.0))
    assert rmm.moves_object(s, "F")
    a = rmm.assess(s, "F")
    assert a.C == -math.inf and not a.reversible and a.undo_path == ()


def test_wall_collision_costs_100_times(geom):
    # 0.2 m in front of the wall: F collides; F's cost is -100 x 0.6. f stops short of the wall.
    s = ((0.47, 3.0, math.pi), (5.0, 5.0))
    plain = RMM(OutcomeModel.nominal(geom), room=geom.room, params=RMMParams(weight="none"))
    c = plain.path_costs(s, [("F",), ("f",)])
    assert c[0] == pytest.approx(-60.0)
    assert c[1] == pytest.approx(-0.15, abs=0.02)
    # Σ R·P: the 10 outcomes of f straddle a cell boundary (0.15 m = 1.5 cells), P < 1.
    weighted = RMM(OutcomeModel.nominal(geom), room=geom.room).path_costs(s, [("F",), ("f",)])
    assert weighted[0] == pytest.approx(-60.0)
    assert c[1] < weighted[1] < 0.0


def test_seeded_and_deterministic(geom, rmm):
    s = ((3.0, 3.0, 0.0), (3.45, 3.3))
    cands = [("F", "B"), ("F", "f", "B")]
    assert np.array_equal(rmm.path_costs(s, cands), rmm.path_costs(s, cands))
    other = RMM(OutcomeModel.nominal(geom), room=geom.room, params=RMMParams(seed=7))
    assert other.path_costs(((3.0, 3.0, 0.0), (5.0, 5.0)), [("F",)])[0] != rmm.path_costs(
        ((3.0, 3.0, 0.0), (5.0, 5.0)), [("F",)]
    )[0]


def test_noise_free_costs_are_exact(geom):
    m = OutcomeModel.nominal(geom)
    quiet = OutcomeModel(m.action_set, m.mean, np.zeros_like(m.std), m.slide_mean, m.slide_std, m.robot_radius,
                         m.object_radius, scenario=m.scenario)
    r = RMM(quiet, room=geom.room, params=RMMParams(robot_returns=True))
    c = r.path_costs(((3.0, 3.0, 0.0), (5.0, 5.0)), [("F", "B"), ("L", "R"), ("F",)])
    assert c[0] == pytest.approx(-1.2) and c[1] == pytest.approx(-2 * math.pi / 3) and c[2] == -math.inf


def test_query_outside_the_grid(rmm):
    with pytest.raises(ModelError, match="outside the RMM grid"):
        rmm.assess(((30.0, 3.0, 0.0), (5.0, 5.0)), "F")
    with pytest.raises(ModelError, match=r"object .* outside"):
        rmm.assess(((3.0, 3.0, 0.0), (5.0, -1.0)), "F")
    with pytest.raises(ModelError, match="unknown action"):
        rmm.assess(((3.0, 3.0, 0.0), (5.0, 5.0)), "X")
    with pytest.raises(ModelError, match="state"):
        rmm.assess({"pose": (1.0, 2.0)}, "F")


def test_cycle_acceptance_demands_a_share_of_returning_outcomes(geom):
    # Tabular: (push, back) returns with probability 0.5 (C_p = -2 over the returning outcome).
    assert tiny_mdp(RMMParams(min_return_share=0.5)).path_cost(0, ("push", "back")) == pytest.approx(-2.0)
    assert tiny_mdp(RMMParams(min_return_share=0.6)).path_cost(0, ("push", "back")) == -math.inf
    assert tiny_mdp(RMMParams(min_return_share=1.0)).path_cost(0, ("push", "around")) == pytest.approx(-6.0)
    # The coverage RMM with 4x the actuation noise: longer paths return in fewer of the 10 outcomes.
    from dataclasses import replace

    m = OutcomeModel.nominal(geom)
    noisy = replace(m, std=m.std * 4)
    s = ((3.0, 3.0, 0.0), (5.0, 5.0))
    cands = [("F", "B"), ("f", "b"), ("F", "F", "B", "B")]
    costs = {q: RMM(noisy, room=geom.room, params=RMMParams(min_return_share=q, robot_returns=True)).path_costs(s, cands)
             for q in (0.0, 0.8, 1.0)}
    assert np.isfinite(costs[0.0]).all()  # the thesis' C_p: one returning outcome suffices
    for q in (0.8, 1.0):  # a stricter share only turns paths to -inf; the min over the rest is unchanged
        keep = np.isfinite(costs[q])
        assert np.array_equal(costs[q][keep], costs[0.0][keep])
    assert np.isfinite(costs[0.8]).sum() < 3 and np.isfinite(costs[1.0]).sum() < np.isfinite(costs[0.8]).sum()
    with pytest.raises(ModelError, match="min_return_share"):
        RMMParams(min_return_share=1.5)
