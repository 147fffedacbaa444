"""The vectorised decoders agree with rosbags' deserializer, message for message."""

from __future__ import annotations

import numpy as np
import pytest
from logfactory import write_log
from rosbags.highlevel import AnyReader

from revtool.logs import decode, kinds
from revtool.logs.kinds.laserscan import laser_scans
from revtool.logs.reader import open_log


def _compare(path, max_per_topic=400):
    """Decode every supported topic both ways and compare all fields."""
    checked = set()
    with open_log(path) as (reader, _):
        ros1 = not reader.is2
        by_topic: dict[str, tuple[str, list[bytes]]] = {}
        for conn, _, raw in reader.messages():
            kind = kinds.of_type(conn.msgtype)
            if kind is None:
                continue
            entry = by_topic.setdefault(conn.topic, (conn.msgtype, []))
            if len(entry[1]) < max_per_topic:
                entry[1].append(raw)
        for topic, (msgtype, raws) in by_topic.items():
            kind = kinds.of_type(msgtype)
            assert kind is not None
            fast = kind.fast(raws, ros1)
            slow = kind.objects([reader.deserialize(r, msgtype) for r in raws])
            assert fast.keys() == slow.keys(), topic
            for key in fast:
                np.testing.assert_array_equal(fast[key], slow[key], err_msg=f"{path.name} {topic} {key}")
            checked.add(kind.name)
    return checked


def test_revtool_log_all_topics_match_deserializer(tmp_path):
    rng = np.random.default_rng(1)
    states = rng.uniform(0.01, 3.0, (30, 16))
    states[3, 2], states[5, 0], states[7, 1] = np.inf, np.nan, -np.inf
    acts = rng.choice(["F", "B", "L", "R"], 29).tolist()
    aset = {"F": (0.15, 0.0), "B": (-0.15, 0.0), "L": (0.0, 0.73), "R": (0.0, -0.73)}
    path = write_log(tmp_path / "r.mcap", states, acts, action_set=aset, collisions=rng.random(29) < 0.3,
                     rewards=rng.normal(size=29), completed=rng.random(29))  # fmt: skip
    assert _compare(path) == {"scan", "odom", "twist", "action"}


REAL = [
    "ccny_laser_scan_matcher_demo_ros1.bag",
    "ccny_laser_scan_matcher_demo_mcap",
    "leg_tracker_positive_2.bag",
    "obstacle_detector_scans_demo.bag",
    "aces3_utaustin_300s_db3",
    "fuse_turtlebot3_gazebo.bag",
    "robot_localization_test1.bag",
]


@pytest.mark.slow
@pytest.mark.parametrize("name", REAL)
def test_real_bags_match_deserializer(real_data, name):
    checked = _compare(real_data / name, max_per_topic=300)
    assert checked, f"{name}: nothing decoded"


def test_big_endian_cdr_is_refused_by_fast_path():
    raw = b"\x00\x00\x00\x00" + bytes(40)
    with pytest.raises(decode.FastPathError):
        laser_scans([raw], ros1=False)


def test_message_ending_early_is_refused_by_fast_path(real_data):
    with AnyReader([real_data / "ccny_laser_scan_matcher_demo_ros1.bag"]) as r:
        raw = next(raw for _, _, raw in r.messages())
    with pytest.raises(decode.FastPathError):
        laser_scans([raw, raw[:-9]], ros1=True)
