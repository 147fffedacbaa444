"""The MCAP writer of a revtool run log (docs/design.md, 'Data contract'; docs/logs.md "Log schema written by sim_logger").

A run log is ROS 2-typed, CDR-encoded MCAP (profile ``ros2``, schema encoding
``ros2msg`` with every dependency embedded, message encoding ``cdr``), so Foxglove,
``ros2 bag`` and rosbags read it without revtool:

=====================  ==================================  =====================================
topic                  type                                when
=====================  ==================================  =====================================
``/revtool/run``       ``std_msgs/msg/String``             once, first message: JSON run info
``/tf_static``         ``tf2_msgs/msg/TFMessage``          once, at time 0: map -> odom, base_link -> scan frame
``/scan``              ``sensor_msgs/msg/LaserScan``       every step boundary, in the scan frame
``/revtool/action``    ``revtool_msgs/msg/ActionStep``     once per step, log time = step end
``/odom``              ``nav_msgs/msg/Odometry``           wheel odometry: odom -> base_link
``/ground_truth``      ``nav_msgs/msg/Odometry``           the simulator's pose: map -> base_link
``/cmd_vel``           ``geometry_msgs/msg/Twist``         each velocity command change
``/tf``                ``tf2_msgs/msg/TFMessage``          odom -> base_link at each boundary
``/revtool/object``    ``geometry_msgs/msg/PointStamped``  coverage room: movable object position (map)
=====================  ==================================  =====================================

Frames (REP 105): ``map`` is the world; ``odom`` is where the wheel odometry started (a
static ``map -> odom``, the start pose: the odometry drifts from the truth after stalls, as
a real robot's does); ``/tf`` moves ``base_link`` in ``odom``; the scan frame is fixed on
``base_link`` at the sensor's mount. Ground truth and the object are in ``map``, so every
frame a message names is connected to ``map`` through ``/tf`` and ``/tf_static``.

Beside the messages, what rosbag2's MCAP storage writes (:mod:`sim_logger.bagmeta`): each
channel's ``offered_qos_profiles`` and ``topic_type_hash``, and the ``rosbag2`` metadata
record, so ``ros2 bag info`` and ``ros2 bag play`` treat the file like one they recorded.

Times: every ``t_ns`` argument is the *simulation clock* in integer nanoseconds from 0;
the writer adds :data:`TIME_OFFSET_NS` (1 s, so no stamp is the ROS "zero = unset" time)
and uses the result as log time, publish time and header stamp. No wall-clock time, host
name or library version enters the file: the same calls give the same bytes.

The run info JSON is also stored as MCAP metadata record ``revtool`` (key ``run_info``).

This module must not import revtool.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.writer import CompressionType, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from sim_logger import bagmeta, cdr

TIME_OFFSET_NS = 1_000_000_000
PROFILE = "ros2"
LIBRARY = "revtool-sim_logger"  # fixed: no library versions in the bytes
ACTION_STEP_MSG = Path(__file__).resolve().parent / "msg" / "revtool_msgs" / "msg" / "ActionStep.msg"
ACTION_STEP = "revtool_msgs/msg/ActionStep"
# The bumper/hazard message of the iRobot Create 3 / TurtleBot 4 (robot-style logs), from
# irobot_create_msgs; shipped beside ActionStep.msg so its definition is embedded in the log.
HAZARD_MSG_DIR = Path(__file__).resolve().parent / "msg" / "irobot_create_msgs" / "msg"
HAZARD = "irobot_create_msgs/msg/HazardDetection"
HAZARD_VECTOR = "irobot_create_msgs/msg/HazardDetectionVector"
RUN_FORMAT = "revtool-run"
RUN_VERSION = 1

T_STRING = "std_msgs/msg/String"
T_SCAN = "sensor_msgs/msg/LaserScan"
T_ODOM = "nav_msgs/msg/Odometry"
T_TWIST = "geometry_msgs/msg/Twist"
T_TF = "tf2_msgs/msg/TFMessage"
T_POINT = "geometry_msgs/msg/PointStamped"
T_POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
# The state's message types a run can log (``sim_logger.run(state_type=...)``, ``collect --state-type``)
# and their topics; a PointCloud2 renders each scan as a ring of points (RunLogWriter.scan).
STATE_TYPES = {"laserscan": (T_SCAN, "/scan"), "pointcloud2": (T_POINTCLOUD2, "/points")}
CLOUD_Z_BAND = (-0.1, 0.1)  # the height band a reader keeps (run info state z_min, z_max)
CLOUD_DECOYS = 3  # points per cloud above and below the band, closer than any return
CLOUD_CONTACT = 1e-7  # m: a zero reading's point (a reader reads a point nearer than 1e-6 m as 0)

WORLD_FRAME = "map"  # REP 105's world-fixed frame (RViz's default fixed frame)
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
GROUND_TRUTH_TOPIC = "/ground_truth"

TOPICS: dict[str, str] = {
    "/revtool/run": T_STRING,
    "/scan": T_SCAN,
    "/revtool/action": ACTION_STEP,
    "/odom": T_ODOM,
    "/ground_truth": T_ODOM,
    "/cmd_vel": T_TWIST,
    "/tf": T_TF,
    "/tf_static": T_TF,
    "/revtool/object": T_POINT,
}


@dataclass(frozen=True)
class StaticTransform:
    """A fixed planar transform ``parent -> child`` (the child's pose in the parent frame)."""

    parent: str
    child: str
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


def robot_static_transforms(odom_origin: tuple[float, float, float], scan_frame: str,
                            scan_origin: tuple[float, float]) -> tuple[StaticTransform, ...]:
    """``map -> odom`` (the pose in the world where the odometry started) and ``base_link ->
    scan_frame`` (the sensor's mount on the body; the beams' angles are in the body's heading)."""
    return (StaticTransform(WORLD_FRAME, ODOM_FRAME, *odom_origin),
            StaticTransform(BASE_FRAME, scan_frame, float(scan_origin[0]), float(scan_origin[1]), 0.0))

@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """ROS 2 Humble types plus ``revtool_msgs/msg/ActionStep`` and the hazard messages (cached)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(ACTION_STEP_MSG.read_text(encoding="utf-8"), ACTION_STEP))
    for name in (HAZARD, HAZARD_VECTOR):
        msg = HAZARD_MSG_DIR / f"{name.rsplit('/', 1)[1]}.msg"
        store.register(get_types_from_msg(msg.read_text(encoding="utf-8"), name))
    return store


def msgdef(typename: str) -> str:
    """The ``ros2msg`` definition of ``typename`` with its dependencies, as embedded."""
    return typestore().generate_msgdef(typename, ros_version=2)[0]


def encode_laser_scan(
    t_ns_abs: int,
    frame_id: str,
    ranges: np.ndarray,
    angle_min: float,
    angle_max: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
) -> bytes:
    """CDR (little endian) bytes of a LaserScan without intensities (time_increment and
    scan_time 0), built without objects.

    ``t_ns_abs`` is the absolute stamp (already offset). Byte-identical to rosbags'
    ``serialize_cdr`` (checked in tests/test_mcap_log.py and tests/test_cdr.py).
    """
    sec, nsec = divmod(int(t_ns_abs), 1_000_000_000)
    rng = np.ascontiguousarray(ranges, dtype="<f4").reshape(-1)
    return cdr.LaserScanEncoder(frame_id).encode(sec, nsec, rng, angle_min, angle_max, angle_increment, range_min, range_max)


# An MCAP Message record: opcode 0x05, record length, channel id, sequence, log time, publish time.
RECORD = "BQHIQQ"
_F4 = np.dtype("<f4")
RECORD_HEADER = 31
_MESSAGE = struct.Struct("<" + RECORD)
_HEAD_FIELDS = np.r_[9:11, 15:23]  # a message record's channel id and log time


class _Record:
    """The Struct of whole Message records of one layout (or of several, back to back): the
    record headers and the CDR payloads packed in one ``pack_into`` call. ``ident`` numbers
    the layout in its :class:`_ChunkBuffer` (which finds the messages' offsets from it)."""

    def __init__(self, ident: int, *payload_formats: str) -> None:
        sizes = [RECORD_HEADER + struct.calcsize("<" + f) for f in payload_formats]
        self.ident = ident
        self.pack_into = struct.Struct("<" + "".join(RECORD + f for f in payload_formats)).pack_into
        self.lengths = [size - 9 for size in sizes]  # the record length field: after opcode and length
        self.starts = [sum(sizes[:k]) for k in range(len(sizes))]  # offsets of the records in the pack
        self.size = sum(sizes)
        self.n_messages = len(sizes)
        self.before_last = self.size - sizes[-1]


class _MessageIndex:
    """One channel's message index in a chunk: (log time, offset) pairs, little endian."""

    def __init__(self, channel_id: int, entries: bytes) -> None:
        self.channel_id = channel_id
        self.entries = entries

    def write(self, stream: RecordBuilder) -> None:
        """The bytes of ``mcap.records.MessageIndex.write``, the entries in one piece."""
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.entries))
        stream.write(self.entries)
        stream.finish_record()  # type: ignore[no-untyped-call]  # mcap ships no annotations here


class _ChunkBuffer:
    """The chunk builder of ``mcap.writer.Writer`` (``mcap._chunk_builder.ChunkBuilder``) for
    :class:`RunLogWriter`: whole message records (several at once where a step boundary
    writes them together) are packed straight into one preallocated buffer, reused chunk after
    chunk (no bytes object per record, no join), each with the id of its layout
    (:class:`_Record`; 0: a schema or channel record, 1: a message record written whole).
    When the chunk ends, the message offsets follow from the records' sizes (cumulative sum)
    and their layouts' message offsets; the channel ids and log times are read back from the
    records: for the message indexes, the chunk's time range and the writer's statistics
    (which ``Writer.add_message``, not used, would keep message by message). Same bytes as
    mcap's writer (tests/test_cdr.py)."""

    def __init__(self, statistics: Any, chunk_size: int) -> None:
        # grown when needed: a chunk ends after the record that passes chunk_size
        self.data = bytearray(min(chunk_size, 1 << 20) + (64 << 10))
        self.layouts: list[int] = []  # the layout id of each record
        self.sizes: list[int] = []  # the size of each record of layout 0 or 1
        self.count = 0
        self.num_messages = 0
        self.statistics = statistics
        self._records: list[_Record] = []  # by layout id - 2
        self._tables: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._offsets = np.zeros(0, np.uint64)
        self._channels = np.zeros(0, np.uint16)
        self._times = np.zeros(0, np.uint64)

    def record(self, *payload_formats: str) -> _Record:
        """A new layout of whole message records (see :class:`_Record`)."""
        rec = _Record(len(self._records) + 2, *payload_formats)
        self._records.append(rec)
        self._tables = None
        return rec

    def _room(self, end: int) -> None:
        """Make the buffer at least ``end`` bytes (a new one: the old may still be exported)."""
        if end > len(self.data):
            grown = bytearray(max(end, 2 * len(self.data)))
            grown[: self.count] = self.data[: self.count]
            self.data = grown

    def add(self, rec: _Record, args: Sequence[Any]) -> None:
        """Pack the records ``rec`` from ``args`` at the end of the chunk."""
        c = self.count
        end = c + rec.size
        if end > len(self.data):
            self._room(end)
        rec.pack_into(self.data, c, *args)
        self.count = end
        self.layouts.append(rec.ident)
        self.num_messages += rec.n_messages

    def add_bytes(self, data: bytes, message: bool) -> None:
        """A whole record of any size: a message (``message``), a schema or a channel."""
        c = self.count
        end = c + len(data)
        self._room(end)
        self.data[c:end] = data
        self.count = end
        self.layouts.append(int(message))
        self.sizes.append(len(data))
        self.num_messages += message

    def _record(self, rb: RecordBuilder) -> None:
        self.add_bytes(rb.end(), False)  # type: ignore[no-untyped-call]  # mcap ships no annotations here

    def add_schema(self, schema: Any) -> None:
        rb = RecordBuilder()
        schema.write(rb)
        self._record(rb)

    def add_channel(self, channel: Any) -> None:
        rb = RecordBuilder()
        channel.write(rb)
        self._record(rb)

    def _layout_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(record size, messages per record, offsets of its messages in the record), by layout id."""
        if self._tables is None:
            recs = self._records
            starts = np.zeros((len(recs) + 2, max([1] + [r.n_messages for r in recs])), np.int64)
            for r in recs:
                starts[r.ident, : r.n_messages] = r.starts
            self._tables = (np.array([0, 0] + [r.size for r in recs], np.int64),
                            np.array([0, 1] + [r.n_messages for r in recs], np.int64), starts)  # fmt: skip
        return self._tables

    def end(self) -> memoryview:
        """The chunk's bytes: a view of the buffer, valid until the next record is added (mcap's
        writer compresses or copies them at once)."""
        ids = np.array(self.layouts, np.intp)
        size_of, n_messages, starts = self._layout_tables()
        sizes = size_of[ids]
        sizes[ids < 2] = self.sizes
        n_msg = n_messages[ids]
        record = np.repeat(np.arange(len(ids)), n_msg)  # the record of each message
        within = np.arange(len(record)) - np.repeat(np.cumsum(n_msg) - n_msg, n_msg)
        off = (np.cumsum(sizes) - sizes)[record] + starts[ids[record], within]
        # the channel id (2 bytes at 9) and log time (8 bytes at 15) of each message record
        head = np.frombuffer(self.data, np.uint8, self.count)[off[:, None] + _HEAD_FIELDS]
        self._offsets = off.astype(np.uint64)
        self._channels = head[:, :2].copy().view("<u2")[:, 0]
        self._times = head[:, 2:].copy().view("<u8")[:, 0]
        count = self.count
        self.layouts, self.sizes, self.count = [], [], 0
        return memoryview(self.data)[:count]

    @property
    def message_start_time(self) -> int:
        return int(self._times.min()) if len(self._times) else 0

    @property
    def message_end_time(self) -> int:
        return int(self._times.max()) if len(self._times) else 0

    def _channel_order(self) -> list[int]:
        ids, first = np.unique(self._channels, return_index=True)
        return [int(c) for c in ids[np.argsort(first)]]

    @property
    def message_indices(self) -> dict[int, _MessageIndex]:
        """{channel: index}, channels in the order of their first message in the chunk."""
        pairs = np.empty((len(self._times), 2), "<u8")
        pairs[:, 0] = self._times
        pairs[:, 1] = self._offsets
        return {c: _MessageIndex(c, pairs[self._channels == c].tobytes()) for c in self._channel_order()}

    def reset(self) -> None:
        """After the chunk is written: its messages join the writer's statistics."""
        stats = self.statistics
        if len(self._times):
            lo, hi = self.message_start_time, self.message_end_time
            stats.message_start_time = lo if stats.message_count == 0 else min(lo, stats.message_start_time)
            stats.message_end_time = max(hi, stats.message_end_time)
            counts = np.bincount(self._channels)
            for c in self._channel_order():
                stats.channel_message_counts[c] += int(counts[c])
            stats.message_count += len(self._times)
        self.layouts, self.sizes, self.count, self.num_messages = [], [], 0, 0
        self._offsets = np.zeros(0, np.uint64)
        self._channels = np.zeros(0, np.uint16)
        self._times = np.zeros(0, np.uint64)


class RunLogWriter:
    """Write one revtool run log; use as a context manager.

    >>> with RunLogWriter("run.mcap", {"scenario": "khepera-triangle-v1", ...}) as log:
    ...     log.scan(0, ranges, angle_min=-math.pi, angle_increment=math.pi / 4,
    ...              range_min=0.0, range_max=0.1)
    ...     log.action(0, 500_000_000, step=0, action="F", action_id=0, action_vec=(0.016, 0.0))

    ``run_info`` is the JSON run description of docs/logs.md; ``format`` and
    ``version`` are filled in when missing. Times are simulation nanoseconds from 0.
    On an exception inside the ``with`` block the partial file is removed.

    Messages are encoded without message objects (:mod:`sim_logger.cdr`) and framed as MCAP
    records straight into the chunk (mcap's writer still writes chunks, indexes, summary):
    the same bytes as rosbags' serializer through ``mcap.writer.Writer.add_message``, at a
    fraction of the cost: each record layout is one precompiled ``struct.Struct``, and a step
    boundary's five records are packed in one call.
    """

    def __init__(
        self,
        path: str | Path | IO[bytes],
        run_info: Mapping[str, Any],
        *,
        compression: str = "zstd",
        chunk_size: int = 1 << 20,
        scan_frame: str = "base_scan",
        run_topic: bool = True,
        static_transforms: Sequence[StaticTransform] = (),
    ) -> None:
        info = {"format": RUN_FORMAT, "version": RUN_VERSION, **dict(run_info)}
        self.run_info = info
        self._run_json = json.dumps(info, allow_nan=False, separators=(",", ":"))
        self._path = Path(path) if isinstance(path, str | Path) else None
        self._stream: IO[bytes] = open(self._path, "wb") if self._path else path  # type: ignore[assignment]
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=comp)
        # mcap's Writer with this chunk builder: records are appended by _add, and the
        # writer finishes chunks (compression, CRC, message indexes), summary and footer.
        self._chunk = _ChunkBuffer(self._writer._Writer__statistics, chunk_size)  # type: ignore[attr-defined]
        self._writer._Writer__chunk_builder = self._chunk  # type: ignore[attr-defined]
        self._finalize_chunk = self._writer._Writer__finalize_chunk  # type: ignore[attr-defined]
        self._chunk_size = chunk_size
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._store = typestore()
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, list[int]] = {}  # topic -> [channel id, next sequence number]
        self._types: dict[str, str] = {}  # topic -> message type
        self._scan_frame = scan_frame
        self._closed = False
        state = info.get("state")
        self._cloud: tuple[str, np.ndarray | None] | None = None
        if isinstance(state, Mapping) and state.get("type") == T_POINTCLOUD2:
            deg = state.get("angles_deg")
            self._cloud = (str(state.get("topic", "/points")), np.radians(np.asarray(deg, np.float64)) if deg else None)
        odom_fmt, self._odom_frames = cdr.odometry_layout(ODOM_FRAME, BASE_FRAME)
        truth_fmt, self._truth_frames = cdr.odometry_layout(WORLD_FRAME, BASE_FRAME)
        tf_fmt, self._tf_frames = cdr.tf_message_layout(ODOM_FRAME, BASE_FRAME)
        point_fmt, self._world_frame = cdr.point_stamped_layout(WORLD_FRAME)
        chunk = self._chunk
        self._rec_odom, self._rec_truth = chunk.record(odom_fmt), chunk.record(truth_fmt)
        self._rec_tf, self._rec_point = chunk.record(tf_fmt), chunk.record(point_fmt)
        self._rec_twist = chunk.record(cdr.TWIST_FORMAT)
        self._rec_scan: dict[int, tuple[_Record, bytes]] = {}  # by beam count
        self._rec_action: dict[str, tuple[_Record, bytes, bytes]] = {}  # by action label
        # by (beams, with the object): the records, the scan frame, the topics' [channel id, sequence]
        self._rec_boundary: dict[tuple[int, bool], tuple[_Record, bytes, list[list[int]]]] = {}
        self._rec_cmd: dict[int, _Record] = {}  # by number of commands
        # The run info is the first message, at simulation time 0 (robot-style logs keep it
        # in the MCAP metadata only: a robot's bag has no such topic).
        if run_topic:
            self.write("/revtool/run", T_STRING, 0, self._ser(self._store.types[T_STRING](data=self._run_json), T_STRING))
        if static_transforms:
            self.write("/tf_static", T_TF, 0, self._tf_static(static_transforms))

    # -- plumbing -----------------------------------------------------------------

    def _topic(self, topic: str, typename: str) -> list[int]:
        """``[channel id, next sequence number]`` of ``topic``; registered (with its schema)
        at its first message, as mcap's writer would, so channel ids follow first use."""
        state = self._topics.get(topic)
        if state is None:
            if self._closed:
                raise ValueError("RunLogWriter is closed")
            sid = self._schemas.get(typename)
            if sid is None:
                sid = self._writer.register_schema(typename, "ros2msg", msgdef(typename).encode("utf-8"))
                self._schemas[typename] = sid
            meta = bagmeta.channel_metadata(topic, self._store.hash_rihs01(typename))
            state = self._topics[topic] = [self._writer.register_channel(topic, "cdr", sid, metadata=meta), 0]
            self._types[topic] = typename
        return state

    def _tf_static(self, transforms: Sequence[StaticTransform]) -> bytes:
        """A TFMessage of ``transforms``, stamped at time 0 (serialized by rosbags: written once)."""
        T = self._store.types
        sec, nsec = divmod(TIME_OFFSET_NS, 1_000_000_000)
        stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        msgs = [
            T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=tr.parent), child_frame_id=tr.child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=float(tr.x), y=float(tr.y), z=0.0),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(tr.yaw / 2.0), w=math.cos(tr.yaw / 2.0))))
            for tr in transforms
        ]  # fmt: skip
        return self._ser(T[T_TF](transforms=msgs), T_TF)

    def _ser(self, msg: object, typename: str) -> bytes:
        return bytes(self._store.serialize_cdr(msg, typename, little_endian=True))

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {topic: state[1] for topic, state in self._topics.items()}

    def _add(self, state: list[int], rec: _Record, *args: Any) -> None:
        """Pack the whole message record(s) ``rec`` from ``args`` into the chunk (``state``'s
        topic, its sequence numbers counted here); callers of a record of several messages make
        sure no chunk would have ended between them (mcap's writer checks the chunk size after
        every message)."""
        if self._closed:
            raise ValueError("RunLogWriter is closed")
        state[1] += rec.n_messages
        chunk = self._chunk
        chunk.add(rec, args)
        if chunk.count > self._chunk_size:
            self._finalize_chunk()

    # -- topics -------------------------------------------------------------------

    def write(self, topic: str, typename: str, t_ns: int, data: bytes) -> None:
        """A message already CDR-encoded (little endian, with the encapsulation header)."""
        t = int(t_ns) + TIME_OFFSET_NS
        st = self._topics.get(topic) or self._topic(topic, typename)
        if self._closed:
            raise ValueError("RunLogWriter is closed")
        chunk = self._chunk
        chunk.add_bytes(_MESSAGE.pack(5, 22 + len(data), st[0], st[1], t, t) + data, True)
        st[1] += 1
        if chunk.count > self._chunk_size:
            self._finalize_chunk()

    def _scan_record(self, beams: int) -> tuple[_Record, bytes]:
        rec = self._rec_scan.get(beams)
        if rec is None:
            fmt, frame = cdr.laser_scan_layout(self._scan_frame, beams)
            rec = self._rec_scan[beams] = (self._chunk.record(fmt), frame)
        return rec

    def scan(
        self,
        t_ns: int,
        ranges: Sequence[float] | np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        *,
        topic: str = "/scan",
    ) -> None:
        """A ``sensor_msgs/msg/LaserScan`` (REP 117: +inf = no return, NaN = invalid); with a
        PointCloud2 state (run info ``state.type``), that cloud instead (:meth:`cloud`)."""
        rng = np.asarray(ranges, dtype="<f4").reshape(-1)
        if self._cloud is not None:
            self.cloud(t_ns, rng, angle_min, angle_increment, range_min)
            return
        n = rng.shape[0]
        rec, frame = self._scan_record(n)
        t = int(t_ns) + TIME_OFFSET_NS
        sec, nsec = divmod(t, 1_000_000_000)
        st = self._topics.get(topic) or self._topic(topic, T_SCAN)
        angle_max = angle_min + angle_increment * max(n - 1, 0)
        self._add(st, rec, 5, rec.lengths[0], st[0], st[1], t, t, cdr.ENCAPSULATION, sec, nsec, frame, angle_min, angle_max,
                  angle_increment, range_min, range_max, n, rng.tobytes())  # fmt: skip

    def cloud(self, t_ns: int, ranges: np.ndarray, angle_min: float, angle_increment: float, range_min: float) -> None:
        """The scan ``ranges`` as a ``sensor_msgs/msg/PointCloud2`` on the run info's state topic:
        a ring of points at z = 0, one per beam at the run info's ``angles_deg`` (else
        ``angle_min + i * angle_increment``) and its range; no point for +inf (no return), one
        at ``range_min / 2`` for -inf (too close), at :data:`CLOUD_CONTACT` for 0 (a direction); plus :data:`CLOUD_DECOYS` points above and
        below :data:`CLOUD_Z_BAND`, nearer than any return, that a reader's band must drop."""
        assert self._cloud is not None
        topic, angles = self._cloud
        rng = np.asarray(ranges, np.float64)
        n = len(rng)
        a = angles if angles is not None and len(angles) == n else angle_min + angle_increment * np.arange(n)
        r = np.where(np.isneginf(rng), 0.5 * range_min, rng)
        r = np.where(r == 0, CLOUD_CONTACT, r)
        ring = np.isfinite(r)
        pts = np.column_stack([r[ring] * np.cos(a[ring]), r[ring] * np.sin(a[ring]), np.zeros(int(ring.sum()))])
        k = min(CLOUD_DECOYS, n)
        lo, hi = CLOUD_Z_BAND
        decoys = np.column_stack([0.01 * np.cos(a[:k]), 0.01 * np.sin(a[:k]), np.where(np.arange(k) % 2, lo - 0.4, hi + 0.4)])
        t = int(t_ns) + TIME_OFFSET_NS
        sec, nsec = divmod(t, 1_000_000_000)
        self.write(topic, T_POINTCLOUD2, t_ns, cdr.point_cloud2(sec, nsec, self._scan_frame, np.concatenate([pts, decoys])))

    def action(
        self, start_ns: int, end_ns: int, episode: int = 0, step: int = 0, action: str = "", action_id: int = -1,
        action_vec: Sequence[float] = (0.0, 0.0), achieved_delta: Sequence[float] = (0.0, 0.0),
        odom_delta: Sequence[float] = (0.0, 0.0), collision: bool = False, stalled: bool = False,
        completed: float = math.nan, reward: float = math.nan,
    ) -> None:
        """A ``revtool_msgs/msg/ActionStep`` at the step end (fields: see ActionStep.msg; the
        three vectors have two elements each)."""
        label = str(action)
        layout = self._rec_action.get(label)
        if layout is None:
            fmt, frame, text = cdr.action_step_layout("base_link", label)
            layout = self._rec_action[label] = (self._chunk.record(fmt), frame, text)
        rec, frame, text = layout
        t = int(end_ns) + TIME_OFFSET_NS
        st = self._topics.get("/revtool/action") or self._topic("/revtool/action", ACTION_STEP)
        sec, nsec = divmod(t, 1_000_000_000)
        sec0, nsec0 = divmod(int(start_ns) + TIME_OFFSET_NS, 1_000_000_000)
        a0, a1 = action_vec
        b0, b1 = achieved_delta
        c0, c1 = odom_delta
        self._add(st, rec, 5, rec.lengths[0], st[0], st[1], t, t, cdr.ENCAPSULATION, sec, nsec, frame, sec0, nsec0, episode, step,
                  text, action_id, a0, a1, b0, b1, c0, c1, bool(collision), bool(stalled), completed, reward)  # fmt: skip

    def odom(
        self, t_ns: int, x: float, y: float, yaw: float, topic: str = "/odom", *, v: float = 0.0, w: float = 0.0
    ) -> None:
        """A ``nav_msgs/msg/Odometry`` pose with optional body twist: ``odom -> base_link``, or
        ``map -> base_link`` on :data:`GROUND_TRUTH_TOPIC` (the simulator's pose is in the world)."""
        t = int(t_ns) + TIME_OFFSET_NS
        sec, nsec = divmod(t, 1_000_000_000)
        half = yaw / 2.0
        st = self._topics.get(topic) or self._topic(topic, T_ODOM)
        truth = topic == GROUND_TRUTH_TOPIC
        rec, frames = (self._rec_truth, self._truth_frames) if truth else (self._rec_odom, self._odom_frames)
        self._add(st, rec, 5, rec.lengths[0], st[0], st[1], t, t, cdr.ENCAPSULATION, sec, nsec, frames, float(x),
                  float(y), math.sin(half), math.cos(half), float(v), float(w))  # fmt: skip

    def cmd_vel(self, t_ns: int, v: float, w: float) -> None:
        """A ``geometry_msgs/msg/Twist`` velocity command (m/s, rad/s)."""
        t = int(t_ns) + TIME_OFFSET_NS
        st = self._topics.get("/cmd_vel") or self._topic("/cmd_vel", T_TWIST)
        rec = self._rec_twist
        self._add(st, rec, 5, rec.lengths[0], st[0], st[1], t, t, cdr.ENCAPSULATION, float(v), float(w))

    def cmd_vels(self, commands: Sequence[tuple[int, float, float]]) -> None:
        """``cmd_vel(t_ns, v, w)`` for each command, in one ``pack`` (the same bytes)."""
        k = len(commands)
        st = self._topics.get("/cmd_vel")
        if st is None or k < 2 or self._closed:
            for t_ns, v, w in commands:
                self.cmd_vel(t_ns, v, w)
            return
        rec = self._rec_cmd.get(k)
        if rec is None:
            rec = self._rec_cmd[k] = self._chunk.record(*[cdr.TWIST_FORMAT] * k)
        chunk = self._chunk
        if chunk.count + rec.before_last > self._chunk_size:  # a chunk ends among them
            for t_ns, v, w in commands:
                self.cmd_vel(t_ns, v, w)
            return
        length, enc = rec.lengths[0], cdr.ENCAPSULATION
        cid, seq = st
        args: list[Any] = []
        for t_ns, v, w in commands:
            t = int(t_ns) + TIME_OFFSET_NS
            args += (5, length, cid, seq, t, t, enc, float(v), float(w))
            seq += 1
        self._add(st, rec, *args)

    def tf(self, t_ns: int, x: float, y: float, yaw: float) -> None:
        """A ``tf2_msgs/msg/TFMessage`` with the odom -> base_link transform."""
        t = int(t_ns) + TIME_OFFSET_NS
        sec, nsec = divmod(t, 1_000_000_000)
        half = yaw / 2.0
        st = self._topics.get("/tf") or self._topic("/tf", T_TF)
        rec = self._rec_tf
        self._add(st, rec, 5, rec.lengths[0], st[0], st[1], t, t, cdr.ENCAPSULATION, 1, sec, nsec, self._tf_frames, float(x),
                  float(y), math.sin(half), math.cos(half))  # fmt: skip

    def object(self, t_ns: int, x: float, y: float) -> None:
        """A ``geometry_msgs/msg/PointStamped``: the movable object's position (map frame)."""
        t = int(t_ns) + TIME_OFFSET_NS
        sec, nsec = divmod(t, 1_000_000_000)
        st = self._topics.get("/revtool/object") or self._topic("/revtool/object", T_POINT)
        rec = self._rec_point
        self._add(st, rec, 5, rec.lengths[0], st[0], st[1], t, t, cdr.ENCAPSULATION, sec, nsec, self._world_frame, float(x),
                  float(y))  # fmt: skip

    def boundary(
        self,
        t_ns: int,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        odom_pose: tuple[float, float, float],
        truth_pose: tuple[float, float, float],
        object_xy: tuple[float, float] | None = None,
    ) -> None:
        """Everything a simulator writes at a step boundary, in one call and one ``pack``:
        the same bytes as ``scan``, ``odom`` (``/odom``, then ``/ground_truth``), ``tf`` and,
        with ``object_xy``, ``object``, one after the other."""
        chunk = self._chunk
        rng = ranges.astype(_F4) if type(ranges) is np.ndarray and ranges.ndim == 1 else np.asarray(ranges, _F4).reshape(-1)
        n = rng.shape[0]
        known = self._rec_boundary.get((n, object_xy is not None))
        if known is None or self._cloud is not None or self._closed or chunk.count + known[0].before_last > self._chunk_size:
            # First use (channels are registered in this order) or a chunk ends inside.
            self.scan(t_ns, rng, angle_min, angle_increment, range_min, range_max)
            self.odom(t_ns, *odom_pose)
            self.odom(t_ns, *truth_pose, topic=GROUND_TRUTH_TOPIC)
            self.tf(t_ns, *odom_pose)
            if object_xy is not None:
                self.object(t_ns, *object_xy)
            if known is None and self._cloud is None:  # clouds: no packed records, one message after the other
                formats = [cdr.laser_scan_layout(self._scan_frame, n)[0], cdr.odometry_layout(ODOM_FRAME, BASE_FRAME)[0],
                           cdr.odometry_layout(WORLD_FRAME, BASE_FRAME)[0], cdr.tf_message_layout(ODOM_FRAME, BASE_FRAME)[0]]
                topics = ["/scan", "/odom", GROUND_TRUTH_TOPIC, "/tf"]
                if object_xy is not None:
                    formats.append(cdr.point_stamped_layout(WORLD_FRAME)[0])
                    topics.append("/revtool/object")
                self._rec_boundary[(n, object_xy is not None)] = (
                    chunk.record(*formats), self._scan_record(n)[1], [self._topics[k] for k in topics])
            return
        rec, scan_frame, states = known
        sc, od, gt, tf = states[:4]
        t = int(t_ns) + TIME_OFFSET_NS
        sec, nsec = divmod(t, 1_000_000_000)
        ox, oy, oyaw = odom_pose
        gx, gy, gyaw = truth_pose
        os_, oc = math.sin(oyaw / 2.0), math.cos(oyaw / 2.0)
        enc, odf, le = cdr.ENCAPSULATION, self._odom_frames, rec.lengths
        # struct takes the pose values as they come (floats, numpy floats): the same doubles
        args = [
            5, le[0], sc[0], sc[1], t, t, enc, sec, nsec, scan_frame, angle_min,
            angle_min + angle_increment * max(n - 1, 0), angle_increment, range_min, range_max, n, rng.tobytes(),
            5, le[1], od[0], od[1], t, t, enc, sec, nsec, odf, ox, oy, os_, oc, 0.0, 0.0,
            5, le[2], gt[0], gt[1], t, t, enc, sec, nsec, self._truth_frames, gx, gy, math.sin(gyaw / 2.0), math.cos(gyaw / 2.0),
            0.0, 0.0,
            5, le[3], tf[0], tf[1], t, t, enc, 1, sec, nsec, self._tf_frames, ox, oy, os_, oc,
        ]  # fmt: skip
        sc[1] += 1
        od[1] += 1
        gt[1] += 1
        tf[1] += 1
        if object_xy is not None:
            ob = states[4]
            args += [5, le[4], ob[0], ob[1], t, t, enc, sec, nsec, self._world_frame, object_xy[0], object_xy[1]]
            ob[1] += 1
        chunk.add(rec, args)
        if chunk.count > self._chunk_size:
            self._finalize_chunk()

    # -- lifecycle ----------------------------------------------------------------

    def close(self) -> None:
        """Write the metadata records (``revtool``, then rosbag2's), indexes and summary; close the file."""
        if self._closed:
            return
        self._finalize_chunk()  # the metadata after the last chunk, as rosbag2 writes it; the statistics complete
        self._writer.add_metadata("revtool", {"run_info": self._run_json})
        stats = self._chunk.statistics
        counts = stats.channel_message_counts
        topics = [bagmeta.TopicInfo(topic, self._types[topic], self._store.hash_rihs01(self._types[topic]), counts[cid])
                  for topic, (cid, _) in self._topics.items()]
        self._writer.add_metadata("rosbag2", bagmeta.rosbag2_record(
            topics, start_ns=stats.message_start_time, end_ns=stats.message_end_time, message_count=stats.message_count))
        self._writer.finish()  # type: ignore[no-untyped-call]  # mcap ships no annotations here
        self._closed = True
        if self._path is not None:
            self._stream.close()

    def abort(self) -> None:
        """Stop writing without finishing; remove the partial file (when we opened it)."""
        if self._closed:
            return
        self._closed = True
        if self._path is not None:
            self._stream.close()
            self._path.unlink(missing_ok=True)

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


__all__ = [
    "ACTION_STEP",
    "ACTION_STEP_MSG",
    "BASE_FRAME",
    "GROUND_TRUTH_TOPIC",
    "HAZARD",
    "HAZARD_VECTOR",
    "ODOM_FRAME",
    "TIME_OFFSET_NS",
    "TOPICS",
    "WORLD_FRAME",
    "RunLogWriter",
    "StaticTransform",
    "encode_laser_scan",
    "msgdef",
    "robot_static_transforms",
    "typestore",
]
