"""sensor_msgs/PointCloud2 as a state source (a 3D lidar, a depth camera): a planar scan of it.

Each cloud becomes one fixed-width state row: its points within a height band
(``z_min <= z <= z_max``, in the cloud's frame) are projected onto the horizontal plane
and assigned to the nearest of a fixed set of bin angles (within half the bins' median
spacing); a bin's reading is the nearest horizontal range among its points. REP 117 as for a
LaserScan: a bin without a point is +inf (no return), one whose nearest point is closer
than ``range_min`` is -inf (too close), one nearer than :data:`CONTACT` is 0; the reader's range treatment then replaces them
by ``range_max`` / ``range_min``.

The bins and limits come from the run info's ``state`` object where the log has one
(``angles_deg``, ``range_min``, ``range_max``, ``z_min``, ``z_max``: what the simulator
writes), else the defaults below: 360 bins of 1 degree from -180 degrees, the band
[-0.1, 0.1] m, range_min 0 and range_max 30 m. The ``x``, ``y``, ``z`` fields must be
FLOAT32 or FLOAT64 (either byte order); other fields are ignored.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from revtool.core.errors import StepTableError
from revtool.logs.decode import FastPathError
from revtool.logs.kinds import Decoded, Kind, Raws, StateSource, stamp_ns

BINS = 360
Z_MIN, Z_MAX = -0.1, 0.1
RANGE_MIN, RANGE_MAX = 0.0, 30.0
CONTACT = 1e-6  # m: a point nearer than this (but not at the origin, which has no direction) reads 0, contact
_FLOATS = {7: "f4", 8: "f8"}  # sensor_msgs/PointField FLOAT32, FLOAT64


class _Bytes:
    """A cursor over one serialized message: CDR (aligned from the end of the 4-byte
    encapsulation header) or ROS 1 (packed)."""

    def __init__(self, raw: bytes | memoryview, ros1: bool) -> None:
        self.raw, self.ros1 = bytes(raw), ros1
        if not ros1 and self.raw[:2] != b"\x00\x01":
            raise FastPathError("not little-endian CDR")
        self.off = 0 if ros1 else 4

    def take(self, fmt: str) -> Any:
        size = struct.calcsize(fmt)
        if not self.ros1:
            self.off += (-(self.off - 4)) % size
        vals = struct.unpack_from("<" + fmt, self.raw, self.off)
        self.off += size
        return vals[0] if len(vals) == 1 else vals

    def string(self) -> str:
        n = self.take("I")
        text = self.raw[self.off : self.off + n]
        if len(text) < n:
            raise FastPathError("string runs past the message")
        self.off += n
        return text.rstrip(b"\x00").decode("utf-8", "replace")


def _parse(raw: bytes | memoryview, ros1: bool) -> tuple[int, np.ndarray]:
    """(stamp ns, (N, 3) float64 x, y, z) of one serialized PointCloud2."""
    try:
        c = _Bytes(raw, ros1)
        if ros1:
            c.take("I")  # seq
        sec, nsec = c.take("iI" if not ros1 else "II")
        c.string()  # frame_id
        height, width = c.take("I"), c.take("I")
        fields = []
        for _ in range(c.take("I")):
            name = c.string()
            offset = c.take("I")
            datatype = c.take("B")
            count = c.take("I")
            fields.append((name, offset, datatype, count))
        big = bool(c.take("B"))
        point_step, _row_step = c.take("I"), c.take("I")
        n = c.take("I")
        data = c.raw[c.off : c.off + n]
        if len(data) < n:
            raise FastPathError("data runs past the message")
    except struct.error as err:
        raise FastPathError(f"PointCloud2: {err}") from err
    return sec * 1_000_000_000 + nsec, _xyz(fields, big, point_step, height * width, data)


def _xyz(fields: Sequence[tuple[str, int, int, int]], big: bool, point_step: int, count: int, data: bytes) -> np.ndarray:
    by_name = {f[0]: f for f in fields}
    cols = []
    for axis in "xyz":
        f = by_name.get(axis)
        if f is None or f[2] not in _FLOATS:
            raise StepTableError(f"PointCloud2: no FLOAT32/FLOAT64 field {axis!r} (fields: "
                                 f"{', '.join(x[0] for x in fields) or 'none'}): it cannot give a state")
        cols.append(f)
    if count and (point_step < max(f[1] + int(_FLOATS[f[2]][1]) for f in cols) or len(data) < count * point_step):
        raise StepTableError(f"PointCloud2: {count} points of {point_step} bytes do not fit its fields or its "
                             f"{len(data)} bytes of data")
    dt = np.dtype({"names": ["x", "y", "z"], "formats": [(">" if big else "<") + _FLOATS[f[2]] for f in cols],
                   "offsets": [f[1] for f in cols], "itemsize": max(point_step, 1)})
    pts = np.frombuffer(data, dt, count=count) if count else np.zeros(0, dt)
    return np.column_stack([pts["x"].astype(np.float64), pts["y"].astype(np.float64), pts["z"].astype(np.float64)])


def _cloud_column(clouds: list[np.ndarray]) -> np.ndarray:
    out = np.empty(len(clouds), object)
    out[:] = clouds
    return out


def point_clouds(raws: Raws, ros1: bool) -> Decoded:
    """Decode PointCloud2 messages: stamp (M,) and ``cloud`` (M,) of (N_i, 3) float64 points."""
    parsed = [_parse(r, ros1) for r in raws]
    return {"stamp": np.array([p[0] for p in parsed], np.int64), "cloud": _cloud_column([p[1] for p in parsed])}


def from_objects(msgs: Sequence[Any]) -> Decoded:
    clouds = [_xyz([(f.name, int(f.offset), int(f.datatype), int(f.count)) for f in m.fields], bool(m.is_bigendian),
                   int(m.point_step), int(m.height) * int(m.width), np.asarray(m.data, np.uint8).tobytes()) for m in msgs]
    return {"stamp": np.array([stamp_ns(m.header.stamp) for m in msgs], np.int64), "cloud": _cloud_column(clouds)}


def _param(params: Mapping[str, Any], key: str, default: float) -> float:
    value = params.get(key, default)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else default


def bin_angles(params: Mapping[str, Any]) -> np.ndarray:
    """The bins' angles (rad): the run info's ``angles_deg``, else BINS from -180 degrees."""
    deg = params.get("angles_deg")
    if isinstance(deg, list) and deg and all(isinstance(a, int | float) for a in deg):
        return np.radians(np.asarray(deg, np.float64))
    return -math.pi + np.arange(BINS) * (2 * math.pi / BINS)


def project(out: Decoded, params: Mapping[str, Any]) -> Decoded:
    """The batch's clouds as state rows (module docstring)."""
    angles = bin_angles(params)
    z_lo, z_hi = _param(params, "z_min", Z_MIN), _param(params, "z_max", Z_MAX)
    r_lo, r_hi = _param(params, "range_min", RANGE_MIN), _param(params, "range_max", RANGE_MAX)
    b = len(angles)
    wrapped = np.angle(np.exp(1j * angles))  # in (-pi, pi]
    order = np.argsort(wrapped, kind="stable")
    sorted_a = wrapped[order]
    gaps = np.diff(np.concatenate([sorted_a, sorted_a[:1] + 2 * math.pi]))
    tol = 0.5 * float(np.median(gaps)) if b > 1 else math.pi
    clouds = out.pop("cloud")
    m = len(clouds)
    sizes = np.fromiter((len(c) for c in clouds), np.int64, m)
    pts = np.concatenate(list(clouds)) if m and sizes.sum() else np.zeros((0, 3))
    row = np.repeat(np.arange(m), sizes)
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    r = np.hypot(x, y)
    keep = (z >= z_lo) & (z <= z_hi) & np.isfinite(r) & (r > 0)
    row, r, theta = row[keep], r[keep], np.arctan2(y[keep], x[keep])
    # The nearest bin angle, circularly: the neighbours in sorted order on either side.
    k = np.searchsorted(sorted_a, theta) % b
    prev = (k - 1) % b
    d_next = np.abs(np.angle(np.exp(1j * (theta - sorted_a[k]))))
    d_prev = np.abs(np.angle(np.exp(1j * (theta - sorted_a[prev]))))
    near = np.where(d_prev < d_next, prev, k)
    dist = np.minimum(d_prev, d_next)
    ok = dist <= tol + 1e-12
    flat = row[ok] * b + order[near[ok]]
    best = np.full(m * b, np.inf)
    if len(flat):
        srt = np.lexsort((r[ok], flat))
        first = np.unique(flat[srt], return_index=True)[1]
        best[flat[srt][first]] = r[ok][srt][first]
    ranges = best.reshape(m, b)
    ranges[ranges < CONTACT] = 0.0
    ranges[ranges < r_lo] = -np.inf
    inc = float(angles[-1] - angles[0]) / (b - 1) if b > 1 else 0.0
    out.update({
        "angle_min": np.full(m, float(angles[0])), "angle_max": np.full(m, float(angles[-1])),
        "angle_increment": np.full(m, inc), "range_min": np.full(m, r_lo), "range_max": np.full(m, r_hi),
        "ranges": ranges.astype(np.float32),
    })  # fmt: skip
    return out


KIND = Kind("pointcloud2", ("sensor_msgs/msg/PointCloud2",), ("sensor_msgs/PointCloud2",), point_clouds, from_objects,
            "PointCloud2", "state", order=1, state=StateSource(rows=project))
