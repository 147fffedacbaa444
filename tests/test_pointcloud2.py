"""sensor_msgs/PointCloud2 as a state source (revtool/logs/kinds/pointcloud2.py, docs/logs.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

import sim_logger
from revtool.logs import kinds, read_steps
from revtool.logs.kinds.pointcloud2 import project
from revtool.logs.topicmap import TopicMap
from sim_logger import cdr
from sim_logger.mcap_log import T_POINTCLOUD2

SCENARIO, STEPS, SEED = "khepera-triangle-v1", 120, 4


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("pc2")
    scan, cloud = d / "scan.mcap", d / "pc.mcap"
    sim_logger.run(SCENARIO, "pairs", STEPS, SEED, scan)
    sim_logger.run(SCENARIO, "pairs", STEPS, SEED, cloud, state_type="pointcloud2")
    return scan, cloud


def _same_table(a, b):
    assert len(a) == len(b) > 0 and a.channels == b.channels and a.scale == b.scale
    for f in ("state_before", "state_after"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=2e-7, atol=0, err_msg=f)  # float32 rounding
    for f in ("action_id", "action_vec", "episode", "collision", "t", "reward"):
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)
    assert a.action_set == b.action_set
    skip = {"run_info", "scan_topic", "per_file"}
    ma = {k: v for k, v in a.meta.items() if k not in skip and not isinstance(v, np.ndarray)}
    mb = {k: v for k, v in b.meta.items() if k not in skip and not isinstance(v, np.ndarray)}
    assert ma == mb


def test_pointcloud2_log_reads_as_the_laserscan_log(logs):
    scan, cloud = logs
    a, b = read_steps(scan), read_steps(cloud)
    assert a.meta["scan_topic"] == "/scan" and b.meta["scan_topic"] == "/points"
    _same_table(a, b)
    assert b.meta["run_info"]["state"]["type"] == T_POINTCLOUD2


def test_pointcloud2_log_segmented_as_the_laserscan_log(logs):
    scan, cloud = logs
    a, b = read_steps(scan, TopicMap(odom_topic="/odom")), read_steps(cloud, TopicMap(odom_topic="/odom"))
    _same_table(a, b)


def test_the_written_cloud_decodes_with_rosbags_and_mcap_ros2(logs):
    _, cloud = logs
    with AnyReader([cloud]) as r:
        conns = [c for c in r.connections if c.topic == "/points"]
        assert [c.msgtype for c in conns] == [T_POINTCLOUD2] and not [c for c in r.connections if c.topic == "/scan"]
        theirs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns)]
    with cloud.open("rb") as f:
        mine = [m for _, ch, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
                if ch.topic == "/points"]
    assert len(mine) == len(theirs) == STEPS + 1
    for a, b in zip(mine, theirs, strict=True):
        assert (a.height, a.width, a.point_step, a.is_dense) == (b.height, b.width, b.point_step, b.is_dense) == (1, b.width, 12, True)
        assert [f.name for f in a.fields] == [f.name for f in b.fields] == ["x", "y", "z"]
        assert bytes(a.data) == np.asarray(b.data, np.uint8).tobytes()
        pts = np.frombuffer(bytes(a.data), "<f4").reshape(-1, 3)
        assert (np.abs(pts[:, 2]) > 0.1).sum() == 3  # the decoys outside the band


def test_fast_decoder_agrees_with_rosbags_objects(logs):
    _, cloud = logs
    kind = kinds.get("pointcloud2")
    assert kinds.of_type(T_POINTCLOUD2) is kind and kinds.of_type("sensor_msgs/PointCloud2") is kind
    with AnyReader([cloud]) as r:
        conns = [c for c in r.connections if c.topic == "/points"]
        raws = [raw for _, _, raw in r.messages(connections=conns)]
        objs = [r.deserialize(raw, T_POINTCLOUD2) for raw in raws]
    fast, slow = kind.fast(raws, False), kind.objects(objs)
    np.testing.assert_array_equal(fast["stamp"], slow["stamp"])
    for a, b in zip(fast["cloud"], slow["cloud"], strict=True):
        np.testing.assert_array_equal(a, b)


def _cloud_msg(store, xyz, *, ros1=False, big=False, extra_field=False):
    T = store.types
    pre = "sensor_msgs/msg/"
    dt = np.dtype([("x", ">f8" if big else "<f8"), ("y", ">f8" if big else "<f8"), ("i", "<f4"), ("z", ">f8" if big else "<f8")])
    arr = np.zeros(len(xyz), dt)
    arr["x"], arr["y"], arr["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    names = [("x", 0), ("y", 8), ("intensity", 16), ("z", 20)]
    fields = [T[pre + "PointField"](name=n, offset=o, datatype=7 if n == "intensity" else 8, count=1) for n, o in names]
    stamp = T["builtin_interfaces/msg/Time"](sec=3, nanosec=9)
    hdr = T["std_msgs/msg/Header"](**({"seq": 1} if ros1 else {}), stamp=stamp, frame_id="velodyne")
    return T[pre + "PointCloud2"](header=hdr, height=1, width=len(xyz), fields=fields, is_bigendian=big, point_step=28,
                                  row_step=28 * len(xyz), data=np.frombuffer(arr.tobytes(), np.uint8), is_dense=True)


@pytest.mark.parametrize("ros1", [False, True])
@pytest.mark.parametrize("big", [False, True])
def test_other_layouts_float64_big_endian_ros1(ros1, big):
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    xyz = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.05], [0.0, 0.5, 0.9], [-3.0, 0.0, -0.05]])
    msg = _cloud_msg(store, xyz, ros1=ros1, big=big)
    ty = "sensor_msgs/msg/PointCloud2"
    raw = bytes(store.serialize_ros1(msg, ty) if ros1 else store.serialize_cdr(msg, ty))
    kind = kinds.get("pointcloud2")
    fast = kind.fast([raw], ros1)
    slow = kind.objects([store.deserialize_ros1(raw, ty) if ros1 else store.deserialize_cdr(raw, ty)])
    np.testing.assert_array_equal(fast["cloud"][0], xyz)
    np.testing.assert_array_equal(slow["cloud"][0], xyz)
    assert fast["stamp"][0] == slow["stamp"][0] == 3_000_000_009
    rows = project(fast, {"angles_deg": [0, 90, 180, 270], "range_max": 5.0})
    # (0, 0.5) is above the band: bin 90 degrees keeps (0, 2); the bin at 270 has no point.
    np.testing.assert_array_equal(rows["ranges"][0], np.array([1.0, 2.0, 3.0, np.inf], np.float32))
    assert rows["range_max"][0] == 5.0


def test_projection_defaults_nearest_point_band_and_rep117():
    theta = np.radians([0.4, 0.2, 90.0, 179.9, -45.0])
    r = np.array([2.0, 1.5, 0.05, 4.0, 7.0])
    xyz = np.column_stack([r * np.cos(theta), r * np.sin(theta), [0.0, 0.0, 0.0, 0.0, 0.5]])
    clouds = np.empty(2, object)
    clouds[:] = [xyz, np.zeros((0, 3))]
    out = project({"stamp": np.zeros(2, np.int64), "cloud": clouds}, {"range_min": 0.1})
    ranges = out["ranges"][0]
    assert np.isposinf(out["ranges"][1]).all()  # an empty cloud: no return anywhere
    assert ranges.shape == (360,) and ranges.dtype == np.float32
    assert ranges[180] == np.float32(1.5)  # two points in the 0-degree bin: the nearer
    assert ranges[270] == -np.inf  # nearer than range_min: too close
    assert ranges[0] == np.float32(4.0)  # 179.9 degrees: nearest to the bin at -180 degrees (circularly)
    assert np.isposinf(ranges[135])  # -45 degrees: above the band, no return
    assert math.isclose(out["angle_min"][0], -math.pi) and out["range_max"][0] == 30.0


def test_cli_collect_learn_evaluate_pointcloud2(cli, tmp_path):
    log, model = tmp_path / "pc.mcap", tmp_path / "m.rmodel"
    code, _, err = cli("collect", "--scenario", SCENARIO, "--steps", "400", "--seed", "2", "--state-type", "pointcloud2",
                       "-o", str(log), "-q")
    assert code == 0, err
    code, out, err = cli("inspect", str(log), "--json")
    assert code == 0, err
    doc = json.loads(out)["logs"][0]
    assert doc["steps"]["scan_topic"] == "/points"
    code, _, err = cli("learn", str(log), "-o", str(model), "-q")
    assert code == 0, err
    code, out, err = cli("evaluate", str(log), "--model", str(model), "--json", "-q")
    assert code == 0, err
    code, out, err = cli("evaluate", str(log), "--scan-topic", "/points", "--json", "-q")  # the alias names a cloud too
    assert code == 0, err
    code, _, err = cli("learn", str(log), "--state-topic", "/points", "-o", str(model), "--force", "-q")
    assert code == 0, err
    code, _, err = cli("learn", str(log), "--state-topic", "/odom", "-o", str(tmp_path / "x.rmodel"), "-q")
    assert code != 0 and "not a sensor_msgs/LaserScan or sensor_msgs/PointCloud2" in err


def test_cdr_encoder_is_rosbags_serializer():
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    xyz = np.array([[1.0, 2.0, 0.0], [0.5, -0.25, 3.0]], np.float32)
    msg = T[T_POINTCLOUD2](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=5, nanosec=7), frame_id="base_scan"),
        height=1, width=2, fields=[T["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1)
                                   for i, n in enumerate("xyz")],
        is_bigendian=False, point_step=12, row_step=24, data=np.frombuffer(xyz.tobytes(), np.uint8), is_dense=True)
    assert bytes(store.serialize_cdr(msg, T_POINTCLOUD2)) == cdr.point_cloud2(5, 7, "base_scan", xyz)


def test_pointcloud2_log_takes_the_mcap_fast_path(logs, monkeypatch):
    from revtool.logs import messages

    ref = read_steps(logs[1])

    def refuse(*a, **k):
        raise AssertionError("rosbags read the log")

    monkeypatch.setattr(messages, "_collect_rosbags", refuse)
    _same_table(ref, read_steps(logs[1]))


def test_collect_refuses_a_robot_style_cloud(cli, tmp_path):
    code, _, err = cli("collect", "--scenario", SCENARIO, "--steps", "5", "--style", "robot", "--state-type", "pointcloud2",
                       "-o", str(tmp_path / "r.mcap"))
    assert code == 2 and "is for --style revtool" in err and not (tmp_path / "r.mcap").exists()
