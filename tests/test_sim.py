"""The simulator (sim_logger): physics semantics, sensors, scenarios, patterns (docs/collect.md)."""

from __future__ import annotations

import math
import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from sim_logger import World, list_scenarios, load_scenario
from sim_logger.errors import PatternError, ScenarioError, SimError
from sim_logger.patterns import make_pattern
from sim_logger.scenario import point_in_polygon

SCENARIOS = ["khepera-triangle-v1", "scitos-box-v1", "scitos-room-v1", "coverage-room-v1", "l-arena-v1",
             "pentagon-pillar-v1"]


def quiet(sid: str, **keep: float):
    """The scenario without noise (or with only the given noise keys)."""
    zero = {"trans_std": 0.0, "rot_std": 0.0, "trans_abs_std": 0.0, "rot_abs_std_deg": 0.0, "range_std": 0.0}
    return load_scenario(sid).with_noise(**{**zero, **keep})


def test_builtin_scenarios_are_package_data():
    assert list_scenarios() == sorted(SCENARIOS)
    files = {p.name for p in resources.files("sim_logger").joinpath("scenarios").iterdir()}
    assert {f"{s}.toml" for s in SCENARIOS} <= files


def test_scenario_values_from_the_thesis():
    k = load_scenario("khepera-triangle-v1")
    assert k.robot.radius * 2 == pytest.approx(0.070)
    assert len(k.sensors.angles) == 8 and k.sensors.range_max == pytest.approx(0.1)
    assert {a.name: a.vec for a in k.actions}["L"] == pytest.approx((0.0, math.radians(30)))
    s = load_scenario("scitos-box-v1")
    assert s.sensors.scale == 1000.0 and len(s.sensors.angles) == 4
    assert {a.name: a.vec for a in s.actions}["F"] == pytest.approx((0.15, 0.0))
    xs, ys = zip(*s.interior, strict=True)
    assert (max(xs) - min(xs), max(ys) - min(ys)) == pytest.approx((0.97, 1.5))
    r = load_scenario("scitos-room-v1")
    assert len(r.sensors.angles) == 421
    assert math.degrees(r.sensors.angles[0]) == pytest.approx(-105) and math.degrees(r.sensors.angles[-1]) == pytest.approx(105)
    c = load_scenario("coverage-room-v1")
    assert c.object is not None and c.object.radius == pytest.approx(0.15)
    assert c.area is not None and (c.area.width / c.area.cell) * (c.area.height / c.area.cell) == 80
    assert set(c.action_names) == {"f", "F", "b", "B", "L", "R"}


def _convex_inside(xy: np.ndarray, polygon) -> np.ndarray:
    return point_in_polygon(xy[:, 0], xy[:, 1], polygon)


@pytest.mark.slow
def test_random_actions_never_leave_the_walls():
    """10^5 random actions in the tightest room: the ground-truth pose stays inside."""
    world = World("khepera-triangle-v1", seed=3, record_cmd_vel=False)
    rng = np.random.default_rng(3)
    ids = rng.integers(0, 4, size=100_000)
    xy = np.empty((ids.size, 2))
    body = world.robot.body
    for i, a in enumerate(ids.tolist()):
        world.execute(a)
        p = body.position
        xy[i] = (p.x, p.y)
    assert _convex_inside(xy, world.scenario.interior).all()
    # The body (r = 35 mm) stays in the walls up to the allowed overlap of a stalled push.
    tri = np.asarray(world.scenario.interior)
    e = np.roll(tri, -1, axis=0) - tri
    normals = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]
    dist = ((xy[:, None, :] - tri[None, :, :]) * normals[None, :, :]).sum(axis=2)
    assert dist.min() > world.scenario.robot.radius - 0.003


@pytest.mark.slow
@pytest.mark.parametrize("sid", SCENARIOS[1:])
def test_random_actions_stay_inside_other_rooms(sid):
    world = World(sid, seed=5)
    pat = make_pattern("random", world.scenario, np.random.default_rng(5))
    for _ in range(400):
        world.execute(pat.next_action())
        assert world.inside(), world.pose


def test_action_into_a_wall_stalls_and_odometry_counts_as_commanded():
    sc = load_scenario("khepera-triangle-v1")
    world = World(sc, seed=1)
    # 5 mm from the bottom wall (y = 0), facing it, with room to back off.
    world.set_pose(0.045, sc.robot.radius + 0.005, -math.pi / 2)
    before = world.scan()
    step = world.execute("F")
    assert step.collision and step.stalled
    commanded = sc.action("F").trans
    moved = math.hypot(step.pose_after[0] - step.pose_before[0], step.pose_after[1] - step.pose_before[1])
    assert moved < 0.5 * commanded
    assert step.achieved_delta[0] < 0.5 * commanded
    # Wheel odometry advances as commanded (± 5 sigma of the actuation noise).
    assert step.odom_delta[0] == pytest.approx(commanded, abs=5 * sc.noise.trans_std * commanded)
    assert world.odom_pose[0] == pytest.approx(step.odom_delta[0])  # odom frame = reset pose
    assert step.completed < 0.5 and step.reward < 0
    back = world.execute("B")
    assert not back.collision
    after = world.scan()
    # The reversal does not restore the scan: far beyond the sensing noise.
    assert np.abs(after - before)[np.isfinite(after - before)].max() > 10 * sc.noise.range_std


@pytest.mark.parametrize("sid", ["scitos-room-v1", "coverage-room-v1"])
def test_reversal_in_free_space_restores_the_scan(sid):
    sc = quiet(sid, range_std=load_scenario(sid).noise.range_std)
    world = World(sc, seed=2)
    s0 = world.scan()
    for fwd, rev in (("F", "B"), ("L", "R"), ((0.8, 0.0), (-0.8, 0.0)), ((0.0, 1.2), (0.0, -1.2))):
        a, b = world.execute(fwd), world.execute(rev)
        assert not a.collision and not b.collision
        assert a.completed == pytest.approx(1.0) and not a.stalled
        s2 = world.scan()
        diff = np.abs(s2 - s0)
        # Within the sensing noise of two independent scans (6 sigma * sqrt 2).
        assert diff.max() < 6 * math.sqrt(2) * sc.noise.range_std
    exact = World(quiet(sid), seed=2)
    s0 = exact.scan()
    exact.execute("F")
    exact.execute("B")
    np.testing.assert_allclose(exact.scan(), s0, atol=1e-9)


def test_free_motion_is_exact_and_actuation_noise_shows_in_odometry():
    world = World(quiet("scitos-room-v1"), seed=1)
    step = world.execute("F")
    assert step.achieved_delta == pytest.approx((0.15, 0.0), abs=1e-9)
    assert step.odom_delta == pytest.approx((0.15, 0.0))
    noisy = World("scitos-room-v1", seed=1)
    step = noisy.execute("F")
    assert step.odom_delta[0] != 0.15
    assert step.achieved_delta[0] == pytest.approx(step.odom_delta[0], abs=1e-9)  # free space: encoders = motion


def test_khepera_turns_on_the_spot_against_a_wall_without_collision():
    sc = quiet("khepera-triangle-v1")
    world = World(sc, seed=1)
    world.set_pose(0.06, sc.robot.radius, -math.pi / 2)  # touching the bottom wall
    for a in ("L", "R", "L", "L"):
        assert not world.execute(a).collision


def test_scitos_rear_compartment_limits_turns():
    sc = quiet("scitos-box-v1")
    world = World(sc, seed=1)
    # In the middle of the 970 mm box a full turn is free (compartment sweeps 0.47 m) ...
    assert not any(world.execute("L").collision for _ in range(9))
    # ... but 0.46 m from a wall with the compartment towards it, the turn hits the wall.
    world.set_pose(0.46, 0.75, 0.0)
    assert world.execute("L").collision
    # A round Khepera-like body of the same radius would have turned freely there.
    world.set_pose(0.46, 0.75, math.pi)  # compartment away from the wall
    assert not world.execute("L").collision


def test_coverage_object_slides_when_pushed_and_stops_with_friction():
    world = World(quiet("coverage-room-v1"), seed=1)
    world.set_pose(2.0, 3.0, 0.0)
    world.place_object(2.7, 3.0)
    step = world.execute("F")
    assert step.collision and not step.stalled
    assert step.object_before == (2.7, 3.0)
    assert step.object_after is not None and step.object_after[0] > 2.85
    assert step.object_after[1] == pytest.approx(3.0, abs=1e-6)
    # Friction stops it: it does not keep sliding.
    x = world.object_position[0]
    back = world.execute("b")
    assert world.object_position[0] == pytest.approx(x, abs=1e-3)
    assert not back.collision
    with pytest.raises(SimError):
        world.place_object(50.0, 1.0)
    with pytest.raises(SimError):
        World("khepera-triangle-v1").place_object(0.05, 0.05)


@pytest.mark.parametrize("sid", SCENARIOS)
def test_numpy_ray_cast_matches_pymunk_segment_queries(sid):
    world = World(quiet(sid), seed=4)
    pat = make_pattern("random", world.scenario, np.random.default_rng(4))
    for _ in range(25):
        world.execute(pat.next_action())
        a, b = world.scan(noise=False), world.scan_reference()
        assert np.array_equal(np.isinf(a), np.isinf(b))
        np.testing.assert_allclose(a[np.isfinite(a)], b[np.isfinite(b)], atol=1e-9)


def test_rep117_no_return_is_plus_inf():
    world = World(quiet("khepera-triangle-v1"), seed=1)
    world.set_pose(0.05, 0.045, math.atan2(-0.045, 0.146))  # beam 0 into the far acute corner
    s = world.scan()
    assert np.isposinf(s).any()  # towards the far acute corner: nothing within 100 mm
    assert (s[np.isfinite(s)] <= 0.1).all() and (s[np.isfinite(s)] >= 0).all()


def test_same_seed_same_rollout_and_reset_replays():
    def rollout(world):
        pat = make_pattern("pairs", world.scenario, np.random.default_rng(9))
        out = []
        for _ in range(300):
            r = world.execute(pat.next_action())
            out.append((r.pose_after, r.odom_delta, r.collision, tuple(world.scan())))
        return out

    a, b = World("scitos-box-v1", seed=7), World("scitos-box-v1", seed=7)
    ra = rollout(a)
    assert ra == rollout(b)
    a.reset(seed=7)
    assert rollout(a) == ra
    assert rollout(World("scitos-box-v1", seed=8)) != ra


@pytest.mark.parametrize("sid", ["khepera-triangle-v1", "scitos-box-v1", "coverage-room-v1"])
@pytest.mark.parametrize("name", ["pairs", "random"])
def test_patterns_drawing_ahead_give_the_actions_of_one_draw_at_a_time(sid, name):
    """Pairs and Random draw their action indices a block at a time: the same actions as one
    ``integers(n)`` call per random action (what they did before), across several blocks."""
    sc = load_scenario(sid)
    pat = make_pattern(name, sc, np.random.default_rng(11), own_rng=True)
    rng = np.random.default_rng(11)
    expected, last = [], ""
    for i in range(3 * pat.BLOCK + 7):
        if name == "pairs" and i % 3 == 1:
            last = sc.reverse[last]
        else:
            last = sc.action_names[int(rng.integers(len(sc.action_names)))]
        expected.append(last)
    assert [pat.next_action() for _ in expected] == expected
    # A generator shared with other draws (the coverage acquisition's): one draw per action.
    shared = np.random.default_rng(11)
    pat = make_pattern(name, sc, shared)
    pat.next_action()
    one = np.random.default_rng(11)
    one.integers(len(sc.action_names))
    assert shared.bit_generator.state == one.bit_generator.state  # one action, one draw: nothing drawn ahead


def test_execute_rejects_bad_actions():
    world = World("khepera-triangle-v1")
    with pytest.raises(ScenarioError, match="unknown action 'X'"):
        world.execute("X")
    with pytest.raises(SimError):
        world.execute(7)
    with pytest.raises(SimError):
        world.execute((math.nan, 0.0))
    with pytest.raises(SimError):
        World("khepera-triangle-v1", seed=-1)


# -- scenario files -----------------------------------------------------------------


def _copy_builtin(tmp_path: Path, sid: str = "khepera-triangle-v1") -> Path:
    src = resources.files("sim_logger").joinpath("scenarios", f"{sid}.toml")
    dst = tmp_path / "my-room.toml"
    with resources.as_file(src) as p:
        shutil.copy(p, dst)
    return dst


def test_user_scenario_file_loads(tmp_path):
    path = _copy_builtin(tmp_path)
    text = path.read_text().replace('id = "khepera-triangle-v1"', 'id = "my-room-v1"')
    path.write_text(text)
    sc = load_scenario(path)
    assert sc.id == "my-room-v1"
    assert World(sc, seed=1).execute("F").action == "F"


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("radius = 0.035", "radius = -0.035", "robot.radius"),
        ("max_speed = 0.09", 'max_speed = "fast"', "robot.max_speed"),
        ("interior = [[0.0, 0.0], [0.196, 0.0], [0.0, 0.125]]", "interior = [[0.0, 0.0], [0.196]]", "room.interior"),
        ('id = "khepera-triangle-v1"', 'id = "khepera"', "id"),
        ("x = 0.0442", "x = 5.0", "start"),
        ('F = "B"', 'F = "Q"', "reverse.F"),
        ("range_max = 0.1", "range_max = 0.0", "sensors.range_max"),
        ("[physics]", "[physics]\nbogus = 1\n[extra]", "extra"),
        ("trans_std = 0.02", "trans_std = -1", "noise.trans_std"),
        ("dt = 0.1", "dt = 0", "physics.dt"),
    ],
)
def test_malformed_scenario_file_names_the_field(tmp_path, old, new, field):
    path = _copy_builtin(tmp_path)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(path) in str(err.value) and field in str(err.value)


def test_unknown_scenario_and_bad_toml(tmp_path):
    with pytest.raises(ScenarioError, match="valid: coverage-room-v1, khepera-triangle-v1"):
        load_scenario("no-such-v1")
    bad = tmp_path / "bad.toml"
    bad.write_text("id = \n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")


# -- patterns -------------------------------------------------------------------------


def test_pairs_pattern_is_random_reverse_random():
    sc = load_scenario("scitos-box-v1")
    pat = make_pattern("pairs", sc, np.random.default_rng(0))
    seq = [pat.next_action() for _ in range(300)]
    assert all(seq[i + 1] == sc.reverse[seq[i]] for i in range(0, 300, 3))
    assert set(seq[2::3]) == set(sc.action_names)


def test_continuous_and_random_patterns():
    sc = load_scenario("scitos-room-v1")
    pat = make_pattern("continuous", sc, np.random.default_rng(0))
    vecs = np.array([pat.next_action() for _ in range(2000)])
    assert ((vecs[:, 0] == 0) ^ (vecs[:, 1] == 0)).all()
    assert np.abs(vecs[:, 0]).max() <= 1.0 and np.abs(vecs[:, 1]).max() <= 1.57
    assert 0.45 < (vecs[:, 1] == 0).mean() < 0.55
    rnd = make_pattern("random", sc, np.random.default_rng(0))
    assert {rnd.next_action() for _ in range(200)} == set(sc.action_names)


def test_model_pairs_from_a_model_file_and_a_chooser(tmp_path):
    from revtool.files import modelfile

    sc = load_scenario("khepera-triangle-v1")
    path = tmp_path / "m.revmodel"
    manifest = {"actions": {"actions": [{"name": n, "vec": [0.0, 0.0]} for n in sc.action_names],
                            "reverse": dict(sc.reverse)}}
    modelfile.save(path, "reversibility", manifest, {"a_fwd": np.array([2, 2, 2], dtype=np.int64)})
    pat = make_pattern("model-pairs", sc, np.random.default_rng(0), model=path)
    seq = [pat.next_action() for _ in range(30)]
    assert set(seq[0::3]) == {"L"} and set(seq[1::3]) == {"R"}
    pat = make_pattern("model-pairs", sc, np.random.default_rng(0), model=lambda rng: "F")
    assert [pat.next_action() for _ in range(2)] == ["F", "B"]
    with pytest.raises(PatternError, match="needs a model"):
        make_pattern("model-pairs", sc, np.random.default_rng(0))
    junk = tmp_path / "junk.revmodel"
    junk.write_bytes(b"not a zip")
    with pytest.raises(PatternError, match=r"junk\.revmodel"):
        make_pattern("model-pairs", sc, np.random.default_rng(0), model=junk)
    with pytest.raises(PatternError, match="valid: pairs, model-pairs, continuous, random"):
        make_pattern("zigzag", sc, np.random.default_rng(0))


def test_gymnasium_style_env():
    from sim_logger import SimEnv

    env = SimEnv("khepera-triangle-v1", max_steps=5)
    obs, info = env.reset(seed=1)
    assert obs.shape == env.observation_shape == (8,) and np.isfinite(obs).all() and obs.max() <= 100.0
    rollout = []
    for k in range(5):
        obs, reward, terminated, truncated, info = env.step(k % 4)
        rollout.append((tuple(obs), reward, info["collision"]))
        assert not terminated and truncated == (k == 4)
        assert {"collision", "stalled", "completed", "pose"} <= set(info)
    env.reset(seed=1)
    assert [(tuple(env.step(k % 4)[0]), ) for k in range(5)] == [(r[0],) for r in rollout]


def test_start_pose_inside_a_wall_is_refused():
    world = World("khepera-triangle-v1")
    with pytest.raises(SimError, match="into a wall"):
        world.reset(pose=(0.01, 0.05, 0.0))


def test_continuous_pattern_keeps_clear_of_obstacles_in_the_room():
    """scitos-room-v1 (keep_clear = 0.1 m): random continuous motion without collisions."""
    world = World("scitos-room-v1", seed=2)
    assert world.scenario.keep_clear == pytest.approx(0.1)
    pat = make_pattern("continuous", world.scenario, np.random.default_rng(2))
    steps = [world.execute(pat.next_action(world)) for _ in range(150)]
    assert sum(s.collision for s in steps) <= 1
    assert max(math.hypot(*s.pose_after[:2]) for s in steps) > 1.0  # it does move about


def test_combined_action_translates_then_rotates():
    world = World(quiet("scitos-room-v1"), seed=1)
    step = world.execute((0.3, 0.5))
    assert step.action == "" and step.action_id == -1
    assert step.achieved_delta == pytest.approx((0.3, 0.5), abs=1e-9)
    assert step.pose_after[:2] == pytest.approx((0.3, 0.0), abs=1e-9)
    assert world.odom_pose == pytest.approx((0.3, 0.0, 0.5))
    assert step.cmd_vel[0] == (0, 0.5, 0.0) and step.cmd_vel[-1][1:] == (0.0, 0.0)


@pytest.mark.parametrize(("sid", "radius", "beams", "rot_std"), [("l-arena-v1", 0.12, 12, 0.03),
                                                                 ("pentagon-pillar-v1", 0.05, 6, 0.03)])
def test_new_noisy_scenarios(cli, tmp_path, sid, radius, beams, rot_std):
    from revtool.logs import read_steps
    from sim_logger.run import run

    s = load_scenario(sid)
    assert s.robot.radius == pytest.approx(radius) and len(s.sensors.angles) == beams
    assert s.noise.rot_std == pytest.approx(rot_std) and s.noise.trans_std > 0
    assert bool(point_in_polygon(s.start[0], s.start[1], s.interior))
    code, _, err = cli("collect", "--scenario", sid, "--pattern", "pairs", "--steps", "80", "--seed", "2",
                       "-o", str(tmp_path / "a.mcap"), "-q")
    assert code == 0, err
    run(sid, "pairs", 80, 2, tmp_path / "b.mcap")
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
    table = read_steps(tmp_path / "a.mcap")
    assert len(table) == 80 and table.n_channels == beams
