"""Vectorised decoding of raw messages: many messages at once, no per-message objects.

The hot path of the reading layer. A batch of raw messages (``bytes`` from rosbags'
``AnyReader.messages()``) is joined into one ``uint8`` buffer; a :class:`_Cursor` walks
all messages in lock-step, one field at a time, with numpy gathers at per-message offsets
(variable-length strings such as ``header.frame_id`` give each message its own offsets).

Both wire formats are handled: ROS 2 CDR (4-byte encapsulation header, little endian,
alignment to the field size counted from the end of the encapsulation header) and ROS 1
(packed, ``header.seq`` first, strings without the trailing NUL).

Anything unusual (big-endian CDR, a message that ends early, a string that runs past the
end) raises :class:`FastPathError`; the caller then falls back to rosbags' deserializer,
which gives the authoritative answer or error. tests/test_logs_decode.py checks every
decoder against that deserializer.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np


class FastPathError(Exception):
    """The vectorised decoder cannot take this batch; use the deserializer."""


class Packed(Sequence[bytes]):
    """A batch of messages already laid out in one ``uint8`` buffer (the MCAP fast path
    gathers them there straight from a decompressed chunk): message ``i`` is
    ``buf[start[i] : start[i] + lens[i]]``. Indexing gives ``bytes``, so the fallback to
    rosbags' deserializer works on a packed batch as on a list of raw messages."""

    def __init__(self, buf: np.ndarray, start: np.ndarray, lens: np.ndarray, grid: np.ndarray | None = None) -> None:
        self.buf, self.start, self.lens = buf, start, lens
        self.grid = grid  # messages of one length: an (M, L) view of them in buf (any row stride), or None

    @classmethod
    def rows(cls, rows: np.ndarray) -> Packed:
        """M messages of one length L: the rows of a contiguous (M, L) array."""
        m, length = rows.shape
        return cls(rows.reshape(-1), np.arange(m, dtype=np.int64) * length, np.full(m, length, np.int64), rows)

    @classmethod
    def strided(cls, buf: np.ndarray, first: int, step: int, m: int, length: int) -> Packed:
        """M messages of one length L evenly spaced in ``buf`` (``step`` bytes apart from
        offset ``first``), decoded where they are: no copy."""
        grid = np.lib.stride_tricks.as_strided(buf[first:], shape=(m, length), strides=(step, 1), writeable=False)
        return cls(buf, first + np.arange(m, dtype=np.int64) * step, np.full(m, length, np.int64), grid)

    def __len__(self) -> int:
        return len(self.start)

    def __getitem__(self, i):  # type: ignore[no-untyped-def]
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        s = int(self.start[i])
        return self.buf[s : s + int(self.lens[i])].tobytes()


class _Cursor:
    """Walks a batch of messages field by field.

    When every message of the batch has the same length and the cursor sits at the same
    offset in each (the usual case: fixed ``frame_id``, fixed beam count), the batch is one
    (M, length) view and the offset a Python int (``self.off``): each field is one slice,
    no per-message offset arrays. A field that differs between messages (a string length)
    switches to per-message offsets (``self.pos``).
    """

    def __init__(self, raws: Sequence[bytes | memoryview], ros1: bool) -> None:
        if not raws:
            raise FastPathError("empty batch")
        if isinstance(raws, Packed):
            lens, self.buf, self.start = raws.lens, raws.buf, raws.start
        else:
            lens = np.fromiter(map(len, raws), np.int64, len(raws))
            self.buf = np.frombuffer(b"".join(raws), np.uint8)
            self.start = np.zeros(len(raws), np.int64)
            np.cumsum(lens[:-1], out=self.start[1:])
        self.lens = lens
        self.end = self.start + lens
        self.ros1 = ros1
        self.hdr = 0 if ros1 else 4
        if not ros1:
            if lens.min() < 4:
                raise FastPathError("message shorter than the CDR header")
            grid = raws.grid if isinstance(raws, Packed) else None
            b0, b1 = (grid[:, 0], grid[:, 1]) if grid is not None else (self.buf[self.start], self.buf[self.start + 1])
            if (b0 != 0).any() or (b1 != 1).any():
                raise FastPathError("not little-endian CDR")
        self.base = self.start + self.hdr
        self.length = int(lens[0])
        self.off: int | None = None
        self._pos = self.base.copy()
        if isinstance(raws, Packed):
            if raws.grid is not None:
                self.rows, self.off = raws.grid, self.hdr
        elif len(self.buf) == len(lens) * self.length and np.all(lens == self.length):
            self.rows = self.buf.reshape(len(lens), self.length)
            self.off = self.hdr

    @property
    def pos(self) -> np.ndarray:
        """(M,) absolute offsets of the cursor in the joined buffer."""
        return np.asarray(self.start + self.off) if self.off is not None else self._pos

    @pos.setter
    def pos(self, value: np.ndarray) -> None:
        self._pos = value
        self.off = None

    def align(self, size: int) -> None:
        if not self.ros1 and size > 1:
            if self.off is not None:
                self.off = self.hdr + (self.off - self.hdr + size - 1) // size * size
                return
            off = self._pos - self.base
            self._pos = self.base + (off + size - 1) // size * size

    def _check(self, nbytes: np.ndarray | int) -> None:
        if self.off is not None:
            if isinstance(nbytes, int):
                if self.off + nbytes > self.length:
                    raise FastPathError("message ends early")
            elif (self.off + nbytes > self.length).any():
                raise FastPathError("message ends early")
        elif (self._pos + nbytes > self.end).any():
            raise FastPathError("message ends early")

    def advance(self, nbytes: np.ndarray) -> None:
        """Move on by (M,) per-message byte counts (checked)."""
        if self.off is not None:
            first = int(nbytes[0])
            if (nbytes == first).all():
                self._check(first)
                self.off += first
                return
        self._check(nbytes)
        self.pos = self.pos + nbytes

    def take(self, dtype: str, count: int = 1) -> np.ndarray:
        """(M, count) values of ``dtype`` at the cursor, aligned (CDR) and advanced.

        May be a read-only view into the batch buffer: copy before modifying.
        """
        size = np.dtype(dtype).itemsize
        self.align(size)
        nbytes = size * count
        self._check(nbytes)
        if self.off is not None:
            # No copy on the common path: a (read-only) view into the joined buffer.
            rows = self.rows[:, self.off : self.off + nbytes]
            self.off += nbytes
        elif nbytes >= 16:  # one window per message: no (M, nbytes) int64 index (8x the data)
            rows = np.lib.stride_tricks.sliding_window_view(self.buf, nbytes)[self._pos]
            self._pos = self._pos + nbytes
        else:
            rows = self.buf[self._pos[:, None] + np.arange(nbytes)]
            self._pos = self._pos + nbytes
        return rows.view(dtype)

    def scalar(self, dtype: str) -> np.ndarray:
        return self.take(dtype, 1)[:, 0]

    def skip_string(self) -> np.ndarray:
        """Skip a string; return its byte length (without NUL)."""
        n = self.scalar("<u4").astype(np.int64)
        if not self.ros1 and (n < 1).any():
            raise FastPathError("CDR string without NUL")
        self.advance(n)  # checked there
        return n if self.ros1 else n - 1

    def strings(self) -> list[str]:
        """Decode a string field (one Python str per message: use for small batches only)."""
        n = self.scalar("<u4").astype(np.int64)
        self._check(n)
        body = n - (0 if self.ros1 else 1)
        if np.any(body < 0):
            raise FastPathError("CDR string without NUL")
        out = [bytes(self.buf[p : p + k]).decode("utf-8", "replace") for p, k in zip(self.pos, body, strict=True)]
        self.pos = self.pos + n
        return out

    def short_strings(self, max_len: int = 64) -> np.ndarray:
        """A short string field (a label) as an (M,) fixed-width bytes array, vectorised."""
        n = self.scalar("<u4").astype(np.int64)
        self._check(n)
        body = n - (0 if self.ros1 else 1)
        if np.any(body < 0) or np.any(body > max_len):
            raise FastPathError("CDR string without NUL, or longer than a label")
        width = max(int(body.max()), 1)
        cols = np.arange(width)
        idx = np.minimum(self.pos[:, None] + cols, len(self.buf) - 1)
        chars = np.where(cols < body[:, None], self.buf[idx], 0).astype(np.uint8)
        self.advance(n)
        return np.ascontiguousarray(chars).view(f"S{width}").reshape(-1)

    def header(self) -> np.ndarray:
        """std_msgs/Header: return the stamp as int ns."""
        if self.ros1:
            self.scalar("<u4")  # seq
            sec = self.scalar("<u4").astype(np.int64)
        else:
            sec = self.scalar("<i4").astype(np.int64)
        nsec = self.scalar("<u4").astype(np.int64)
        self.skip_string()
        return sec * 1_000_000_000 + nsec

    def time(self) -> np.ndarray:
        sec = self.scalar("<u4" if self.ros1 else "<i4").astype(np.int64)
        return sec * 1_000_000_000 + self.scalar("<u4").astype(np.int64)

    def done(self, exact: bool = True) -> None:
        if exact and self.off is not None:  # every message of one length, the cursor at one offset
            slack = self.length - self.off
            if slack and (self.ros1 or slack < 0 or slack >= 8):
                raise FastPathError("unexpected trailing bytes")
        elif exact and not np.all(self.pos == self.end):
            # CDR may pad the end to 4 (or 8) bytes; anything more means another layout.
            slack = self.end - self.pos
            if self.ros1 or np.any((slack < 0) | (slack >= 8)):
                raise FastPathError("unexpected trailing bytes")


def laser_scans(raws: Sequence[bytes | memoryview], ros1: bool) -> dict[str, np.ndarray]:
    """Decode LaserScan messages: stamp, geometry fields (M,) and ranges (M, beams) float32.

    Raises :class:`FastPathError` also when the beam count differs between messages of
    the batch (the caller then finds the first differing message with :func:`beam_counts`).
    """
    c = _Cursor(raws, ros1)
    stamp = c.header()
    geom = c.take("<f4", 7)
    n = c.scalar("<u4").astype(np.int64)
    if np.any(n != n[0]):
        raise FastPathError("beam count changes")
    beams = int(n[0])
    ranges = c.take("<f4", beams) if beams else np.zeros((len(n), 0), np.float32)
    ni = c.scalar("<u4").astype(np.int64)
    c.advance(ni * 4)
    c.done()
    return {
        "stamp": stamp,
        "angle_min": geom[:, 0].astype(np.float64),
        "angle_max": geom[:, 1].astype(np.float64),
        "angle_increment": geom[:, 2].astype(np.float64),
        "range_min": geom[:, 5].astype(np.float64),
        "range_max": geom[:, 6].astype(np.float64),
        "ranges": ranges,
    }


def beam_counts(raws: Sequence[bytes | memoryview], ros1: bool) -> np.ndarray:
    """(M,) beam count of each LaserScan message."""
    c = _Cursor(raws, ros1)
    c.header()
    c.take("<f4", 7)
    return c.scalar("<u4").astype(np.int64)


def odometry(raws: Sequence[bytes | memoryview], ros1: bool) -> dict[str, np.ndarray]:
    """Decode nav_msgs/Odometry: stamp, x, y, yaw, qnorm (M,) (see :func:`quaternion_yaw`)."""
    c = _Cursor(raws, ros1)
    stamp = c.header()
    c.skip_string()  # child_frame_id
    pose = c.take("<f8", 7)
    c.take("<f8", 36)
    c.take("<f8", 6)
    c.take("<f8", 36)
    c.done()
    yaw, qnorm = quaternion_yaw(pose[:, 3], pose[:, 4], pose[:, 5], pose[:, 6])
    return {"stamp": stamp, "x": pose[:, 0].copy(), "y": pose[:, 1].copy(), "yaw": yaw, "qnorm": qnorm}


def quaternion_yaw(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yaw of quaternions and their norms. The yaw formula is invariant to the quaternion's
    scale (a non-normalised quaternion gives its rotation's yaw); a zero quaternion has no
    rotation at all (yaw 0, norm 0), which the segmentation refuses to read as one."""
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz)
    return yaw, np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)


def twists(raws: Sequence[bytes | memoryview], ros1: bool) -> dict[str, np.ndarray]:
    """Decode geometry_msgs/Twist: v (linear.x), w (angular.z) (M,)."""
    c = _Cursor(raws, ros1)
    vals = c.take("<f8", 6)
    c.done()
    return {"v": vals[:, 0].copy(), "w": vals[:, 5].copy()}


def points(raws: Sequence[bytes | memoryview], ros1: bool) -> dict[str, np.ndarray]:
    """Decode geometry_msgs/PointStamped: stamp, x, y (M,)."""
    c = _Cursor(raws, ros1)
    stamp = c.header()
    xyz = c.take("<f8", 3)
    c.done()
    return {"stamp": stamp, "x": xyz[:, 0].copy(), "y": xyz[:, 1].copy()}


def action_steps(raws: Sequence[bytes | memoryview], ros1: bool) -> dict[str, np.ndarray]:
    """Decode revtool_msgs/ActionStep (fields of sim_logger/msg/.../ActionStep.msg)."""
    c = _Cursor(raws, ros1)
    end = c.header()
    start = c.time()
    episode = c.scalar("<u4").astype(np.int64)
    step = c.scalar("<u4").astype(np.int64)
    label = c.short_strings()  # checked against action_id by the reader
    action_id = c.scalar("<i4").astype(np.int64)
    vecs = c.take("<f8", 6)
    flags = c.take("u1", 2)
    tail = c.take("<f8", 2)
    c.done()
    return {
        "end": end,
        "start": start,
        "episode": episode,
        "step": step,
        "label": label,
        "action_id": action_id,
        "action_vec": vecs[:, 0:2].copy(),
        "achieved_delta": vecs[:, 2:4].copy(),
        "odom_delta": vecs[:, 4:6].copy(),
        "collision": flags[:, 0] != 0,
        "stalled": flags[:, 1] != 0,
        "completed": tail[:, 0].copy(),
        "reward": tail[:, 1].copy(),
    }


# HazardDetection types that mean the robot ran into something (irobot_create_msgs).
HAZARD_HIT_TYPES = (1, 3)  # BUMP, STALL


def hazards(raws: Sequence[bytes | memoryview], ros1: bool) -> dict[str, np.ndarray]:
    """Decode irobot_create_msgs/HazardDetectionVector: stamp, count, hit (a BUMP or STALL detection)."""
    if ros1:
        raise FastPathError("HazardDetectionVector is a ROS 2 message")
    m = len(raws)
    stamp = np.zeros(m, np.int64)
    count = np.zeros(m, np.int64)
    hit = np.zeros(m, bool)
    u32, i32u32 = struct.Struct("<I"), struct.Struct("<iI")
    for i, raw in enumerate(raws):
        try:
            if bytes(raw[1:2]) != b"\x01":
                raise FastPathError("big-endian CDR")
            sec, nsec = i32u32.unpack_from(raw, 4)
            stamp[i] = sec * 1_000_000_000 + nsec
            off = 12 + 4 + u32.unpack_from(raw, 12)[0]
            off += (-(off - 4)) % 4
            n = u32.unpack_from(raw, off)[0]
            off += 4
            count[i] = n
            for _ in range(n):
                off += (-(off - 4)) % 4
                off += 8
                off += 4 + u32.unpack_from(raw, off)[0]
                if raw[off] in HAZARD_HIT_TYPES:
                    hit[i] = True
                off += 1
        except (struct.error, IndexError) as err:
            raise FastPathError(f"HazardDetectionVector: {err}") from err
    return {"stamp": stamp, "count": count, "hit": hit}


def bools(raws: Sequence[bytes | memoryview], ros1: bool) -> dict[str, np.ndarray]:
    """Decode std_msgs/Bool: hit (data)."""
    c = _Cursor(raws, ros1)
    data = c.take("u1", 1)
    c.done(exact=False)
    return {"hit": data[:, 0] != 0}


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def from_objects(kind: str, msgs: Sequence[Any]) -> dict[str, np.ndarray]:
    """The same dicts as the fast decoders, from deserialized rosbags messages (fallback)."""
    m = len(msgs)
    if kind == "scan":
        counts = {len(x.ranges) for x in msgs}
        if len(counts) > 1:
            raise FastPathError("beam count changes")
        beams = counts.pop() if counts else 0
        return {
            "stamp": np.array([_stamp_ns(x.header.stamp) for x in msgs], np.int64),
            "angle_min": np.array([x.angle_min for x in msgs], np.float64),
            "angle_max": np.array([x.angle_max for x in msgs], np.float64),
            "angle_increment": np.array([x.angle_increment for x in msgs], np.float64),
            "range_min": np.array([x.range_min for x in msgs], np.float64),
            "range_max": np.array([x.range_max for x in msgs], np.float64),
            "ranges": np.array([np.asarray(x.ranges, np.float32) for x in msgs], np.float32).reshape(m, beams),
        }
    if kind == "odom":
        q = np.array([[o.x, o.y, o.z, o.w] for o in (x.pose.pose.orientation for x in msgs)], np.float64).reshape(m, 4)
        yaw, qnorm = quaternion_yaw(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
        return {
            "stamp": np.array([_stamp_ns(x.header.stamp) for x in msgs], np.int64),
            "x": np.array([x.pose.pose.position.x for x in msgs], np.float64),
            "y": np.array([x.pose.pose.position.y for x in msgs], np.float64),
            "yaw": yaw,
            "qnorm": qnorm,
        }
    if kind == "point":
        return {
            "stamp": np.array([_stamp_ns(x.header.stamp) for x in msgs], np.int64),
            "x": np.array([x.point.x for x in msgs], np.float64),
            "y": np.array([x.point.y for x in msgs], np.float64),
        }
    if kind == "twist":
        tw = [x.twist if hasattr(x, "twist") else x for x in msgs]  # TwistStamped too
        return {"v": np.array([t.linear.x for t in tw], np.float64), "w": np.array([t.angular.z for t in tw], np.float64)}
    if kind == "hazard":
        return {
            "stamp": np.array([_stamp_ns(x.header.stamp) for x in msgs], np.int64),
            "count": np.array([len(x.detections) for x in msgs], np.int64),
            "hit": np.array([any(d.type in HAZARD_HIT_TYPES for d in x.detections) for x in msgs], bool),
        }
    if kind == "bool":
        return {"hit": np.array([bool(x.data) for x in msgs], bool)}
    if kind == "action":
        return {
            "end": np.array([_stamp_ns(x.header.stamp) for x in msgs], np.int64),
            "start": np.array([_stamp_ns(x.start) for x in msgs], np.int64),
            "episode": np.array([x.episode for x in msgs], np.int64),
            "step": np.array([x.step for x in msgs], np.int64),
            "label": np.array([x.action.encode("utf-8") for x in msgs], dtype="S"),
            "action_id": np.array([x.action_id for x in msgs], np.int64),
            "action_vec": np.array([x.action_vec for x in msgs], np.float64).reshape(m, 2),
            "achieved_delta": np.array([x.achieved_delta for x in msgs], np.float64).reshape(m, 2),
            "odom_delta": np.array([x.odom_delta for x in msgs], np.float64).reshape(m, 2),
            "collision": np.array([x.collision for x in msgs], bool),
            "stalled": np.array([x.stalled for x in msgs], bool),
            "completed": np.array([x.completed for x in msgs], np.float64),
            "reward": np.array([x.reward for x in msgs], np.float64),
        }
    raise ValueError(kind)


FAST = {"scan": laser_scans, "odom": odometry, "twist": twists, "action": action_steps, "point": points,
        "hazard": hazards, "bool": bools}

__all__ = ["FAST", "HAZARD_HIT_TYPES", "FastPathError", "Packed", "action_steps", "beam_counts", "bools", "from_objects", "hazards",
           "laser_scans", "odometry", "points", "quaternion_yaw", "twists"]
