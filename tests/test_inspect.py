"""`revtool inspect` on the real bags, on revtool logs, and on bad input (one error line, exit 1)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from logfactory import write_log

from revtool.core.errors import LogError, StepTableError, TopicError
from revtool.logs import TopicMap, read_steps


def _ok(cli, *args):
    code, out, err = cli("inspect", *args)
    assert code == 0, err
    assert "Traceback" not in err
    return out


def _fails(cli, *args, code=1):
    rc, out, err = cli("inspect", *args)
    assert rc == code, (rc, out, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err and out == ""
    return lines[0]


@pytest.mark.parametrize("name, fmt", [
    ("ccny_laser_scan_matcher_demo_ros1.bag", "rosbag1"),
    ("ccny_laser_scan_matcher_demo_mcap", "rosbag2-mcap"),
    ("ccny_laser_scan_matcher_demo_mcap/ccny_laser_scan_matcher_demo_mcap.mcap", "mcap"),
])  # fmt: skip
def test_ccny_bags_360_scans_of_681_beams(cli, real_data, name, fmt):
    s = json.loads(_ok(cli, str(real_data / name), "--json"))["logs"][0]
    assert s["format"] == fmt
    assert s["topics"] == [{"topic": "/scan", "type": "sensor_msgs/msg/LaserScan", "count": 360}]
    assert s["scans"]["/scan"]["beams"] == 681 and s["scans"]["/scan"]["messages"] == 360
    assert s["steps"] is None and "no odometry or cmd_vel topic" in s["steps_note"]
    assert 35 < s["duration_s"] < 36 and len(s["sha256"]) == 64


def test_leg_tracker_topic_without_leading_slash(cli, real_data):
    bag = str(real_data / "leg_tracker_positive_2.bag")
    s = json.loads(_ok(cli, bag, "--json"))["logs"][0]
    assert s["scans"]["right_scan"]["messages"] == 243
    for name in ("right_scan", "/right_scan"):
        # The topic is found either way; what is missing then is a motion source.
        with pytest.raises(StepTableError, match="no odometry or cmd_vel topic"):
            read_steps(bag, TopicMap(scan_topic=name))
    with pytest.raises(TopicError, match="no topic '/left_scan'"):
        read_steps(bag, TopicMap(scan_topic="/left_scan"))
    out = _ok(cli, bag, "--scan-topic", "/right_scan")
    assert "right_scan" in out


def test_two_scanners(cli, real_data):
    bag = real_data / "obstacle_detector_scans_demo.bag"
    s = json.loads(_ok(cli, str(bag), "--json"))["logs"][0]
    assert {t: v["messages"] for t, v in s["scans"].items()} == {"/front_scan": 331, "/rear_scan": 330}
    assert s["scans"]["/front_scan"]["beams"] == 726
    assert "several LaserScan topics (/front_scan, /rear_scan)" in s["steps_note"]
    with pytest.raises(TopicError, match=r"several LaserScan topics \(/front_scan, /rear_scan\); choose one with --scan-topic"):
        read_steps(bag)
    s = json.loads(_ok(cli, str(bag), "--json", "--scan-topic", "front_scan"))["logs"][0]
    assert "several" not in s["steps_note"]  # the scan topic is chosen; no odometry remains the issue


@pytest.mark.slow
def test_aces3_db3_and_turtlebot(cli, real_data):
    s = json.loads(_ok(cli, str(real_data / "aces3_utaustin_300s_db3"), "--json"))["logs"][0]
    assert s["format"] == "rosbag2-sqlite3" and s["scans"]["/scan"]["beams"] == 180
    assert {t["topic"]: t["count"] for t in s["topics"]} == {"/odom": 1854, "/scan": 1853}
    st = s["steps"]
    assert st["count"] > 100 and st["segmented"] and st["collisions"] is None and st["collision_source"] == "none"
    assert s["verdict"]["learnable"] is False and "0 reversals in" in s["verdict"]["line"]
    out = _ok(cli, str(real_data / "fuse_turtlebot3_gazebo.bag"), "--cmd-vel-topic", "/cmd_vel")
    assert "segmented from /cmd_vel" in out and "labels: stall: commanded /cmd_vel vs achieved /odom" in out
    assert "verdict: too few to learn: 0 reversals in" in " ".join(out.split())


def test_revtool_log_shows_actions_and_collisions(cli, tmp_path):
    rng = np.random.default_rng(0)
    acts = ["F", "B", "F", "L", "R", "F"]
    path = write_log(tmp_path / "r.mcap", rng.uniform(0, 1, (7, 8)), acts, collisions=[0, 1, 0, 0, 1, 0],
                     action_set={"F": (0.1, 0), "B": (-0.1, 0), "L": (0, 0.5), "R": (0, -0.5)})  # fmt: skip
    s = json.loads(_ok(cli, str(path), "--json"))["logs"][0]
    assert s["steps"]["actions"] == {"F": 3, "B": 1, "L": 1, "R": 1}
    assert s["steps"]["collisions"] == 2 and s["steps"]["collision_known"]
    assert s["run_info"]["scenario"] == "test-v1"
    assert {t["topic"] for t in s["topics"]} >= {"/scan", "/revtool/action", "/revtool/run", "/odom", "/tf", "/cmd_vel"}
    out = _ok(cli, str(path))
    assert "F 3" in out and "collisions: 2" in out


@pytest.mark.slow
def test_several_real_bags_at_once(real_data):
    bag = real_data / "fuse_turtlebot3_gazebo.bag"
    one = read_steps(bag, TopicMap(max_step_s=2.0))
    two = read_steps([bag, bag], TopicMap(max_step_s=2.0), allow_repeats=True)  # refused by default
    assert len(two) == 2 * len(one) and set(two.episode.tolist()) == {0, 1}
    assert [s.sha256 for s in two.sources] == [one.sources[0].sha256] * 2
    assert two.meta["replaced_pos_inf"] == 2 * one.meta["replaced_pos_inf"]


# -- bad input: one error line, exit 1, nothing written -------------------------------


def test_broken_index_bag(cli, real_data, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = _fails(cli, str(real_data / "ccny_demo_2012_broken_index.bag"))
    assert "ccny_demo_2012_broken_index.bag" in line and "index" in line
    assert list(tmp_path.iterdir()) == []


def test_pre_2_0_bag_names_its_format(cli, real_data):
    line = _fails(cli, str(real_data / "ccny_sparsifier_demo_rosrecord_v1.2.bag"))
    assert "ROSRECORD V1.2" in line and "pre-2.0" in line


@pytest.mark.slow
def test_husky_bag_without_laser_lists_topics(cli, real_data):
    bag = real_data / "robot_localization_test1.bag"
    with pytest.raises(TopicError, match=r"no sensor_msgs/LaserScan topic.*/fix .*/husky_velocity_controller/odom .*/imu/data"):
        read_steps(bag)
    s = json.loads(_ok(cli, str(bag), "--json"))["logs"][0]
    assert "/husky_velocity_controller/odom" in s["steps_note"] and s["scans"] == {}
    line = _fails(cli, str(bag), "--scan-topic", "/scan")
    assert "no topic '/scan'" in line and "/imu/data (sensor_msgs/msg/Imu)" in line


@pytest.mark.parametrize("make, match", [
    (lambda p: p / "missing.mcap", "no such file"),
    (lambda p: (p / "empty").mkdir() or p / "empty", "empty directory"),
    (lambda p: (p / "notes.mcap").write_text("just some text\n") and p / "notes.mcap", "text file"),
], ids=["missing", "empty-dir", "text-named-mcap"])  # fmt: skip
def test_bad_paths(cli, tmp_path, make, match):
    path = make(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    assert match in _fails(cli, str(path))
    assert sorted(tmp_path.rglob("*")) == before


def test_truncated_mcap(cli, tmp_path):
    path = write_log(tmp_path / "r.mcap", np.ones((30, 8)), ["F"] * 29, action_set={"F": (0.1, 0)})
    data = path.read_bytes()
    for cut in (9, 100, len(data) // 3, len(data) // 2, len(data) - 40, len(data) - 1):
        p = tmp_path / f"cut{cut}.mcap"
        p.write_bytes(data[:cut])
        assert str(p) in _fails(cli, str(p))


def test_usage_errors_exit_2(cli, tmp_path):
    path = write_log(tmp_path / "r.mcap", np.ones((3, 8)), ["F"] * 2, action_set={"F": (0.1, 0)})
    _fails(cli, str(path), "--ros-distro", "hydro", code=2)
    _fails(cli, str(path), "--channels", "x:y", code=2)
    _fails(cli, str(path), "--odom-topic", "/odom", "--cmd-vel-topic", "/cmd_vel", code=2)


@pytest.fixture(scope="module")
def small_logs(tmp_path_factory):
    """The same small log zstd-compressed and uncompressed (flips then hit CDR bytes directly)."""
    rng = np.random.default_rng(4)
    states = rng.uniform(0, 2, (9, 6))
    out = []
    for comp in ("zstd", "none"):
        path = write_log(tmp_path_factory.mktemp("fuzz") / f"small-{comp}.mcap", states, ["F", "B"] * 4,
                         action_set={"F": (0.1, 0), "B": (-0.1, 0)}, collisions=[0, 1] * 4, compression=comp)  # fmt: skip
        out.append(path.read_bytes())
    return out


@pytest.mark.slow
@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_truncate_and_flip_never_tracebacks(cli, tmp_path, small_logs, data):
    raw = bytearray(small_logs[data.draw(st.integers(0, 1), label="log")])
    cut = data.draw(st.integers(0, len(raw)), label="cut")
    flips = data.draw(st.lists(st.tuples(st.integers(0, len(raw) - 1), st.integers(1, 255)), max_size=6), label="flips")
    for pos, x in flips:
        raw[pos] ^= x
    if data.draw(st.booleans(), label="truncate"):
        raw = raw[:cut]
    path = tmp_path / "fuzz.mcap"
    path.write_bytes(bytes(raw))
    code, out, err = cli("inspect", str(path), "--json")
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 0:
        json.loads(out)
    else:
        assert code == 1 and err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    try:
        read_steps(path)
    except LogError:
        pass
