"""The exact cycle search equals plain enumeration; dynamics; symmetry; the cycle table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from revtool.core.errors import ModelError, ModelFileError
from revtool.core.steptable import Action, ActionSet
from revtool.rmm import CycleSearch, CycleTable, OutcomeModel, load_geometry, plain_enumeration
from revtool.rmm.dynamics import Room, step
from revtool.rmm.search import replay_cost


@pytest.fixture(scope="module")
def geom():
    return load_geometry("coverage-room-v1")


@pytest.fixture(scope="module")
def model(geom):
    return OutcomeModel.nominal(geom)


def test_contact_model_pushes_along_the_line_of_centres():
    # Object 0.5 m ahead, radii 0.27 + 0.15: contact after 0.08 m, pushed the remaining 0.52 m.
    x, _, _, ox, oy, _, hit = step(0.0, 0.0, 0.0, 0.5, 0.0, 0.6, 0.0, 0.0, r_robot=0.27, r_object=0.15)
    assert float(x) == pytest.approx(0.6) and float(ox) == pytest.approx(1.02) and float(oy) == 0.0
    assert not bool(hit)
    # Off-centre contact, push="motion" (default): pushed along the motion direction.
    _, _, _, ox, oy, _, _ = step(0.0, 0.0, 0.0, 0.5, 0.3, 0.6, 0.0, 0.0, r_robot=0.27, r_object=0.15, push="motion")
    assert float(oy) == 0.3 and float(ox) == pytest.approx(0.6 + math.sqrt(0.42**2 - 0.3**2))
    # push="centres": along the line of centres, tan(a/2) = tan(a_c/2) e^(s/R) ...
    _, _, _, ox, oy, _, _ = step(0.0, 0.0, 0.0, 0.5, 0.1, 0.6, 0.0, 0.0, r_robot=0.27, r_object=0.15, push="centres")
    a_c = math.asin(0.1 / 0.42)
    t_c = 0.5 - math.sqrt(0.42**2 - 0.1**2)
    a = 2.0 * math.atan(math.tan(a_c / 2.0) * math.exp((0.6 - t_c) / 0.42))
    assert a < math.pi / 2
    assert float(ox) == pytest.approx(0.6 + 0.42 * math.cos(a)) and float(oy) == pytest.approx(0.42 * math.sin(a))
    assert float(oy) > 0.1 and math.hypot(float(ox) - 0.6, float(oy)) == pytest.approx(0.42)  # deflected, touching
    # ... until a = 90°: the object is then beside the robot, the contact ends and it stays behind.
    _, _, _, ox, oy, _, _ = step(0.0, 0.0, 0.0, 0.5, 0.3, 0.6, 0.0, 0.0, r_robot=0.27, r_object=0.15, push="centres")
    a_c = math.asin(0.3 / 0.42)
    t_c = 0.5 - math.sqrt(0.42**2 - 0.3**2)
    s_lost = 0.42 * math.log(1.0 / math.tan(a_c / 2.0))
    assert t_c + s_lost < 0.6
    assert float(ox) == pytest.approx(t_c + s_lost) and float(oy) == pytest.approx(0.42)
    with pytest.raises(ValueError, match="push"):
        step(0.0, 0.0, 0.0, 0.5, 0.3, 0.6, 0.0, 0.0, r_robot=0.27, r_object=0.15, push="sideways")
    # Out of reach laterally, or behind: untouched. Rotations never touch.
    assert float(step(0, 0, 0, 0.5, 0.43, 0.6, 0, 0, r_robot=0.27, r_object=0.15)[3]) == 0.5
    assert float(step(0, 0, 0, -0.5, 0.0, 0.6, 0, 0, r_robot=0.27, r_object=0.15)[3]) == -0.5
    assert float(step(0, 0, 0, 0.43, 0.0, 0.0, 0, 1.0, r_robot=0.27, r_object=0.15)[3]) == 0.43
    # Slide: the object travels farther than the robot pushes it.
    assert float(step(0, 0, 0, 0.5, 0.0, 0.6, 0, 0, r_robot=0.27, r_object=0.15, slide=0.05)[3]) == pytest.approx(1.07)


def test_walls_stop_the_robot_and_the_object():
    room = Room(0.0, 0.0, 2.0, 2.0)
    x, _, _, _, _, travel, hit = step(1.5, 1.0, 0.0, 0.2, 0.2, 0.6, 0.0, 0.0, r_robot=0.27, r_object=0.15, room=room)
    assert bool(hit) and float(x) == pytest.approx(1.73) and float(travel) == pytest.approx(0.23)
    # Pushing the object into the wall: it stops at the wall, the robot against it.
    x, _, _, ox, _, _, hit = step(1.0, 1.0, 0.0, 1.5, 1.0, 0.6, 0.0, 0.0, r_robot=0.27, r_object=0.15, room=room)
    assert bool(hit) and float(ox) == pytest.approx(1.85) and float(x) == pytest.approx(1.43)


# Positions (robot frame) and first actions: 2-action cycles, none within 8, exactly tangent
# (no contact), and random ones.
CASES = [((0.27, 0.39), "f"), ((0.3, -0.39), "F"), ((0.51, -0.03), "f"), ((0.5, 0.0), "F"), ((0.45, 0.3), "F"),
         ((0.03, 0.42), "f")]


def _random_cases(n: int, seed: int = 3) -> list[tuple[tuple[float, float], str]]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x, y = rng.uniform(-1.0, 1.0), rng.uniform(-0.45, 0.45)
        if math.hypot(x, y) >= 0.42:
            out.append(((round(x / 0.03) * 0.03, round(y / 0.03) * 0.03), str(rng.choice(["f", "F", "b", "B"]))))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("obj,action", CASES + _random_cases(4), ids=lambda v: str(v))
def test_search_equals_plain_enumeration(geom, obj, action):
    aset = geom.action_set
    a = aset.index(action)
    kw = dict(r_robot=geom.robot_radius, r_object=geom.object_radius)
    ref = plain_enumeration(aset, obj, a, max_len=8, **kw)
    got = CycleSearch(aset, max_len=8, **kw).best(obj, a)
    if math.isnan(ref.cost):
        assert math.isnan(got.cost)
        return
    assert got.cost == pytest.approx(ref.cost, abs=1e-9) or (got.cost == ref.cost == math.inf)
    if got.found:
        assert got.path[0] == a and len(got.path) <= 8
        assert replay_cost(aset, got.path, obj, **kw) == pytest.approx(got.cost, abs=1e-9)


def test_bounds_are_admissible_on_a_cycle_around_the_object(geom):
    # The shortest cycles that go around the object have 12 actions: too deep for plain
    # enumeration in a test (6^11 paths), so compare with the same DP keeping only the exact
    # robot-only bound (the object bounds off; paths dearer than the answer pruned).
    aset = geom.action_set
    kw = dict(r_robot=geom.robot_radius, r_object=geom.object_radius, max_len=12)
    fast = CycleSearch(aset, **kw).best((0.3, 0.3), 0)
    slow = CycleSearch(aset, bounds="robot", **kw).best((0.3, 0.3), 0, upper=fast.cost + 1e-6)
    assert fast.found and fast.cost == pytest.approx(slow.cost, abs=1e-9)
    assert len(fast.path) == 12 and fast.cost > 2.0  # goes around, not just f b
    assert fast.n_states < slow.n_states
    assert replay_cost(aset, fast.path, (0.3, 0.3), r_robot=geom.robot_radius, r_object=geom.object_radius) == pytest.approx(
        fast.cost, abs=1e-9
    )


def test_search_with_slide_equals_plain_enumeration(geom):
    aset = geom.action_set
    kw = dict(r_robot=geom.robot_radius, r_object=geom.object_radius, slide=np.array([0.02, 0.05, 0.02, 0.05, 0, 0]))
    for obj in [(0.27, 0.39), (0.3, 0.36), (0.51, -0.03)]:
        ref = plain_enumeration(aset, obj, 0, max_len=7, **kw)
        got = CycleSearch(aset, max_len=7, **kw).best(obj, 0)
        assert got.cost == ref.cost or got.cost == pytest.approx(ref.cost, abs=1e-9)


def test_lattice_requirements():
    bad = ActionSet((Action("F", (0.15, 0.0)), Action("L", (0.0, math.radians(42.0)))))
    with pytest.raises(ModelError, match="2π/n"):
        CycleSearch(bad, r_robot=0.27, r_object=0.15)
    coarse = ActionSet((Action("F", (0.05, 0.0)), Action("L", (0.0, math.pi / 2))))
    with pytest.raises(ModelError, match="too coarse"):
        CycleSearch(coarse, r_robot=0.27, r_object=0.15)


@pytest.fixture(scope="module")
def small_table(model):
    return CycleTable.build(model, max_len=4)


@pytest.mark.slow
def test_symmetry_gives_the_same_table(model, small_table):
    direct = CycleTable.build(model, max_len=4, symmetry=False)
    assert np.array_equal(small_table.points, direct.points)
    assert np.array_equal(small_table.cost, direct.cost)
    assert small_table.manifest["search"]["canonical_problems"] < direct.manifest["search"]["canonical_problems"] / 3


def test_table_cycles_replay(model, small_table):
    kw = dict(r_robot=model.robot_radius, r_object=model.object_radius)
    fin = np.flatnonzero(np.isfinite(small_table.cost))
    assert len(fin) > 100
    for row in fin:
        p = tuple(int(v) for v in small_table.paths[row, : small_table.length[row]])
        assert p[0] == small_table.action[row]
        assert replay_cost(model.action_set, p, tuple(small_table.points[row]), **kw) == pytest.approx(
            small_table.cost[row], abs=1e-9
        )
    assert np.array_equal(small_table.super_reversible, np.isfinite(small_table.cost) & (small_table.cost <= 2.0))


def test_lookup_in_the_world_frame(small_table):
    # Object 0.39 m to the robot's left, 0.27 ahead: f grazes it; f b undoes it.
    c = small_table.lookup((2.0, 3.0, 0.0), (2.27, 3.39), "f")
    assert c is not None and c.path == ("f", "b") and c.undo == ("b",) and c.super_reversible
    assert c.cost == pytest.approx(-0.3)
    # The same relative situation with the robot turned by 90 degrees.
    c2 = small_table.lookup((2.0, 3.0, math.pi / 2), (2.0 - 0.39, 3.27), "f")
    assert c2 == c
    # An object far away: nothing to undo. No cycle within 4 actions: -inf, empty path.
    assert small_table.lookup((2.0, 3.0, 0.0), (5.0, 5.0), "F") is None
    none = small_table.lookup((2.0, 3.0, 0.0), (2.5, 3.0), "F")
    assert none is not None and not none.found and none.path == ()
    assert small_table.moves_object((2.0, 3.0, 0.0), (2.5, 3.0), "F")
    assert small_table.candidates((2.0, 3.0, 0.0), (2.27, 3.39), "f", k=4)[0] == c
    with pytest.raises(ModelError, match="unknown action"):
        small_table.lookup((2.0, 3.0, 0.0), (2.5, 3.0), "X")


def test_table_file_roundtrip_and_rejections(small_table, tmp_path):
    path = small_table.save(tmp_path / "c.rvt")
    back = CycleTable.load(path, scenario="coverage-room-v1", grid=0.03)
    assert np.array_equal(back.cost, small_table.cost) and np.array_equal(back.paths, small_table.paths)
    assert back.lookup((2.0, 3.0, 0.0), (2.27, 3.39), "f") == small_table.lookup((2.0, 3.0, 0.0), (2.27, 3.39), "f")
    with pytest.raises(ModelFileError, match="built for scenario 'coverage-room-v1', not 'other-room-v1'"):
        CycleTable.load(path, scenario="other-room-v1")
    with pytest.raises(ModelFileError, match=r"0\.03 m grid, not 0\.05 m"):
        CycleTable.load(path, grid=0.05)
    from revtool.files import modelfile

    other = modelfile.save(tmp_path / "q.rvt", "qtable", {}, {"q": np.zeros(3)})
    with pytest.raises(ModelFileError, match="expected a 'cycle-table'"):
        CycleTable.load(other)
