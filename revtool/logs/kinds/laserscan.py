"""sensor_msgs/LaserScan: the conventional state source (its ranges are the state rows)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from revtool.logs.decode import Cursor, FastPathError
from revtool.logs.kinds import Decoded, Kind, Raws, StateSource, stamp_ns


def laser_scans(raws: Raws, ros1: bool) -> Decoded:
    """Decode LaserScan messages: stamp, geometry fields (M,) and ranges (M, beams) float32.

    Raises :class:`FastPathError` also when the beam count differs between messages of
    the batch (the caller then finds the first differing message with :func:`beam_counts`).
    """
    c = Cursor(raws, ros1)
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


def beam_counts(raws: Raws, ros1: bool) -> np.ndarray:
    """(M,) beam count of each LaserScan message."""
    c = Cursor(raws, ros1)
    c.header()
    c.take("<f4", 7)
    return c.scalar("<u4").astype(np.int64)


def from_objects(msgs: Sequence[Any]) -> Decoded:
    counts = {len(x.ranges) for x in msgs}
    if len(counts) > 1:
        raise FastPathError("beam count changes")
    beams = counts.pop() if counts else 0
    return {
        "stamp": np.array([stamp_ns(x.header.stamp) for x in msgs], np.int64),
        "angle_min": np.array([x.angle_min for x in msgs], np.float64),
        "angle_max": np.array([x.angle_max for x in msgs], np.float64),
        "angle_increment": np.array([x.angle_increment for x in msgs], np.float64),
        "range_min": np.array([x.range_min for x in msgs], np.float64),
        "range_max": np.array([x.range_max for x in msgs], np.float64),
        "ranges": np.array([np.asarray(x.ranges, np.float32) for x in msgs], np.float32).reshape(len(msgs), beams),
    }


KIND = Kind("scan", ("sensor_msgs/msg/LaserScan",), ("sensor_msgs/LaserScan",), laser_scans, from_objects, "LaserScan", "state", order=0,
            state=StateSource(widths=beam_counts, width_of=lambda msg: len(msg.ranges)))
