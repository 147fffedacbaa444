"""Fast CDR encoders for the messages the logger writes at every step (no message objects).

Each message the simulator logs per step has a fixed layout once its frame ids (and, for
ActionStep, its action label; for LaserScan, its beam count) are known. A :class:`Layout`
turns that layout into one :class:`struct.Struct`: the variable fields are struct fields,
the constant bytes (string lengths and characters) one ``s`` field passed as a constant,
alignment padding and all-zero arrays (covariances) ``x`` pad bytes. Encoding a message is
then a single ``pack`` call. Little-endian CDR (encapsulation ``00 01 00 00``), alignment
counted from the end of the 4-byte encapsulation header, as rosbags' ``serialize_cdr``
writes it: tests/test_cdr.py checks every encoder byte for byte against it over random
field values (hypothesis).
"""

from __future__ import annotations

import struct
from collections.abc import Callable

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian


class Layout:
    """Builds the ``struct`` format of one message layout, field by field."""

    def __init__(self) -> None:
        self.fmt = ["4s"]  # the encapsulation header
        self.pos = 0  # offset after the encapsulation header: what CDR aligns to
        self.consts: list[bytes] = []
        self._const = b""

    def _flush_const(self) -> None:
        if self._const:
            self.fmt.append(f"{len(self._const)}s")
            self.consts.append(self._const)
            self._const = b""

    def align(self, size: int) -> None:
        pad = -self.pos % size
        if pad:
            self.zeros(pad)

    def zeros(self, nbytes: int) -> None:
        """``nbytes`` zero bytes (padding, an all-zero array)."""
        self._flush_const()
        self.fmt.append(f"{nbytes}x")
        self.pos += nbytes

    def zero_values(self, code: str, count: int) -> None:
        size = struct.calcsize("<" + code)
        self.align(size)
        self.zeros(size * count)

    def string(self, text: str) -> None:
        """A constant CDR string (uint32 length with the NUL, the bytes, NUL)."""
        data = text.encode("utf-8") + b"\x00"
        pad = -self.pos % 4
        self._const += bytes(pad) + struct.pack("<I", len(data)) + data
        self.pos += pad + 4 + len(data)

    def values(self, codes: str) -> None:
        """Variable fields (struct codes, e.g. ``"iI"`` or ``"7d"``), aligned to the first."""
        self.align(struct.calcsize("<" + codes.lstrip("0123456789")[0]))
        self._flush_const()
        self.fmt.append(codes)
        self.pos += struct.calcsize("<" + codes)

    def compile(self) -> tuple[str, list[bytes]]:
        """The struct format (no byte order character: formats of several messages can be
        joined into one Struct) and the constant pieces, in the order ``pack`` takes them."""
        self._flush_const()
        return "".join(self.fmt), self.consts


def odometry_layout(frame_id: str, child_frame_id: str) -> tuple[str, bytes]:
    """(struct format without byte order, the frame ids' constant bytes) of a planar
    nav_msgs/Odometry: position z, orientation x and y, the twist's linear y, z and angular
    x, y and both covariances are zero (pad bytes). Pack arguments: ``ENCAPSULATION, sec,
    nanosec, frames, x, y, qz, qw, v (linear.x), w (angular.z)``."""
    lay = Layout()
    lay.values("iI")  # header.stamp
    lay.string(frame_id)
    lay.string(child_frame_id)
    lay.values("2d")  # pose.pose.position x, y
    lay.zero_values("d", 3)  # position z, orientation x, y
    lay.values("2d")  # orientation z, w
    lay.zero_values("d", 36)  # pose.covariance
    lay.values("d")  # twist.twist.linear.x
    lay.zero_values("d", 4)  # linear y, z, angular x, y
    lay.values("d")  # angular.z
    lay.zero_values("d", 36)  # twist.covariance
    fmt, (frames,) = lay.compile()
    return fmt, frames


def odometry(frame_id: str, child_frame_id: str) -> Callable[[int, int, float, float, float, float, float, float], bytes]:
    """``encode(sec, nanosec, x, y, qz, qw, v, w)``: nav_msgs/Odometry of a planar pose
    (z = qx = qy = 0) with body twist ``linear.x = v``, ``angular.z = w``, zero covariances."""
    fmt, frames = odometry_layout(frame_id, child_frame_id)
    pack = struct.Struct("<" + fmt).pack

    def encode(sec: int, nanosec: int, x: float, y: float, qz: float, qw: float, v: float, w: float) -> bytes:
        return pack(ENCAPSULATION, sec, nanosec, frames, x, y, qz, qw, v, w)

    return encode


def tf_message_layout(frame_id: str, child_frame_id: str) -> tuple[str, bytes]:
    """tf2_msgs/TFMessage with one planar transform (translation z, rotation x, y zero).
    Pack arguments: ``ENCAPSULATION, 1, sec, nanosec, frames, x, y, qz, qw``."""
    lay = Layout()
    lay.values("I")  # transforms: sequence length (1)
    lay.values("iI")
    lay.string(frame_id)
    lay.string(child_frame_id)
    lay.values("2d")  # translation x, y
    lay.zero_values("d", 3)  # translation z, rotation x, y
    lay.values("2d")  # rotation z, w
    fmt, (frames,) = lay.compile()
    return fmt, frames


def tf_message(frame_id: str, child_frame_id: str) -> Callable[[int, int, float, float, float, float], bytes]:
    """``encode(sec, nanosec, x, y, qz, qw)``: tf2_msgs/TFMessage with one planar transform."""
    fmt, frames = tf_message_layout(frame_id, child_frame_id)
    pack = struct.Struct("<" + fmt).pack

    def encode(sec: int, nanosec: int, x: float, y: float, qz: float, qw: float) -> bytes:
        return pack(ENCAPSULATION, 1, sec, nanosec, frames, x, y, qz, qw)

    return encode


TWIST_FORMAT = "4sd32xd"  # geometry_msgs/Twist: ENCAPSULATION, linear.x, (linear y, z, angular x, y: 0), angular.z
_TWIST = struct.Struct("<" + TWIST_FORMAT)


def twist(v: float, w: float) -> bytes:
    """geometry_msgs/Twist with ``linear.x = v``, ``angular.z = w``, the rest 0."""
    return _TWIST.pack(ENCAPSULATION, v, w)


def point_stamped_layout(frame_id: str) -> tuple[str, bytes]:
    """geometry_msgs/PointStamped with z = 0. Pack arguments: ``ENCAPSULATION, sec, nanosec, frame, x, y``."""
    lay = Layout()
    lay.values("iI")
    lay.string(frame_id)
    lay.values("2d")
    lay.zero_values("d", 1)
    fmt, (frame,) = lay.compile()
    return fmt, frame


def point_stamped(frame_id: str) -> Callable[[int, int, float, float], bytes]:
    """``encode(sec, nanosec, x, y)``: geometry_msgs/PointStamped with z = 0."""
    fmt, frame = point_stamped_layout(frame_id)
    pack = struct.Struct("<" + fmt).pack

    def encode(sec: int, nanosec: int, x: float, y: float) -> bytes:
        return pack(ENCAPSULATION, sec, nanosec, frame, x, y)

    return encode


def laser_scan_layout(frame_id: str, beams: int) -> tuple[str, bytes]:
    """sensor_msgs/LaserScan without intensities, time_increment = scan_time = 0. Pack
    arguments: ``ENCAPSULATION, sec, nanosec, frame, angle_min, angle_max, angle_increment,
    range_min, range_max, beams, ranges (float32 bytes)``."""
    lay = Layout()
    lay.values("iI")
    lay.string(frame_id)
    lay.values("3f")  # angle_min, angle_max, angle_increment
    lay.zero_values("f", 2)  # time_increment, scan_time
    lay.values("2fI")  # range_min, range_max; len(ranges)
    lay.values(f"{4 * beams}s")  # the ranges, as float32 bytes
    lay.zero_values("I", 1)  # len(intensities) = 0
    fmt, (frame,) = lay.compile()
    return fmt, frame


class LaserScanEncoder:
    """sensor_msgs/LaserScan without intensities: one Struct per beam count."""

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        self._by_beams: dict[int, tuple[Callable[..., bytes], bytes]] = {}

    def encode(self, sec: int, nanosec: int, ranges: np.ndarray, angle_min: float, angle_max: float, angle_increment: float,
               range_min: float, range_max: float) -> bytes:
        """``ranges``: float32, 1-D."""
        n = ranges.shape[0]
        layout = self._by_beams.get(n)
        if layout is None:
            fmt, frame = laser_scan_layout(self.frame_id, n)
            layout = self._by_beams[n] = (struct.Struct("<" + fmt).pack, frame)
        pack, frame = layout
        return pack(ENCAPSULATION, sec, nanosec, frame, angle_min, angle_max, angle_increment, range_min, range_max, n,
                    ranges.astype("<f4", copy=False).tobytes())


def action_step_layout(frame_id: str, label: str) -> tuple[str, bytes, bytes]:
    """revtool_msgs/ActionStep (sim_logger/msg/revtool_msgs/msg/ActionStep.msg) of one action
    label (its length moves the alignment of what follows). Pack arguments:
    ``ENCAPSULATION, end sec, end nanosec, frame, start sec, start nanosec, episode, step,
    label, action_id, action_vec (2), achieved_delta (2), odom_delta (2), collision,
    stalled, completed, reward``."""
    lay = Layout()
    lay.values("iI")  # header.stamp = the step's end
    lay.string(frame_id)
    lay.values("iIII")  # start, episode, step
    lay.string(label)
    lay.values("i")  # action_id
    lay.values("6d")  # action_vec, achieved_delta, odom_delta
    lay.values("2B")  # collision, stalled
    lay.values("2d")  # completed, reward
    fmt, (frame, text) = lay.compile()
    return fmt, frame, text


class ActionStepEncoder:
    """revtool_msgs/ActionStep: one Struct per action label."""

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        self._by_label: dict[str, tuple[Callable[..., bytes], bytes, bytes]] = {}

    def encode(self, end: tuple[int, int], start: tuple[int, int], episode: int, step: int, label: str, action_id: int,
               vecs: tuple[float, float, float, float, float, float], collision: bool, stalled: bool, completed: float,
               reward: float) -> bytes:
        layout = self._by_label.get(label)
        if layout is None:
            fmt, frame, text = action_step_layout(self.frame_id, label)
            layout = self._by_label[label] = (struct.Struct("<" + fmt).pack, frame, text)
        pack, frame, text = layout
        return pack(ENCAPSULATION, end[0], end[1], frame, start[0], start[1], episode, step, text, action_id, *vecs,
                    collision, stalled, completed, reward)


POINT_FIELD_FLOAT32 = 7  # sensor_msgs/PointField datatype


def point_cloud2(sec: int, nanosec: int, frame_id: str, xyz: np.ndarray) -> bytes:
    """A ``sensor_msgs/PointCloud2`` of (N, 3) points: one row (height 1, width N), fields
    ``x``, ``y``, ``z`` FLOAT32 at offsets 0, 4, 8, point_step 12, dense, little endian."""
    pts = np.ascontiguousarray(np.asarray(xyz, "<f4").reshape(-1, 3))
    out = bytearray(ENCAPSULATION)

    def align(size: int) -> None:
        out.extend(b"\x00" * ((-(len(out) - 4)) % size))

    def string(text: str) -> None:
        raw = text.encode("utf-8") + b"\x00"
        align(4)
        out.extend(struct.pack("<I", len(raw)) + raw)

    out.extend(struct.pack("<iI", sec, nanosec))
    string(frame_id)
    align(4)
    out.extend(struct.pack("<III", 1, len(pts), 3))
    for i, name in enumerate("xyz"):
        string(name)
        align(4)
        out.extend(struct.pack("<IB", 4 * i, POINT_FIELD_FLOAT32))
        align(4)
        out.extend(struct.pack("<I", 1))
    out.append(0)  # is_bigendian
    align(4)
    data = pts.tobytes()
    out.extend(struct.pack("<III", 12, 12 * len(pts), len(data)) + data)
    out.append(1)  # is_dense
    return bytes(out)


__all__ = [
    "ENCAPSULATION",
    "TWIST_FORMAT",
    "ActionStepEncoder",
    "LaserScanEncoder",
    "Layout",
    "action_step_layout",
    "laser_scan_layout",
    "odometry",
    "odometry_layout",
    "point_cloud2",
    "point_stamped",
    "point_stamped_layout",
    "tf_message",
    "tf_message_layout",
    "twist",
]
