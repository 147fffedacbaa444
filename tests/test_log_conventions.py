"""Logs that ROS tools and Foxglove show whole (issue 19): for each scenario's shipped log, a
robot-style log and a coverage run log, every frame a message names is connected to ``map`` through ``/tf`` and
``/tf_static``; every message decodes with mcap-ros2-support's decoder (independent of
rosbags) to the same stamps and frames rosbags reads; each channel carries rosbag2's
``offered_qos_profiles`` and type hash; the ``rosbag2`` metadata record agrees with the file."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from sim_logger import run
from sim_logger.mcap_log import typestore

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "datasets" / "logs").glob("*.mcap"))
SCENARIOS = sorted(p.stem for p in (ROOT / "sim_logger" / "scenarios").glob("*.toml"))


def test_every_scenario_has_a_shipped_log():
    assert sorted({p.name.split("-v1-")[0] + "-v1" for p in SHIPPED}) == SCENARIOS


@pytest.fixture(scope="module")
def robot_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("robot") / "robot.mcap"
    run("scitos-box-v1", "pairs", 12, seed=2, out_path=path, style="robot")
    return path


@pytest.fixture(scope="module")
def coverage_log(tmp_path_factory) -> Path:
    """A coverage run log (revtool/coverage/runlog.py): the simulator's room, a short run."""
    from revtool.coverage.benchmark import BenchmarkConfig, run_benchmark

    d = tmp_path_factory.mktemp("coverage")
    run_benchmark(BenchmarkConfig(governors=("no-safety",), runs=1, seed=1, max_actions=40), log_dir=d)
    return d / "no-safety-run0.mcap"


@pytest.fixture(scope="module", params=[p.name for p in SHIPPED] + ["robot-style", "coverage-run"])  # module: grouped by log
def log(request) -> Path:
    if request.param == "robot-style":
        return request.getfixturevalue("robot_log")
    if request.param == "coverage-run":
        return request.getfixturevalue("coverage_log")
    return ROOT / "datasets" / "logs" / request.param


@lru_cache(maxsize=1)
def _decoded(path: Path) -> list[tuple[str, int, object]]:
    """(topic, log time, message) of every message, decoded by mcap-ros2-support (cached: two tests read each log)."""
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(ch.topic, m.log_time, msg) for _, ch, m, msg in reader.iter_decoded_messages()]


def _frames(msg: object) -> set[str]:
    """The frames a message names: header, child frame, hazard detections' headers."""
    out = set()
    header = getattr(msg, "header", None)
    if header is not None:
        out.add(header.frame_id)
    if getattr(msg, "child_frame_id", ""):
        out.add(msg.child_frame_id)
    for sub in list(getattr(msg, "detections", [])) + list(getattr(msg, "transforms", [])):
        out |= _frames(sub)
    return out


@pytest.mark.slow
def test_every_frame_is_connected_to_map(log):
    edges: dict[str, str] = {}  # child -> parent
    used: set[str] = set()
    for topic, _, msg in _decoded(log):
        used |= _frames(msg)
        if topic in ("/tf", "/tf_static"):
            for tr in msg.transforms:
                assert edges.setdefault(tr.child_frame_id, tr.header.frame_id) == tr.header.frame_id  # one parent
    assert {"map", "odom", "base_link"} <= used and "" not in used

    def root(frame: str) -> str:
        seen = []
        while frame in edges and frame not in seen:
            seen.append(frame)
            frame = edges[frame]
        return frame

    assert {f: root(f) for f in used} == {f: "map" for f in used}


@pytest.mark.slow
def test_mcap_ros2_support_decodes_what_rosbags_reads(log):
    mine = _decoded(log)
    theirs = []
    with AnyReader([log]) as r:
        for conn, t, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            theirs.append((conn.topic, t, _frames(msg), getattr(getattr(msg, "header", None), "stamp", None)))
    assert len(mine) == len(theirs) > 100
    for (topic, t, msg), (topic2, t2, frames2, stamp2) in zip(mine, theirs, strict=True):
        assert (topic, t, _frames(msg)) == (topic2, t2, frames2)
        if stamp2 is not None:
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (stamp2.sec, stamp2.nanosec)
    scans = [m for topic, _, m in mine if topic == "/scan"]
    assert scans and all(len(s.ranges) == len(scans[0].ranges) > 0 for s in scans)


@pytest.mark.slow
def test_rosbag2_channel_metadata_and_record(log):
    store = typestore()
    with log.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert summary is not None and summary.statistics is not None
    stats = summary.statistics
    by_topic = {}
    for cid, ch in summary.channels.items():
        typename = summary.schemas[ch.schema_id].name
        profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert ch.metadata["topic_type_hash"] == store.hash_rihs01(typename)
        assert len(profiles) == 1 and profiles[0]["reliability"] == 1  # reliable
        assert profiles[0]["durability"] == (1 if ch.topic in ("/tf_static", "/revtool/run") else 2)  # latched: transient local
        assert set(profiles[0]) == {"history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                                    "liveliness_lease_duration", "avoid_ros_namespace_conventions"}  # fmt: skip
        by_topic[ch.topic] = (typename, ch.metadata["topic_type_hash"], stats.channel_message_counts[cid])
    assert records["rosbag2"]["ROS_DISTRO"] == "humble"
    meta = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
    assert meta["version"] == 8 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "humble"
    assert meta["message_count"] == stats.message_count
    assert meta["starting_time"]["nanoseconds_since_epoch"] == stats.message_start_time
    assert meta["duration"]["nanoseconds"] == stats.message_end_time - stats.message_start_time
    listed = {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["topic_metadata"]["type_description_hash"],
                                            t["message_count"]) for t in meta["topics_with_message_count"]}  # fmt: skip
    assert listed == by_topic
    assert all(yaml.safe_load(t["topic_metadata"]["offered_qos_profiles"])[0]["history"] == 3
               for t in meta["topics_with_message_count"])  # fmt: skip
