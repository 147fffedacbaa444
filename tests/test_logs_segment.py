"""Step segmentation from odometry / cmd_vel: simulated ground truth and the real TurtleBot3 bag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from revtool.core.errors import StepTableError
from revtool.core.steptable import ActionSet
from revtool.logs import TopicMap, read_steps
from revtool.logs.segment import from_cmd_vel, from_odometry, snap
from revtool.pairs import read_with_actions, with_auto_actions
from sim_logger.mcap_log import TIME_OFFSET_NS, RunLogWriter

ACTIONS = {"F": (0.15, 0.0), "B": (-0.15, 0.0), "L": (0.0, math.radians(42)), "R": (0.0, -math.radians(42))}
ASET = ActionSet.from_dict({"actions": [{"name": k, "vec": list(v)} for k, v in ACTIONS.items()],
                            "reverse": {"F": "B", "B": "F", "L": "R", "R": "L"}})  # fmt: skip


def _sim_log(path, n=120, seed=7, with_actions=True):
    """Discrete steps executed by velocity control, odometry at 20 Hz, 0.4 s still between steps."""
    rng = np.random.default_rng(seed)
    names = rng.choice(list(ACTIONS), n)
    info = {"actions": [{"name": k, "vec": list(v)} for k, v in ACTIONS.items()], "reverse": dict(ASET.reverse),
            "state": {"topic": "/scan", "scale": 1000.0}}  # fmt: skip
    truth = []
    stalls = []
    x = y = yaw = 0.0
    t = 0
    dt = 50_000_000
    with RunLogWriter(path, info) as log:
        def sample(t, v=0.0, w=0.0):
            log.odom(t, x, y, yaw, v=v, w=w)
            log.odom(t, x + 0.01, y, yaw, topic="/ground_truth")

        for _ in range(8):  # still at the start
            sample(t)
            t += dt
        for k, name in enumerate(names):
            vec = np.array(ACTIONS[name])
            stalled = rng.random() < 0.1
            achieved = vec * rng.normal(1.0, 0.05) * (0.3 if stalled else 1.0)  # noise, some stalls
            stalls.append(stalled)
            speed = 0.3 if vec[0] else 1.0
            ticks = max(2, math.ceil(abs(achieved).max() / speed / 0.05))
            start = t
            log.scan(start, rng.uniform(0.2, 3.0, 16), -math.pi, math.pi / 8, 0.05, 5.0)
            log.cmd_vel(start, vec[0] / (ticks * 0.05), vec[1] / (ticks * 0.05))
            for _ in range(ticks):
                x += achieved[0] / ticks * math.cos(yaw)
                y += achieved[0] / ticks * math.sin(yaw)
                yaw += achieved[1] / ticks
                t += dt
                sample(t, achieved[0] / (ticks * 0.05), achieved[1] / (ticks * 0.05))
            log.cmd_vel(t, 0.0, 0.0)
            log.scan(t, rng.uniform(0.2, 3.0, 16), -math.pi, math.pi / 8, 0.05, 5.0)
            if with_actions:
                log.action(start, t, step=k, action=str(name), action_id=list(ACTIONS).index(name), action_vec=vec,
                           achieved_delta=achieved)  # fmt: skip
            truth.append((start, t, str(name)))
            for _ in range(8):  # stationary period
                t += dt
                sample(t)
    _sim_log.stalls = np.array(stalls)  # type: ignore[attr-defined]
    return truth


def _recovered(table, truth):
    names = table.action_names()
    ends = table.meta["step_end"]
    hits = 0
    for start0, end0, name in truth:
        start, end = start0 + TIME_OFFSET_NS, end0 + TIME_OFFSET_NS
        k = np.flatnonzero((table.t < end) & (ends > start))
        if len(k) == 1 and names[k[0]] == name and abs(table.t[k[0]] - start) <= 100_000_000:
            hits += 1
    return hits / len(truth)


def test_segmentation_recovers_true_steps_ignoring_action_topic(tmp_path):
    path = tmp_path / "sim.mcap"
    truth = _sim_log(path)
    table = read_steps(path, TopicMap(odom_topic="/odom", snap_actions=ASET))
    assert table.meta["source"] == "segmented" and table.meta["step_source"] == "/odom"
    assert _recovered(table, truth) >= 0.95
    assert abs(len(table) - len(truth)) <= 0.05 * len(truth)
    assert table.action_set.names == ASET.names
    # Labels from stalls: commanded (/cmd_vel) vs achieved (/odom), the source stated.
    assert table.meta["collision_source"] == "stall" and "/cmd_vel" in table.meta["collision_labels"]
    assert table.collision_known.mean() >= 0.95
    assert table.collision.sum() >= 0.8 * _sim_log.stalls.sum()
    assert table.collision.sum() <= 1.2 * _sim_log.stalls.sum()


def test_segmentation_with_action_topic_stripped(tmp_path):
    path = tmp_path / "stripped.mcap"
    truth = _sim_log(path, seed=11, with_actions=False)
    table = read_steps(path, TopicMap(snap_actions=ASET))  # auto: commands first, /odom for the labels
    assert table.meta["step_source"] == "/cmd_vel" and table.meta["odom_topic"] == "/odom"
    assert _recovered(table, truth) >= 0.95
    odom = read_steps(path, TopicMap(odom_topic="/odom", snap_actions=ASET))  # /odom preferred over /ground_truth
    assert odom.meta["step_source"] == "/odom" and _recovered(odom, truth) >= 0.95
    plain = read_steps(path, TopicMap(odom_topic="/odom", snap_actions="none"))  # continuous actions
    assert (plain.action_id == -1).all() and plain.action_set is None
    read = read_steps(path)  # the defaults: commanded steps, the action set left to derive after reading
    assert read.action_set is None and (read.action_id == -1).all() and read.meta["snap_actions"] == "auto"
    auto = with_auto_actions(read)  # pairs/: an automatic action set and its reverse pairs
    assert with_auto_actions(plain) is plain and with_auto_actions(table) is table  # nothing to derive
    assert np.array_equal(read_with_actions(path).action_id, auto.action_id)
    assert sorted(n[0] for n in auto.action_set.names) == ["B", "F", "L", "R"]
    assert set(auto.action_set.names) == {"F0.15", "B0.15", "L42", "R42"}
    # This log's scans are random numbers: no action restores them, and the report says why.
    report = auto.meta["auto_actions"]
    assert not auto.action_set.reverse and set(report["unpaired"]) == set(auto.action_set.names)
    assert np.median(np.abs(np.abs(plain.action_vec).max(axis=1) - 0.15 * (np.abs(plain.action_vec[:, 0]) > 0.01)
                            - math.radians(42) * (np.abs(plain.action_vec[:, 1]) > 0.01))) < 0.02  # fmt: skip


def test_segmentation_from_cmd_vel_agrees_with_odom_on_sim(tmp_path):
    path = tmp_path / "cmd.mcap"
    truth = _sim_log(path, seed=3)
    a = read_steps(path, TopicMap(cmd_vel_topic="/cmd_vel", snap_actions=ASET))
    assert _recovered(a, truth) >= 0.95


def test_segments_unit():
    t = np.arange(0, 20) * 100_000_000
    x = np.array([0] * 5 + [0.1, 0.2, 0.3] + [0.3] * 5 + [0.3] * 7, float)
    yaw = np.array([0] * 13 + [0.2, 0.4] + [0.4] * 5, float)
    seg = from_odometry(t, x, np.zeros(20), yaw, still_speed=0.01, still_turn_rate=0.02)
    assert len(seg.start) == 2
    np.testing.assert_allclose(seg.action, [[0.3, 0.0], [0.0, 0.4]], atol=1e-12)
    assert seg.start[0] == t[4] and seg.end[0] == t[7]
    # A motion running into the end of the log is partial.
    seg = from_odometry(t, np.linspace(0, 1, 20), np.zeros(20), np.zeros(20), still_speed=0.01, still_turn_rate=0.02)
    assert len(seg.start) == 0 and seg.dropped_partial == 1
    ids, _ = snap(np.array([[0.14, 0.01], [0.0, -0.6]]), ASET.vectors())
    assert [ASET.names[i] for i in ids] == ["F", "R"]
    c = from_cmd_vel(np.array([0, 1, 3, 4]) * 10**9, np.array([0, 0.5, 0, 0]), np.array([0, 0, 0, 0.0]),
                     still_speed=0.01, still_turn_rate=0.01)  # fmt: skip
    np.testing.assert_allclose(c.action, [[1.0, 0.0]])


STRICT = {"max_step_s": 0.0, "min_piece_s": 1e9, "snap_actions": "none"}  # one step per motion, no splitting


@pytest.mark.slow
def test_turtlebot3_odom_and_cmd_vel_agree(real_data):
    bag = real_data / "fuse_turtlebot3_gazebo.bag"
    # Strict definition (one step per motion): the robot drives continuously between the stills at both ends.
    a = read_steps(bag, TopicMap(odom_topic="/odom", **STRICT))
    b = read_steps(bag, TopicMap(cmd_vel_topic="/cmd_vel", **STRICT))
    assert len(a) == len(b) == 1
    assert abs(a.t[0] - b.t[0]) < 200_000_000 and abs(a.meta["step_end"][0] - b.meta["step_end"][0]) < 200_000_000
    assert 24.0 < a.action_vec[0, 0] < 25.0  # the signed path length: SOURCES.md says 24.8 m driven
    # The defaults: arcs split where the turn changes direction, pieces of at most 4 s.
    a = read_steps(bag, TopicMap(odom_topic="/odom"))
    b = read_steps(bag)  # commands first
    assert b.meta["step_source"] == "/cmd_vel" and a.meta["step_source"] == "/odom"
    assert 30 <= len(a) <= 60 and 30 <= len(b) <= 60
    # Pieces of at most 2 s from each source: about the same pieces, the same motion.
    a = read_steps(bag, TopicMap(odom_topic="/odom", max_step_s=2.0))
    b = read_steps(bag, TopicMap(cmd_vel_topic="/cmd_vel", max_step_s=2.0))
    assert abs(len(a) - len(b)) <= 5
    # The same driving: commanded and achieved path length and turning agree in total.
    np.testing.assert_allclose(a.action_vec[:, 0].sum(), b.action_vec[:, 0].sum(), rtol=0.05)
    np.testing.assert_allclose(np.abs(a.action_vec[:, 1]).sum(), np.abs(b.action_vec[:, 1]).sum(), rtol=0.15)
    assert a.n_channels == 360 and a.meta["replaced_pos_inf"] > 0 and np.isfinite(a.state_before).all()
    assert a.state_before.max() <= 3.5 + 1e-6  # +inf -> range_max (REP 117)


def test_aces3_steps_from_odom(real_data):
    bag = real_data / "aces3_utaustin_300s_db3"
    t = read_steps(bag, TopicMap(**STRICT))
    assert t.sources[0].format == "rosbag2-sqlite3" and t.meta["step_source"] == "/odom"
    assert len(t) == 5 and t.meta["dropped_partial_steps"] == 1 and t.n_channels == 180
    np.testing.assert_allclose((t.meta["step_end"] - t.t) * 1e-9, [8.7, 7.6, 67.0, 9.1, 45.8], atol=0.06)
    assert t.meta["above_range_max"] > 0  # CARMEN's 50.00 m "no return" kept verbatim
    assert not t.collision_known.any() and t.meta["collision_source"] == "none"
    assert "no cmd_vel" in t.meta["collision_labels"]
    pieces = read_steps(bag)  # the defaults: split where the kind of motion changes, <= 4 s
    assert len(pieces) > 100 and ((pieces.meta["step_end"] - pieces.t) * 1e-9).max() <= 4.0 + 0.5
    # Only the piece at the log's end is dropped now: the pieces cover nearly all of the 69.1 m driven.
    assert 60 < pieces.action_vec[:, 0].sum() < 69.2 and pieces.action_vec[:, 0].sum() > t.action_vec[:, 0].sum()


def test_no_motion_source_says_so(real_data):
    with pytest.raises(StepTableError, match="no odometry or cmd_vel topic"):
        read_steps(real_data / "ccny_laser_scan_matcher_demo_ros1.bag")


def test_simulator_reference_log_segmented_from_cmd_vel():
    """The embedded simulator's own log: strip nothing, ignore /revtool/action, segment /cmd_vel."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "datasets" / "logs" / "scitos-box-v1-pairs-s1.mcap"
    if not path.exists():
        pytest.skip("reference log not generated yet")
    ref = read_steps(path)
    seg = read_steps(path, TopicMap(cmd_vel_topic="/cmd_vel", snap_actions=ref.action_set))
    assert seg.meta["source"] == "segmented" and seg.meta["collision_source"] != "simulator"
    names_ref, names_seg = ref.action_names(), seg.action_names()
    hits = 0
    for i in range(len(ref)):
        k = np.flatnonzero(np.abs(seg.t - ref.t[i]) <= 100_000_000)
        hits += len(k) == 1 and names_seg[k[0]] == names_ref[i]
    assert hits >= 0.95 * len(ref)
