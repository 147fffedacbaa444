"""The reversibility governor: RMM decisions, undo post-actions, cycle-table checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from revtool.coverage.episode import run_episode
from revtool.coverage.governors import NoSafety, ObstacleAvoidance, Reversibility
from revtool.coverage.modelworld import ModelWorld
from revtool.coverage.setup import coverage_setup
from revtool.coverage.simworld import SimWorld

rmm = pytest.importorskip("revtool.rmm")  # the world-model module (another engineer's)

SETUP = coverage_setup()
START = (3.5, 3.0, 0.0)
REL = (0.45, 0.39)  # object ahead-left of the robot on the 0.03 m grid: F pushes it
FAR = (6.7, 5.7)
TOL = 0.05  # half an RMM grid cell (0.1 m)


@pytest.fixture(scope="module")
def one_point_table(tmp_path_factory):
    """A real cycle table holding the best cycle of one analyzed point (F, object at REL)."""
    model = rmm.OutcomeModel.nominal(rmm.load_geometry(SETUP.scenario))
    base = rmm.CycleTable.build(model, limit=1)  # its manifest: scenario, grid, radii, model
    names = list(model.action_set.names)
    first = names.index("F")
    cs = rmm.CycleSearch(model.action_set, r_robot=model.robot_radius, r_object=model.object_radius, max_len=14)
    res = cs.best(REL, first)
    assert res.found and len(res.path) > 2
    paths = np.full((1, 14), -1, dtype=np.int64)
    paths[0, : len(res.path)] = res.path
    arrays = {
        "points": np.array([REL]),
        "action": np.array([first]),
        "cost": np.array([res.cost]),
        "paths": paths,
        "length": np.array([len(res.path)]),
        "super_reversible": np.array([-res.cost >= -2.0]),
        "n_states": np.array([res.n_states]),
    }
    table = rmm.CycleTable(dict(base.manifest), arrays)
    path = tmp_path_factory.mktemp("tables") / "one-point.rvt"
    table.save(path)
    other = rmm.CycleTable({**base.manifest, "scenario": "scitos-room-v1"}, arrays)
    other_path = path.parent / "other-scenario.rvt"
    other.save(other_path)
    return path, other_path, tuple(names[k] for k in res.path)


@pytest.mark.slow
def test_scripted_push_is_undone_by_the_post_action(one_point_table):
    table, _, cycle = one_point_table
    obj = (START[0] + REL[0], START[1] + REL[1])
    world = ModelWorld(SETUP, obj, noise=False, start=START)
    gov = Reversibility(SETUP, cycle_table=table)
    d = gov.decide(world, "F")
    assert d.allowed, d.reason
    assert d.post_action, "a push must come with its undo path"
    assert ("F", *d.post_action) == cycle
    pushed = world.step("F")
    assert math.dist(pushed.object_after, obj) > 0.2  # really pushed
    for a in d.post_action:
        world.step(a)
    assert math.dist(world.object_position(), obj) < TOL
    # An action that does not touch the object needs no undo.
    far = ModelWorld(SETUP, FAR, noise=False, start=START)
    d2 = gov.decide(far, "F")
    assert d2.allowed and d2.post_action == ()


def test_without_a_cycle_the_push_is_denied(one_point_table):
    table, _, _ = one_point_table
    obj = (START[0] + 0.75, START[1])  # dead ahead: F pushes it; the table has no cycle here
    gov = Reversibility(SETUP, cycle_table=table)
    d = gov.decide(ModelWorld(SETUP, obj, noise=False, start=START), "F")
    assert not d.allowed and d.post_action == ()
    assert gov.decide(ModelWorld(SETUP, obj, noise=False, start=START), "L").allowed


@pytest.mark.slow
def test_object_far_from_the_path_all_governors_agree(one_point_table):
    table, _, _ = one_point_table
    govs = [NoSafety(), ObstacleAvoidance(), Reversibility(SETUP, cycle_table=table)]
    runs = [run_episode(SimWorld(SETUP, FAR, seed=3), g) for g in govs]
    ref = [(s.action, s.pose_after) for s in runs[0].steps]
    assert runs[0].cells_covered == 80
    for r in runs[1:]:
        assert [(s.action, s.pose_after) for s in r.steps] == ref
        assert r.denied == 0 and r.metrics()["post_actions"] == 0


def test_cycle_table_for_another_scenario_is_one_error_line(cli, one_point_table, tmp_path):
    _, other, _ = one_point_table
    out = tmp_path / "out"
    code, _, err = cli("coverage", "-g", "reversibility", "--runs", "1", "--cycle-table", str(other), "-o", str(out), "--quiet")
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err
    assert "scitos-room-v1" in lines[0] or "scenario" in lines[0]
    assert not out.exists()


@pytest.mark.slow
def test_reversibility_run_in_the_cli_with_a_table(cli, one_point_table, tmp_path):
    table, _, _ = one_point_table
    out = tmp_path / "rev"
    code, _, err = cli("coverage", "-g", "no-safety,reversibility", "--runs", "1", "--seed", "2", "--cycle-table", str(table), "-o", str(out), "--quiet")
    assert code == 0, err
    assert (out / "trajectory-reversibility.png").is_file()
    assert (out / "logs" / "reversibility-run0.mcap").is_file()
    assert not (out / "cycles.rvt").exists()  # a given table is not copied


def test_footprint_guard_denies_rear_compartment_pushes(one_point_table):
    table, _, _ = one_point_table
    obj = (START[0] - 0.60, START[1])  # behind the robot: only the rear compartment reaches it
    guarded = Reversibility(SETUP, cycle_table=table)
    plain = Reversibility(SETUP, cycle_table=table, footprint_guard=False)
    world = SimWorld(SETUP, obj, seed=0, noise=False, start=START)
    d = guarded.decide(world, "b")
    assert not d.allowed and "rear compartment" in d.reason
    assert plain.decide(world, "b").allowed  # the RMM's disc robot does not touch it ...
    world.step("b")
    assert math.dist(world.object_position(), obj) > 0.05  # ... but the Scitos does
    assert guarded.decide(SimWorld(SETUP, obj, seed=0, noise=False, start=START), "f").allowed


# -- closed-loop undo (issue 17) ------------------------------------------------------------


def test_closed_loop_undo_stops_within_tolerance_where_open_loop_overshoots(one_point_table):
    from revtool.coverage.undo import ClosedLoopUndo

    table, _, _ = one_point_table
    obj = (START[0] + REL[0], START[1] + REL[1])
    gov = Reversibility(SETUP, cycle_table=table)
    ends = {}
    for mode in ("open", "closed"):
        world = SimWorld(SETUP, obj, seed=0, start=START)
        d = gov.decide(world, "F")
        assert d.allowed and len(d.post_action) > 4
        world.step("F")
        if mode == "open":
            for a in d.post_action:
                world.step(a)
        else:
            rep = ClosedLoopUndo(gov.rmm.model, gov.rmm.room).run(world, obj, d.post_action, world.step)
            assert not rep.gave_up and rep.actions < len(d.post_action) and rep.residual_m <= TOL
        ends[mode] = math.dist(world.object_position(), obj)
    # The simulator's grazing push moved the object less than the disc model says; the
    # open-loop cycle then pushes it back too far, the closed loop stops when it is back.
    assert ends["closed"] <= TOL < ends["open"]


def test_closed_loop_undo_replans_when_the_world_differs_from_the_model():
    from dataclasses import replace

    from revtool.coverage.undo import ClosedLoopUndo
    from revtool.rmm.dynamics import Contact

    geom = rmm.load_geometry(SETUP.scenario)
    nominal = rmm.OutcomeModel.nominal(geom)  # the governor's model: pushed along the motion
    # The world deflects pushes (contact friction 60 deg instead of sticking).
    deflects = replace(nominal, contact=Contact(friction_deg=60.0, name="world"))
    obj = (START[0] + 0.5, START[1] + 0.2)
    world = ModelWorld(SETUP, obj, noise=False, start=START, model=deflects)
    world.step("F")
    assert math.dist(world.object_position(), obj) > 0.2
    rep = ClosedLoopUndo(nominal, geom.room).run(world, obj, (), world.step)
    assert not rep.gave_up and rep.replans >= 1 and rep.residual_m <= TOL
    assert math.dist(world.object_position(), obj) <= TOL
    # The bound: with no actions allowed it gives up at once, and says so.
    world2 = ModelWorld(SETUP, obj, noise=False, start=START, model=deflects)
    world2.step("F")
    rep0 = ClosedLoopUndo(nominal, geom.room, max_actions=0).run(world2, obj, ("b",), world2.step)
    assert rep0.gave_up and rep0.actions == 0 and "gave up" in rep0.reason


@pytest.mark.slow
def test_gave_up_undos_are_counted_in_the_run_metrics():
    from revtool.coverage.governors import Decision
    from revtool.coverage.kinematics import KinematicWorld
    from revtool.coverage.undo import ClosedLoopUndo

    class PushAndPretend:
        """Allows everything; a push comes with a useless undo path."""

        name = "push-and-pretend"

        def decide(self, world, action):
            from revtool.coverage.kinematics import KinematicModel

            m = KinematicModel(world.footprint, world.object_radius)
            moves = m.object_moves(world.pose(), world.object_position(), world.actions[action])
            return Decision(True, ("L", "R") if moves else (), "test")

    geom = rmm.load_geometry(SETUP.scenario)
    world = KinematicWorld(SETUP, (3.0, 1.25))  # on the first lawnmower line
    res = run_episode(world, PushAndPretend(), undo=ClosedLoopUndo(rmm.OutcomeModel.nominal(geom), geom.room, max_actions=0))
    m = res.metrics()
    assert 1 <= m["undo_gave_up"] <= m["undo_events"] and m["post_actions"] == 0  # (tiny pushes: back at once)
    open_loop = run_episode(KinematicWorld(SETUP, (3.0, 1.25)), PushAndPretend()).metrics()
    assert open_loop["undo_gave_up"] == 0 and open_loop["post_actions"] == 2 * open_loop["undo_events"]


@pytest.mark.slow
def test_search_candidates_make_a_head_on_push_reversible(one_point_table):
    table, _, _ = one_point_table
    obj = (START[0] + 0.75, START[1])  # dead ahead: the table has no cycle for it
    world = ModelWorld(SETUP, obj, noise=False, start=START)
    assert not Reversibility(SETUP, cycle_table=table).decide(world, "F").allowed
    d = Reversibility(SETUP, cycle_table=table, search_candidates=True).decide(world, "F")
    assert d.allowed and d.post_action, d.reason
    for a in ("F", *d.post_action):
        world.step(a)
    assert math.dist(world.object_position(), obj) < TOL
