"""Robot-style recording (sim_logger.robot_style) read back through the one reading layer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader

from revtool.logs import TopicMap, read_steps
from revtool.pairs import read_with_actions
from sim_logger.mcap_log import HAZARD_VECTOR, T_ODOM, T_TF, T_TWIST, typestore
from sim_logger.robot_style import encode_hazards
from sim_logger.run import run


def _ser(msg, typename):
    return bytes(typestore().serialize_cdr(msg, typename, little_endian=True))


def _header(t_ns, frame):
    T = typestore().types
    t = t_ns + 1_000_000_000
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9), frame_id=frame)


@settings(max_examples=40, deadline=None)
@given(t=st.integers(0, 10**13), frames=st.lists(st.sampled_from(["bump_front_center", "bump_left", "b", "bump_back_right"]),
                                               max_size=3))  # fmt: skip
def test_hazard_encoder_is_byte_equal_to_rosbags(t, frames):
    T = typestore().types
    H = T["irobot_create_msgs/msg/HazardDetection"]
    vec = T[HAZARD_VECTOR](header=_header(t, "base_link"), detections=[H(header=_header(t, f), type=1) for f in frames])
    assert encode_hazards(t, frames) == _ser(vec, HAZARD_VECTOR)


@pytest.fixture(scope="module")
def scitos(tmp_path_factory):
    d = tmp_path_factory.mktemp("robot")
    robot, ref = d / "robot.mcap", d / "ref.mcap"
    summary = run("scitos-box-v1", "pairs", 80, seed=3, out_path=robot, style="robot", reference=ref)
    return robot, ref, summary


@pytest.mark.slow
def test_robot_log_has_robot_topics_only(scitos):
    robot, _, summary = scitos
    with AnyReader([robot]) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        counts = {c.topic: c.msgcount for c in r.connections}
        assert types == {"/cmd_vel": T_TWIST, "/odom": T_ODOM, "/tf": T_TF, "/scan": "sensor_msgs/msg/LaserScan",
                         "/hazard_detection": HAZARD_VECTOR, "/ground_truth": T_ODOM, "/tf_static": T_TF}  # fmt: skip
        duration = (r.end_time - r.start_time) * 1e-9
        assert counts["/odom"] / duration == pytest.approx(50, rel=0.02)
        assert counts["/scan"] / duration == pytest.approx(10, rel=0.02)
        assert counts["/cmd_vel"] / duration == pytest.approx(20, rel=0.02)
        hits = 0
        for conn, _, raw in r.messages(connections=[c for c in r.connections if c.topic == "/hazard_detection"]):
            msg = r.deserialize(raw, conn.msgtype)  # from the definition embedded in the file
            hits += bool(msg.detections)
            assert all(d.type == 1 and d.header.frame_id.startswith("bump_") for d in msg.detections)
        assert hits > 0 and summary.collisions > 0
        # Scans are asynchronous with the steps: not at the commands' ticks.
        scans = [t for c, t, _ in r.messages(connections=[c for c in r.connections if c.topic == "/scan"])]
        assert all((t - 10**9) % 50_000_000 for t in scans)


def test_same_seed_same_bytes_and_the_reference_changes_nothing(tmp_path, scitos):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    run("khepera-triangle-v1", "pairs", 15, seed=5, out_path=a, style="robot")
    run("khepera-triangle-v1", "pairs", 15, seed=5, out_path=b, style="robot", reference=tmp_path / "ref.mcap")
    assert a.read_bytes() == b.read_bytes()
    run("khepera-triangle-v1", "pairs", 15, seed=6, out_path=tmp_path / "c.mcap", style="robot")
    assert (tmp_path / "c.mcap").read_bytes() != a.read_bytes()


def _match(tab, ref_path, tol=100_000_000):
    from revtool.logs.messages import collect_topics
    from revtool.logs.reader import open_log

    with open_log(Path(ref_path)) as (r, _):
        ac = collect_topics(r, Path(ref_path), {"/revtool/action": "action"}, None)["/revtool/action"]
    ts, te = tab.t, tab.meta["step_end"]
    out = np.full(len(ac["start"]), -1)
    for i, (s, e) in enumerate(zip(ac["start"], ac["end"], strict=True)):
        k = np.flatnonzero((ts < e) & (te > s))
        if len(k) == 1 and abs(ts[k[0]] - s) <= tol and abs(te[k[0]] - e) <= tol:
            out[i] = k[0]
    return out, ac


def test_automatic_pipeline_recovers_the_commanded_steps(scitos):
    robot, ref_path, _ = scitos
    tab = read_with_actions(robot, TopicMap(scale=1000))
    ref = read_steps(ref_path)
    assert tab.meta["step_source"] == "/cmd_vel" and tab.meta["collision_source"] == "bumper"
    m, ac = _match(tab, ref_path)
    assert (m >= 0).mean() >= 0.95
    ok = m >= 0
    # Derived bumper labels against the simulator's collision flag of the same run.
    assert (tab.collision[m[ok]] == ac["collision"][ok]).mean() >= 0.9
    stall = read_steps(robot, TopicMap(scale=1000, collision_labels="stall"))
    assert stall.meta["collision_source"] == "stall"
    # Automatic actions: the four commanded ones, their names by direction and size, their reverses.
    names = tab.action_set.names
    assert sorted(n[0] for n in names) == ["B", "F", "L", "R"]
    truth = ref.action_names()[ok]
    found = tab.action_names()[m[ok]]
    assert np.mean([f[0] == t for f, t in zip(found, truth, strict=True)]) >= 0.95
    rev = dict(tab.action_set.reverse)
    assert {k[0] + v[0] for k, v in rev.items()} <= {"FB", "BF", "LR", "RL"} and len(rev) >= 2


def test_teleop_pattern_and_cli(cli, tmp_path):
    out = tmp_path / "t.mcap"
    code, _, err = cli("collect", "--scenario", "scitos-box-v1", "--pattern", "teleop", "--steps", "12", "--style", "robot",
                       "--no-bumper", "-o", str(out), "--quiet")  # fmt: skip
    assert code == 0, err
    with AnyReader([out]) as r:
        assert "/hazard_detection" not in {c.topic for c in r.connections}
    tab = read_steps(out)
    assert tab.meta["collision_source"] in ("stall", "none") and len(tab) >= 8
    code, _, err = cli("collect", "--scenario", "scitos-box-v1", "--steps", "3", "--no-bumper", "-o", str(tmp_path / "x.mcap"))
    assert code == 2 and "--style robot" in err
    code, _, err = cli("collect", "--scenario", "scitos-box-v1", "--pattern", "teleop", "--steps", "3", "-o", str(tmp_path / "y.mcap"))
    assert code != 0 and "teleop" in err and "Traceback" not in err
