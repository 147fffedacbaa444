"""The MCAP writer of sim_logger: schema, determinism, CDR fast path, and the test log factory."""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from logfactory import write_log
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from sim_logger.mcap_log import TIME_OFFSET_NS, RunLogWriter, encode_laser_scan, typestore


def _write(path, n=3):
    with RunLogWriter(path, {"scenario": "unit-v1", "seed": 3}) as log:
        for i in range(n + 1):
            t = i * 250_000_000
            log.scan(t, [0.5, 1.0 + i, np.inf, np.nan], -1.0, 0.5, 0.01, 5.0)
            log.odom(t, 0.1 * i, 0.0, 0.2 * i)
            log.odom(t, 0.1 * i, 0.0, 0.2 * i, topic="/ground_truth")
            log.tf(t, 0.1 * i, 0.0, 0.2 * i)
            log.cmd_vel(t, 0.1, 0.0)
            log.object(t, 1.0, 2.0)
            if i:
                log.action((i - 1) * 250_000_000, t, step=i - 1, action="F", action_id=0, action_vec=(0.1, 0.0),
                           collision=i == 2, completed=1.0, reward=0.5)  # fmt: skip
    return path


def test_schema_profile_and_topics(tmp_path):
    path = _write(tmp_path / "a.mcap")
    with path.open("rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        assert "mcap-python" not in header.library
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        names = {s.name for s in summary.schemas.values()}
        assert "revtool_msgs/msg/ActionStep" in names and "sensor_msgs/msg/LaserScan" in names
        meta = list(reader.iter_metadata())
        assert meta[0].name == "revtool" and json.loads(meta[0].metadata["run_info"])["scenario"] == "unit-v1"
        first = next(iter(reader.iter_messages(log_time_order=False)))
        assert first[1].topic == "/revtool/run" and first[2].log_time == TIME_OFFSET_NS
    with AnyReader([path]) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert counts == {"/revtool/run": 1, "/scan": 4, "/odom": 4, "/ground_truth": 4, "/tf": 4,
                          "/cmd_vel": 4, "/revtool/object": 4, "/revtool/action": 3}  # fmt: skip
        acts = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages() if c.topic == "/revtool/action"]
    assert [a.collision for a in acts] == [False, True, False]
    assert acts[1].start.sec * 10**9 + acts[1].start.nanosec == TIME_OFFSET_NS + 250_000_000
    assert acts[1].header.stamp.sec * 10**9 + acts[1].header.stamp.nanosec == TIME_OFFSET_NS + 500_000_000


@pytest.mark.slow
def test_same_calls_same_bytes_across_processes(tmp_path):
    a = _write(tmp_path / "a.mcap")
    code = f"import sys; sys.path.insert(0, {str(__import__('pathlib').Path(__file__).parent)!r}); " \
           f"from test_mcap_log import _write; _write(__import__('pathlib').Path({str(tmp_path / 'b.mcap')!r}))"
    subprocess.run([sys.executable, "-c", code], check=True)
    digest = [hashlib.sha256(p.read_bytes()).hexdigest() for p in (a, tmp_path / "b.mcap")]
    assert digest[0] == digest[1]


@pytest.mark.parametrize("frame", ["", "l", "la", "las", "laser", "base_scan_link"])
def test_fast_scan_encoding_matches_rosbags(frame):
    store = typestore()
    T = store.types
    rng = np.array([0.25, np.inf, -np.inf, np.nan, 3.0], np.float32)
    t = 12 * 10**9 + 345
    fast = encode_laser_scan(t, frame, rng, -1.0, 1.0, 0.5, 0.1, 4.0)
    msg = T["sensor_msgs/msg/LaserScan"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=12, nanosec=345), frame_id=frame),
        angle_min=-1.0, angle_max=1.0, angle_increment=0.5, time_increment=0.0, scan_time=0.0,
        range_min=0.1, range_max=4.0, ranges=rng, intensities=np.zeros(0, np.float32),
    )  # fmt: skip
    assert fast == bytes(store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan", little_endian=True))


def test_exception_removes_partial_file(tmp_path):
    path = tmp_path / "x.mcap"
    with pytest.raises(RuntimeError), RunLogWriter(path, {}) as log:
        log.scan(0, [1.0], 0.0, 0.1, 0.0, 2.0)
        raise RuntimeError("boom")
    assert not path.exists()


def test_unknown_action_field_is_refused(tmp_path):
    with RunLogWriter(tmp_path / "y.mcap", {}) as log, pytest.raises(TypeError, match="colision"):
        log.action(0, 1, colision=True)


def test_logfactory_chain_form(tmp_path):
    states = np.arange(12, dtype=float).reshape(4, 3)
    path = write_log(tmp_path / "f.mcap", states, ["F", "B", "F"], [[0.1, 0], [-0.1, 0], [0.1, 0]], [0, 1, 0])
    with AnyReader([path]) as r:
        run = next(json.loads(r.deserialize(raw, c.msgtype).data) for c, _, raw in r.messages() if c.topic == "/revtool/run")
        scans = [r.deserialize(raw, c.msgtype).ranges for c, _, raw in r.messages() if c.topic == "/scan"]
    assert run["reverse"] == {"F": "B", "B": "F"} and run["steps"] == 3
    assert [a["name"] for a in run["actions"]] == ["F", "B"]
    np.testing.assert_array_equal(np.array(scans), states)
    assert math.isclose(run["state"]["scale"], 1.0)
