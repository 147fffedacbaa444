"""sim_logger's fast encoders and fast MCAP message path give rosbags' / mcap's bytes exactly.

Each encoder is checked against rosbags' ``serialize_cdr`` over random field values
(hypothesis); whole logs against a reference written the slow way (rosbags message objects
through ``mcap.writer.Writer.add_message``) and against the reference logs in datasets/logs.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.records import Channel, Message, MessageIndex
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from sim_logger import bagmeta, cdr, run
from sim_logger.mcap_log import (
    ACTION_STEP,
    LIBRARY,
    PROFILE,
    TIME_OFFSET_NS,
    RunLogWriter,
    StaticTransform,
    msgdef,
    typestore,
)

ROOT = Path(__file__).resolve().parents[1]
STORE = typestore()
T = STORE.types
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
anyfloat = st.floats(width=64)
frames = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)
secs = st.integers(0, 2**31 - 1)
nsecs = st.integers(0, 999_999_999)


def ser(msg: object, typename: str) -> bytes:
    return bytes(STORE.serialize_cdr(msg, typename, little_endian=True))


def header(sec: int, nsec: int, frame: str) -> object:
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame)


def twist_msg(v: float, w: float) -> object:
    V = T["geometry_msgs/msg/Vector3"]
    return T["geometry_msgs/msg/Twist"](linear=V(x=v, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=w))


def quat(qz: float, qw: float) -> object:
    return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=qz, w=qw)


@settings(max_examples=60, deadline=None)
@given(frames, frames, secs, nsecs, st.lists(anyfloat, min_size=6, max_size=6))
def test_odometry(frame, child, sec, nsec, v):
    x, y, qz, qw, lin, ang = v
    zeros = np.zeros(36)
    msg = T["nav_msgs/msg/Odometry"](
        header=header(sec, nsec, frame), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=quat(qz, qw)),
            covariance=zeros),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist_msg(lin, ang), covariance=zeros),
    )  # fmt: skip
    assert cdr.odometry(frame, child)(sec, nsec, x, y, qz, qw, lin, ang) == ser(msg, "nav_msgs/msg/Odometry")


@settings(max_examples=60, deadline=None)
@given(frames, frames, secs, nsecs, st.lists(anyfloat, min_size=4, max_size=4))
def test_tf_message(frame, child, sec, nsec, v):
    x, y, qz, qw = v
    tr = T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0), rotation=quat(qz, qw))
    stamped = T["geometry_msgs/msg/TransformStamped"](header=header(sec, nsec, frame), child_frame_id=child, transform=tr)
    msg = T["tf2_msgs/msg/TFMessage"](transforms=[stamped])
    assert cdr.tf_message(frame, child)(sec, nsec, x, y, qz, qw) == ser(msg, "tf2_msgs/msg/TFMessage")


@settings(max_examples=40, deadline=None)
@given(anyfloat, anyfloat)
def test_twist(v, w):
    assert cdr.twist(v, w) == ser(twist_msg(v, w), "geometry_msgs/msg/Twist")


@settings(max_examples=40, deadline=None)
@given(frames, secs, nsecs, anyfloat, anyfloat)
def test_point_stamped(frame, sec, nsec, x, y):
    msg = T["geometry_msgs/msg/PointStamped"](header=header(sec, nsec, frame), point=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0))
    assert cdr.point_stamped(frame)(sec, nsec, x, y) == ser(msg, "geometry_msgs/msg/PointStamped")


@settings(max_examples=80, deadline=None)
@given(frames, frames, secs, nsecs, secs, nsecs, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.integers(-(2**31), 2**31 - 1), st.lists(anyfloat, min_size=8, max_size=8), st.booleans(), st.booleans())
def test_action_step(frame, label, sec, nsec, sec0, nsec0, episode, step, action_id, v, collision, stalled):
    msg = T[ACTION_STEP](
        header=header(sec, nsec, frame), start=T["builtin_interfaces/msg/Time"](sec=sec0, nanosec=nsec0),
        episode=episode, step=step, action=label, action_id=action_id,
        action_vec=np.array(v[0:2]), achieved_delta=np.array(v[2:4]), odom_delta=np.array(v[4:6]),
        collision=collision, stalled=stalled, completed=v[6], reward=v[7],
    )  # fmt: skip
    enc = cdr.ActionStepEncoder(frame)
    for _ in range(2):  # the second call takes the label's cached template
        got = enc.encode((sec, nsec), (sec0, nsec0), episode, step, label, action_id, tuple(v[:6]), collision, stalled, v[6], v[7])
        assert got == ser(msg, ACTION_STEP)


@settings(max_examples=40, deadline=None)
@given(frames, secs, nsecs, st.lists(st.floats(width=32), min_size=0, max_size=30), st.lists(st.floats(width=32), min_size=5, max_size=5))
def test_laser_scan(frame, sec, nsec, ranges, geom):
    rng = np.array(ranges, np.float32)
    amin, amax, inc, rmin, rmax = geom
    msg = T["sensor_msgs/msg/LaserScan"](header=header(sec, nsec, frame), angle_min=amin, angle_max=amax, angle_increment=inc,
                                         time_increment=0.0, scan_time=0.0, range_min=rmin, range_max=rmax, ranges=rng,
                                         intensities=np.zeros(0, np.float32))  # fmt: skip
    assert cdr.LaserScanEncoder(frame).encode(sec, nsec, rng, amin, amax, inc, rmin, rmax) == ser(msg, "sensor_msgs/msg/LaserScan")


# -- whole files ----------------------------------------------------------------------------


STATIC = (StaticTransform("map", "odom", 0.5, -0.25, 0.3), StaticTransform("base_link", "laser", 0.12, 0.0, 0.0))


class ReferenceWriter:
    """The writer as it was: rosbags message objects serialized one by one and handed to
    ``mcap.writer.Writer.add_message`` (the reference the fast path must reproduce)."""

    def __init__(self, stream: io.BytesIO, run_info: dict, chunk_size: int, compression: str,
                 static: tuple[StaticTransform, ...] = STATIC) -> None:
        info = {"format": "revtool-run", "version": 1, **run_info}
        self.run_json = json.dumps(info, allow_nan=False, separators=(",", ":"))
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self.w = Writer(stream, chunk_size=chunk_size, compression=comp)
        self.w.start(profile=PROFILE, library=LIBRARY)
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.seq: dict[str, int] = {}
        self.types: dict[str, str] = {}
        self.times: list[int] = []
        self.put("/revtool/run", "std_msgs/msg/String", 0, T["std_msgs/msg/String"](data=self.run_json))
        tfs = [T["geometry_msgs/msg/TransformStamped"](
            header=header(*self.stamp(0), tr.parent), child_frame_id=tr.child,
            transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=tr.x, y=tr.y, z=0.0),
                                                       rotation=quat(math.sin(tr.yaw / 2), math.cos(tr.yaw / 2))))
            for tr in static]  # fmt: skip
        self.put("/tf_static", "tf2_msgs/msg/TFMessage", 0, T["tf2_msgs/msg/TFMessage"](transforms=tfs))

    def put(self, topic: str, typename: str, t_ns: int, msg: object) -> None:
        if topic not in self.channels:
            if typename not in self.schemas:
                self.schemas[typename] = self.w.register_schema(typename, "ros2msg", msgdef(typename).encode())
            meta = bagmeta.channel_metadata(topic, STORE.hash_rihs01(typename))
            self.channels[topic] = self.w.register_channel(topic, "cdr", self.schemas[typename], metadata=meta)
            self.types[topic] = typename
        t = t_ns + TIME_OFFSET_NS
        self.times.append(t)
        seq = self.seq.get(topic, 0)
        self.seq[topic] = seq + 1
        data = msg if isinstance(msg, bytes) else ser(msg, typename)
        self.w.add_message(self.channels[topic], log_time=t, data=data, publish_time=t, sequence=seq)

    @staticmethod
    def stamp(t_ns: int) -> tuple[int, int]:
        return divmod(t_ns + TIME_OFFSET_NS, 1_000_000_000)

    def close(self) -> None:
        self.w._Writer__finalize_chunk()  # the metadata records after the last chunk
        self.w.add_metadata("revtool", {"run_info": self.run_json})
        topics = [bagmeta.TopicInfo(k, self.types[k], STORE.hash_rihs01(self.types[k]), self.seq[k]) for k in self.channels]
        self.w.add_metadata("rosbag2", bagmeta.rosbag2_record(topics, start_ns=min(self.times), end_ns=max(self.times),
                                                              message_count=len(self.times)))
        self.w.finish()


def _calls(rng: np.random.Generator, n: int) -> list[tuple]:
    """A random sequence of writer calls over every topic (times not always increasing)."""
    out = []
    t = 0
    for i in range(n):
        t += int(rng.integers(0, 3)) * 1_000_000 + int(rng.integers(0, 999))
        kind = rng.choice(["scan", "odom", "gt", "tf", "cmd", "obj", "action", "boundary", "cmds"])
        vals = rng.normal(size=6).tolist()
        if kind == "scan":
            out.append(("scan", t, rng.uniform(0, 5, int(rng.integers(1, 6))).astype(np.float32)))
        elif kind == "cmds":  # the same messages as cmd, cmd, ...
            out.append(("cmds", [(t + j, float(rng.normal()), float(rng.normal())) for j in range(int(rng.integers(0, 5)))]))
        elif kind == "boundary":  # the same messages as scan, odom, gt, tf (and obj) in a row
            out.append(("boundary", t, rng.uniform(0, 5, int(rng.integers(3, 5))), vals, bool(rng.random() < 0.5)))
        elif kind == "action":
            out.append(("action", max(t - 5, 0), t, i, str(rng.choice(["F", "B", "Lx", "", "long"])), int(rng.integers(-1, 4)),
                        vals, bool(rng.random() < 0.3), bool(rng.random() < 0.3)))
        else:
            out.append((kind, t, vals))
    return out


def _write_fast(calls: list[tuple], info: dict, chunk_size: int, compression: str) -> bytes:
    buf = io.BytesIO()
    with RunLogWriter(buf, info, chunk_size=chunk_size, compression=compression, scan_frame="laser", static_transforms=STATIC) as log:
        for c in calls:
            kind = c[0]
            if kind == "scan":
                log.scan(c[1], c[2], -1.0, 0.25, 0.05, 5.0)
            elif kind == "cmds":
                log.cmd_vels(c[1])
            elif kind == "boundary":
                _, t, ranges, v, obj = c
                log.boundary(t, ranges, -1.0, 0.25, 0.05, 5.0, tuple(v[0:3]), tuple(v[3:6]), tuple(v[1:3]) if obj else None)
            elif kind in ("odom", "gt"):
                log.odom(c[1], c[2][0], c[2][1], c[2][2], topic="/odom" if kind == "odom" else "/ground_truth", v=c[2][3], w=c[2][4])
            elif kind == "tf":
                log.tf(c[1], *c[2][:3])
            elif kind == "cmd":
                log.cmd_vel(c[1], c[2][0], c[2][1])
            elif kind == "obj":
                log.object(c[1], c[2][0], c[2][1])
            else:
                _, start, end, i, label, aid, v, coll, stall = c
                log.action(start, end, episode=i % 3, step=i, action=label, action_id=aid, action_vec=v[0:2],
                           achieved_delta=np.array(v[2:4]), odom_delta=tuple(v[4:6]), collision=coll, stalled=stall,
                           completed=v[0], reward=v[1])  # fmt: skip
    return buf.getvalue()


def _expand(calls: list[tuple]) -> list[tuple]:
    """A boundary call as the single calls it stands for."""
    out = []
    for c in calls:
        if c[0] == "cmds":
            out += [("cmd", t, [v, w]) for t, v, w in c[1]]
            continue
        if c[0] != "boundary":
            out.append(c)
            continue
        _, t, ranges, v, obj = c
        out += [("scan", t, ranges.astype(np.float32)), ("odom", t, [*v[0:3], 0.0, 0.0]), ("gt", t, [*v[3:6], 0.0, 0.0]),
                ("tf", t, v[0:3])]  # fmt: skip
        if obj:
            out.append(("obj", t, obj if isinstance(obj, tuple) else v[1:3]))
    return out


def _write_reference(calls: list[tuple], info: dict, chunk_size: int, compression: str, scan_frame: str = "laser",
                     static: tuple[StaticTransform, ...] = STATIC, geometry: tuple[float, ...] = (-1.0, 0.25, 0.05, 5.0)) -> bytes:
    """The log of ``calls`` written the slow way (scans of ``geometry``: angle_min, angle_increment, range_min, range_max)."""
    calls = _expand(calls)
    buf = io.BytesIO()
    ref = ReferenceWriter(buf, info, chunk_size, compression, static)
    a0, inc, rmin, rmax = geometry
    P = T["geometry_msgs/msg/Point"]
    zeros = np.zeros(36)
    for c in calls:
        kind = c[0]
        if kind == "scan":
            rng = c[2]
            sec, nsec = ref.stamp(c[1])
            msg = T["sensor_msgs/msg/LaserScan"](header=header(sec, nsec, scan_frame), angle_min=a0,
                                                 angle_max=a0 + inc * max(len(rng) - 1, 0), angle_increment=inc,
                                                 time_increment=0.0, scan_time=0.0, range_min=rmin, range_max=rmax, ranges=rng,
                                                 intensities=np.zeros(0, np.float32))  # fmt: skip
            ref.put("/scan", "sensor_msgs/msg/LaserScan", c[1], msg)
        elif kind in ("odom", "gt", "tf"):
            x, y, yaw, v, w = [*c[2], 0.0, 0.0][:5]
            sec, nsec = ref.stamp(c[1])
            q = quat(math.sin(yaw / 2), math.cos(yaw / 2))
            if kind == "tf":
                tr = T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0), rotation=q)
                st_ = T["geometry_msgs/msg/TransformStamped"](header=header(sec, nsec, "odom"), child_frame_id="base_link", transform=tr)
                ref.put("/tf", "tf2_msgs/msg/TFMessage", c[1], T["tf2_msgs/msg/TFMessage"](transforms=[st_]))
                continue
            msg = T["nav_msgs/msg/Odometry"](
                header=header(sec, nsec, "odom" if kind == "odom" else "map"), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](position=P(x=x, y=y, z=0.0), orientation=q),
                                                               covariance=zeros),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist_msg(v, w), covariance=zeros))  # fmt: skip
            ref.put("/odom" if kind == "odom" else "/ground_truth", "nav_msgs/msg/Odometry", c[1], msg)
        elif kind == "cmd":
            ref.put("/cmd_vel", "geometry_msgs/msg/Twist", c[1], twist_msg(c[2][0], c[2][1]))
        elif kind == "obj":
            sec, nsec = ref.stamp(c[1])
            msg = T["geometry_msgs/msg/PointStamped"](header=header(sec, nsec, "map"), point=P(x=c[2][0], y=c[2][1], z=0.0))
            ref.put("/revtool/object", "geometry_msgs/msg/PointStamped", c[1], msg)
        else:
            _, start, end, i, label, aid, v, coll, stall, *run_fields = c  # (a run's calls add episode, action_vec)
            episode, vec = run_fields if run_fields else (i % 3, v[0:2])
            sec, nsec = ref.stamp(end)
            s0, n0 = ref.stamp(start)
            msg = T[ACTION_STEP](header=header(sec, nsec, "base_link"), start=T["builtin_interfaces/msg/Time"](sec=s0, nanosec=n0),
                                 episode=episode, step=i, action=label, action_id=aid, action_vec=np.array(vec),
                                 achieved_delta=np.array(v[2:4]), odom_delta=np.array(v[4:6]), collision=coll, stalled=stall,
                                 completed=v[0], reward=v[1])  # fmt: skip
            ref.put("/revtool/action", ACTION_STEP, end, msg)
    ref.close()
    return buf.getvalue()


@pytest.mark.parametrize(("seed", "chunk_size", "compression"), [(0, 1 << 20, "zstd"), (1, 3000, "zstd"), (2, 700, "lz4"), (3, 1500, "none")])
def test_whole_log_same_bytes_as_mcap_writer(seed, chunk_size, compression):
    calls = _calls(np.random.default_rng(seed), 400)
    info = {"scenario": "cdr-v1", "seed": seed}
    assert _write_fast(calls, info, chunk_size, compression) == _write_reference(calls, info, chunk_size, compression)


class _Recording(RunLogWriter):
    """run()'s writer with a small ``chunk_size``, recording the calls run() makes (in the form of :func:`_calls`)."""

    chunk_size = 0
    calls: ClassVar[list[tuple]] = []
    setup: ClassVar[dict] = {}

    def __init__(self, path, info, **kwargs):
        type(self).setup = {"info": info, **kwargs}
        super().__init__(path, info, chunk_size=self.chunk_size, **kwargs)

    def cmd_vels(self, commands):
        self.calls.append(("cmds", list(commands)))
        super().cmd_vels(commands)

    def action(self, start, end, episode, step, label, aid, vec, achieved, odom, coll, stall, completed, reward):
        self.calls.append(("action", start, end, step, label, aid, [completed, reward, *achieved, *odom], coll, stall, episode, vec))
        super().action(start, end, episode, step, label, aid, vec, achieved, odom, coll, stall, completed, reward)

    def boundary(self, t, ranges, a0, inc, rmin, rmax, odom_pose, truth_pose, object_xy=None):
        self.setup["geometry"] = (a0, inc, rmin, rmax)
        self.calls.append(("boundary", t, np.array(ranges), [*odom_pose, *truth_pose], object_xy))
        super().boundary(t, ranges, a0, inc, rmin, rmax, odom_pose, truth_pose, object_xy)


@pytest.mark.parametrize(("scenario", "pattern", "steps", "chunk_size"), [
    ("khepera-triangle-v1", "pairs", 60, 2500), ("coverage-room-v1", "random", 12, 1800),
])  # fmt: skip
def test_run_log_with_small_chunks_same_bytes_as_mcap_writer(tmp_path, monkeypatch, scenario, pattern, steps, chunk_size):
    """A simulated run's log with chunks ending inside nearly every step boundary (and /cmd_vel
    group) is the log those messages make one by one through ``Writer.add_message``."""
    monkeypatch.setattr(_Recording, "chunk_size", chunk_size)
    monkeypatch.setattr(_Recording, "calls", [])
    monkeypatch.setattr(sys.modules["sim_logger.run"], "RunLogWriter", _Recording)
    run(scenario, pattern, steps, 3, tmp_path / "x.mcap")
    setup, calls = _Recording.setup, _Recording.calls
    assert len(calls) == 3 * steps + 1 and (scenario != "coverage-room-v1" or calls[0][4] is not None)
    ref = _write_reference(calls, setup["info"], chunk_size, "zstd", setup["scan_frame"], tuple(setup["static_transforms"]),
                           setup["geometry"])  # fmt: skip
    data = (tmp_path / "x.mcap").read_bytes()
    assert data == ref
    # chunks ended inside step boundaries (after a /scan, /odom or /ground_truth message) many times
    topics, last, inside = {}, None, 0
    with (tmp_path / "x.mcap").open("rb") as fh:
        for rec in StreamReader(fh).records:
            if isinstance(rec, Channel):
                topics[rec.id] = rec.topic
            elif isinstance(rec, Message):
                last = topics[rec.channel_id]
            elif isinstance(rec, MessageIndex) and last is not None:
                inside += last in ("/scan", "/odom", "/ground_truth")
                last = None
    assert inside >= steps // 4


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "pattern", "steps"), [
    ("khepera-triangle-v1", "pairs", 1500), ("scitos-box-v1", "pairs", 1500),
    ("scitos-room-v1", "continuous", 300), ("coverage-room-v1", "random", 300),
])  # fmt: skip
def test_reference_logs_regenerate_bit_for_bit(tmp_path, scenario, pattern, steps):
    ref = ROOT / "datasets" / "logs" / f"{scenario}-{pattern}-s1.mcap"
    summary = run(scenario, pattern, steps, 1, tmp_path / "x.mcap")
    assert summary.sha256 == hashlib.sha256(ref.read_bytes()).hexdigest()
