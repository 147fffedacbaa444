"""rosbags' message-definition and QoS parsers, memoized per text (revtool.logs.parse_cache)."""

from __future__ import annotations

import pytest
import rosbags.highlevel.anyreader as anyreader
import rosbags.rosbag2.storage_mcap as storage_mcap
from rosbags.rosbag2.metadata import parse_qos as original_parse_qos
from rosbags.rosbag2.storage_mcap import get_qos
from rosbags.typesys import TypesysError
from rosbags.typesys import get_types_from_msg as original_types_from_msg

import sim_logger
from revtool.core.errors import LogError
from revtool.logs import parse_cache, read_steps
from revtool.logs.reader import open_log

QOS = """- history: 3
  depth: 0
  reliability: 1
  durability: 2
  deadline:
    sec: 2147483647
    nsec: 4294967295
  lifespan:
    sec: 2147483647
    nsec: 4294967295
  liveliness: 1
  liveliness_lease_duration:
    sec: 2147483647
    nsec: 4294967295
  avoid_ros_namespace_conventions: false
"""


def test_installed_where_rosbags_looks():
    assert anyreader.get_types_from_msg is parse_cache.types_from_msg
    assert anyreader.get_types_from_idl is parse_cache.types_from_idl
    assert hasattr(storage_mcap.parse_qos, "cache_info")
    parse_cache.install()  # a second time changes nothing
    assert anyreader.get_types_from_msg is parse_cache.types_from_msg


def test_rosbags_own_puts_back_what_install_replaced():
    memoized_qos = storage_mcap.parse_qos
    with parse_cache.rosbags_own():
        assert anyreader.get_types_from_msg is original_types_from_msg
        assert storage_mcap.parse_qos is original_parse_qos
    assert anyreader.get_types_from_msg is parse_cache.types_from_msg and storage_mcap.parse_qos is memoized_qos


def test_second_log_parses_nothing_again(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    sim_logger.run("khepera-triangle-v1", "pairs", 30, 1, a)
    sim_logger.run("khepera-triangle-v1", "pairs", 30, 2, b)
    read_steps(a)
    before = parse_cache.cache_info()
    table = read_steps(b)
    after = parse_cache.cache_info()
    assert after["msg"].misses == before["msg"].misses and after["msg"].hits > before["msg"].hits
    assert after["qos:storage_mcap"].misses == before["qos:storage_mcap"].misses
    assert after["qos:storage_mcap"].hits > before["qos:storage_mcap"].hits
    assert len(table) == 30


def test_results_are_copies_keyed_by_the_whole_text():
    text = "float64 x\nfloat64 y\n"
    first = parse_cache.types_from_msg(text, "my_msgs/msg/P")
    first.clear()  # what one reader does to its dict does not reach the next
    assert parse_cache.types_from_msg(text, "my_msgs/msg/P") == original_types_from_msg(text, "my_msgs/msg/P")
    other = parse_cache.types_from_msg("float32 x\n", "my_msgs/msg/P")  # same name, another definition
    assert other == original_types_from_msg("float32 x\n", "my_msgs/msg/P") != first
    qos = storage_mcap.parse_qos(QOS)
    qos.clear()
    assert storage_mcap.parse_qos(QOS) == original_parse_qos(QOS) and len(original_parse_qos(QOS)) == 1


def test_a_text_that_fails_fails_every_time():
    from rosbags.rosbag2.errors import ReaderError

    for _ in range(2):
        with pytest.raises(ReaderError):
            storage_mcap.parse_qos("- history: [unclosed\n")
        with pytest.raises(TypesysError):
            parse_cache.types_from_msg("int32[ x\n", "my_msgs/msg/Bad")


@pytest.mark.parametrize("bag", ["ccny_laser_scan_matcher_demo_mcap", "aces3_utaustin_300s_db3",
                                 "ccny_laser_scan_matcher_demo_ros1.bag", "fuse_turtlebot3_gazebo.bag"])
def test_real_bags_parse_as_without_the_cache(real_data, bag):
    """Every connection of a real bag: the memoized parse equals rosbags' own, twice in a row."""
    with open_log(real_data / bag) as (reader, _fmt):
        connections = list(reader.connections)
    assert connections
    for c in connections:
        if c.msgdef.data and c.msgdef.format.name == "MSG":
            for _ in range(2):
                assert parse_cache.types_from_msg(c.msgdef.data, c.msgtype) == original_types_from_msg(c.msgdef.data, c.msgtype)
        qos = getattr(c.ext, "offered_qos_profiles", None)
        if qos is not None:
            assert isinstance(qos, list)


def test_mcap_channel_qos_parses_as_without_the_cache(real_data):
    from mcap.reader import make_reader

    path = real_data / "ccny_laser_scan_matcher_demo_mcap" / "ccny_laser_scan_matcher_demo_mcap.mcap"
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    metadata = [bytes(_encoded(ch.metadata)) for ch in summary.channels.values()]
    for blob in metadata:
        assert get_qos(blob) == get_qos(blob)  # memoized, the second time from the cache
    texts = [ch.metadata.get("offered_qos_profiles", "") for ch in summary.channels.values()]
    for text in texts:
        if text:
            assert storage_mcap.parse_qos(text) == original_parse_qos(text)


def _encoded(metadata: dict[str, str]) -> bytes:
    """An MCAP channel's metadata map as rosbags' ``get_qos`` reads it (length-prefixed strings)."""
    import struct

    out = b""
    for key, value in metadata.items():
        for s in (key, value):
            raw = s.encode()
            out += struct.pack("<I", len(raw)) + raw
    return out


def test_damaged_log_still_one_error(tmp_path):
    bad = tmp_path / "bad.mcap"
    good = tmp_path / "good.mcap"
    sim_logger.run("khepera-triangle-v1", "pairs", 10, 1, good)
    bad.write_bytes(good.read_bytes()[:200])
    for _ in range(2):
        with pytest.raises(LogError):
            read_steps(bad)
