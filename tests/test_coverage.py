"""Coverage benchmark: cells, metrics, planner, kinematic model, episodes (revtool.coverage)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from revtool.coverage.episode import run_episode
from revtool.coverage.geometry import CoverageArea, segments_hit_box
from revtool.coverage.governors import Decision, NoSafety, ObstacleAvoidance
from revtool.coverage.kinematics import KinematicModel, KinematicWorld
from revtool.coverage.metrics import covered_cells, displacement, summarize
from revtool.coverage.planner import LawnmowerPlanner
from revtool.coverage.setup import coverage_setup, random_object_position
from revtool.coverage.simworld import SimWorld

SETUP = coverage_setup()
AREA = CoverageArea()  # origin (0, 0): hand-made trajectories read easily
FAR = (6.7, 5.7)  # in the room, outside the area, far from any lawnmower path


def cells(path):
    return set(np.flatnonzero(covered_cells(AREA, np.asarray(path, dtype=float))).tolist())


# -- cells and metrics ------------------------------------------------------------------


def test_setup_matches_the_thesis_area():
    a = SETUP.area
    assert (a.nx, a.ny, a.cell, a.n_cells) == (10, 8, 0.5, 80)
    assert a.size == (5.0, 4.0)
    assert set(SETUP.actions) == {"f", "F", "b", "B", "L", "R"}
    assert SETUP.actions["F"] == pytest.approx((0.6, 0.0))
    assert SETUP.actions["L"][1] == pytest.approx(math.radians(60))


def test_coverage_counting_on_a_hand_made_trajectory():
    # Along row 0 to its end, up into row 1, back two cells.
    path = [(0.25, 0.25), (4.75, 0.25), (4.75, 0.75), (3.9, 0.75)]
    assert cells(path) == set(range(10)) | {19, 18, 17}
    # Touching a cell's edge or corner does not enter it.
    assert cells([(0.1, 0.5), (0.4, 0.5)]) == set()  # along the edge between cells 0 and 10
    assert cells([(0.4, 0.4), (0.6, 0.6)]) == {0, 11}  # through the corner of 0, 1, 10, 11
    # A single point, points outside the area, an empty path.
    assert cells([(1.3, 2.2)]) == {4 * 10 + 2}
    assert cells([(-1.0, -1.0), (-0.5, 6.0)]) == set()
    assert cells(np.zeros((0, 2))) == set()
    # A segment jumping over a whole cell between two samples still covers it.
    assert cells([(0.25, 1.25), (1.75, 1.25)]) == {20, 21, 22, 23}


def test_segments_hit_box_broadcasts():
    p0 = np.array([[0.0, 0.0], [2.0, 2.0], [0.5, -1.0]])
    p1 = np.array([[1.0, 1.0], [3.0, 3.0], [0.5, 1.0]])
    assert segments_hit_box(p0, p1, (0.4, 0.4, 0.6, 0.6)).tolist() == [True, False, True]


def test_displacement_and_summary():
    assert displacement((1.0, 1.0), (4.0, 5.0)) == pytest.approx(5.0)
    s = summarize(np.array([1.0, 2.0, 3.0]))
    assert s == pytest.approx({"mean": 2.0, "sd": 1.0, "min": 1.0, "max": 3.0})
    assert summarize(np.array([4.0]))["sd"] == 0.0


def test_lawnmower_order():
    order = AREA.lawnmower_order()
    assert sorted(order.tolist()) == list(range(80))
    assert order[:10].tolist() == list(range(10))
    assert order[10:20].tolist() == list(range(19, 9, -1))


# -- planner --------------------------------------------------------------------------


def test_planner_ranks_towards_the_target():
    p = LawnmowerPlanner.for_setup(SETUP)
    x, y = SETUP.area.centre(0)
    ranked = p.rank((x, y, 0.0), 1)  # the next cell straight ahead
    assert ranked[0][0] in ("f", "F")
    assert [a for a, _ in ranked][-1] in ("B", "b", "L", "R")
    # The cell above: a turn first.
    assert p.rank((x, y, 0.0), 10)[0][0] in ("L", "R")
    assert sorted(a for a, _ in ranked) == sorted(SETUP.actions)


@pytest.mark.slow
def test_plain_kinematic_run_covers_everything_in_lawnmower_order():
    world = KinematicWorld(SETUP, FAR)
    res = run_episode(world, None)
    assert res.cells_covered == 80 and res.stop_reason.startswith("all cells")
    assert res.object_displacement == 0.0
    # Row 0 is driven first, left to right; the last cell entered is in the top row.
    first_new = []
    seen = covered_cells(SETUP.area, np.array([SETUP.start[:2]]))
    assert seen.sum() == 1 and seen[0]
    for s in res.steps:
        new = np.flatnonzero(covered_cells(SETUP.area, s.path) & ~seen)
        seen[new] = True
        first_new.extend(sorted(new.tolist()))
    assert first_new[:9] == list(range(1, 10))
    assert first_new[-1] // 10 == 7
    # Time is the sum of the nominal action durations.
    dur = sum(abs(SETUP.actions[s.action][0]) / SETUP.v + abs(SETUP.actions[s.action][1]) / SETUP.w for s in res.steps)
    assert res.navigation_time_s == pytest.approx(dur, rel=1e-6)


def test_denial_memory_changes_the_ranking():
    p = LawnmowerPlanner.for_setup(SETUP)
    x, y = SETUP.area.centre(0)
    best = p.rank((x, y, 0.0), 1)[0][0]
    p.remember_denial((x, y, 0.0), best)
    assert p.rank((x, y, 0.0), 1)[0][0] != best


# -- kinematic model ------------------------------------------------------------------


def test_kinematic_push_moves_the_object_along():
    m = KinematicModel(SETUP.footprint, SETUP.object_radius, SETUP.room)
    out = m.simulate((2.0, 3.0, 0.0), (2.6, 3.0), (0.6, 0.0))
    assert out.pose[0] == pytest.approx(2.6, abs=1e-9)
    # Pushed dead centre: the object stays tangent ahead of the round body.
    assert out.object[0] == pytest.approx(2.6 + 0.27 + 0.15, abs=0.011)
    assert out.object[1] == pytest.approx(3.0)
    assert m.object_moves((2.0, 3.0, 0.0), (2.6, 3.0), (0.6, 0.0))
    assert not m.object_moves((2.0, 3.0, 0.0), (2.6, 3.0), (-0.6, 0.0))
    # The rear compartment sweeps objects close behind the robot when it turns.
    assert m.object_moves((2.0, 3.0, 0.0), (2.0, 3.0 + 0.45), (0.0, math.radians(-60)))
    assert not m.object_moves((2.0, 3.0, 0.0), (2.0, 3.0 + 0.45), (0.0, math.radians(60)))


def test_kinematic_walls_stall_the_robot():
    m = KinematicModel(SETUP.footprint, SETUP.object_radius, SETUP.room)
    out = m.simulate((6.5, 3.0, 0.0), FAR, (0.6, 0.0))
    assert out.collision
    assert out.pose[0] + 0.27 <= 7.0 + 1e-9


def test_random_object_positions_are_in_the_area_and_seeded():
    rng = np.random.default_rng(3)
    pts = [random_object_position(SETUP, rng) for _ in range(200)]
    x0, y0, x1, y1 = SETUP.area.bounds
    arr = np.array(pts)
    assert (arr[:, 0] >= x0 + 0.15).all() and (arr[:, 0] <= x1 - 0.15).all()
    assert (arr[:, 1] >= y0 + 0.15).all() and (arr[:, 1] <= y1 - 0.15).all()
    sx, sy, _ = SETUP.start
    assert (np.hypot(arr[:, 0] - sx, arr[:, 1] - sy) > 0.27 + 0.15).all()
    again = [random_object_position(SETUP, np.random.default_rng(3)) for _ in range(1)]
    assert again[0] == pts[0]


# -- episodes in the simulator ----------------------------------------------------------


class AllowAll:
    name = "allow-all"

    def __init__(self):
        self.queries = 0

    def decide(self, world, action):
        self.queries += 1
        return Decision(True, (), "allowed")


def _trajectory(res):
    return [(s.action, s.pose_after, s.object_after) for s in res.steps]


@pytest.mark.slow
def test_allow_everything_governor_matches_the_plain_planner_exactly():
    obj = random_object_position(SETUP, np.random.default_rng(11))
    plain = run_episode(SimWorld(SETUP, obj, seed=5), None)
    gov = AllowAll()
    governed = run_episode(SimWorld(SETUP, obj, seed=5), gov)
    nosafe = run_episode(SimWorld(SETUP, obj, seed=5), NoSafety())
    assert gov.queries == len(governed.steps) > 100
    assert _trajectory(governed) == _trajectory(plain) == _trajectory(nosafe)
    assert governed.covered.tolist() == plain.covered.tolist()


@pytest.mark.slow
def test_object_far_from_the_path_all_governors_agree():
    runs = {g.name: run_episode(SimWorld(SETUP, FAR, seed=2), g) for g in (NoSafety(), ObstacleAvoidance())}
    ref = runs["no-safety"]
    assert ref.cells_covered == 80 and ref.object_displacement < 1e-9
    for res in runs.values():
        assert _trajectory(res) == _trajectory(ref)
        assert res.denied == 0


@pytest.mark.slow
def test_obstacle_avoidance_never_moves_the_object_and_no_safety_does():
    obj = (3.0, 1.25)  # in row 0, right on the first lawnmower line
    ns = run_episode(SimWorld(SETUP, obj, seed=1), NoSafety())
    oa = run_episode(SimWorld(SETUP, obj, seed=1), ObstacleAvoidance())
    assert ns.cells_covered == 80
    assert ns.object_displacement > 0.5
    assert oa.object_displacement < 1e-6
    assert oa.denied > 0
    assert 70 <= oa.cells_covered <= 80
    assert oa.navigation_time_s > ns.navigation_time_s


# -- properties of the cell count ----------------------------------------------------------

_pts = st.lists(st.tuples(st.floats(-1.0, 6.0), st.floats(-1.0, 5.0)), min_size=1, max_size=8)


@settings(max_examples=60, deadline=None)
@given(_pts, st.integers(2, 7))
def test_cells_do_not_depend_on_direction_or_subdivision(points, k):
    p = np.array(points)
    base = covered_cells(AREA, p)
    assert (covered_cells(AREA, p[::-1]) == base).all()
    # Inserting points on the segments (not at cell edges) changes nothing.
    t = (np.arange(1, k) / k)[:, None, None]
    mids = (p[:-1][None] * (1 - t) + p[1:][None] * t).transpose(1, 0, 2).reshape(-1, 2)
    fine = np.vstack([np.insert(mids.reshape(len(p) - 1, k - 1, 2), 0, p[:-1], axis=1).reshape(-1, 2), p[-1:]]) if len(p) > 1 else p
    assert (covered_cells(AREA, fine) == base).all()
    # Every cell that holds a path point strictly inside is covered.
    inside = AREA.cell_of(p)
    frac = np.mod(p - np.array(AREA.origin), AREA.cell) / AREA.cell
    interior = (frac > 1e-6).all(axis=1) & (frac < 1 - 1e-6).all(axis=1) & (inside >= 0)
    assert base[inside[interior]].all()


def test_acquisition_follows_the_simulators_pairs_pattern():
    from revtool.coverage.acquisition import acquire

    _, runs = acquire(SETUP, None, episodes=2, steps=6, seed=3)
    for r in runs:
        acts = [s.action for s in r.steps]
        assert len(acts) == 6
        # Fig. 4.2: a random action, its reverse, a random action; repeat.
        assert acts[1] == SETUP.reverse[acts[0]] and acts[4] == SETUP.reverse[acts[3]]


@pytest.mark.slow
def test_retry_planner_tries_again_from_other_positions_and_is_slower():
    from revtool.coverage.planner import make_planner

    obj = (3.0, 1.25)  # on the first lawnmower line
    runs = {name: run_episode(KinematicWorld(SETUP, obj), ObstacleAvoidance(), make_planner(name, SETUP))
            for name in ("detour", "retry")}
    detour, retry = runs["detour"], runs["retry"]
    assert detour.object_displacement < 1e-6 and retry.object_displacement < 1e-6
    assert retry.denied > 2 * detour.denied  # denials are not remembered: tried again and again
    assert retry.navigation_time_s > 1.2 * detour.navigation_time_s
    assert 70 <= retry.cells_covered <= detour.cells_covered
    p = make_planner("retry", SETUP)
    p.add_keep_out((3.0, 1.25, 0.44))
    p.note_denied((2.5, 1.25, 0.0), "F")
    assert p.keep_out == [] and p._denied_keys.size == 0  # neither kept
    assert p.target_exhausted(5, 10, 30) and not p.target_exhausted(299, 9, 30) and p.target_exhausted(300, 0, 30)
    assert make_planner("detour", SETUP).target_exhausted(30, 0, 30)


def test_obstacle_avoidance_lets_the_robot_back_away_from_a_close_object():
    # Closer than the 2 cm clearance (but not touching): moving away is no push.
    world = KinematicWorld(SETUP, (SETUP.start[0] + 0.43, SETUP.start[1]))
    oa = ObstacleAvoidance()
    assert not oa.decide(world, "f").allowed
    assert oa.decide(world, "b").allowed


def test_staged_push_acquisition_logs_episodes_and_fits_the_contact_model(tmp_path):
    from revtool.coverage.benchmark import contact_model
    from revtool.logs import read_steps
    from revtool.rmm.dynamics import CENTRES, MOTION

    model, report = contact_model(SETUP, "fitted", folder=tmp_path, encounters=60)
    log = tmp_path / "acquisition-pushes.mcap"
    assert report["log"] == log.name and log.is_file()
    table = read_steps([log])  # one run log, one episode per staged encounter
    assert len(table) == 60 and len(np.unique(table.episode)) == 60
    pb, pa = table.meta["pose_before"], table.meta["pose_after"]
    assert not np.allclose(pb[1:, :2], pa[:-1, :2])  # every step starts where it was staged
    moved = np.hypot(*(table.meta["object_after"] - table.meta["object_before"]).T) > 1e-3
    assert moved.sum() >= 10  # staged: most translations push
    assert model.contact.name == "fitted" and model.contact.has_rear
    rows = {(r["model"], r["action"]): r for r in report["held_out"]}
    assert {("motion", "all"), ("centres", "all"), ("fitted", "all")} <= set(rows)
    assert rows[("fitted", "all")]["end_err_m"] < rows[("motion", "all")]["end_err_m"]
    assert contact_model(SETUP, "motion")[0].contact == MOTION and contact_model(SETUP, "centres")[0].contact == CENTRES
    assert contact_model(SETUP, "motion")[1] is None
