"""geometry_msgs/PointStamped: the simulator's object position (``/revtool/object``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from revtool.logs.decode import Cursor
from revtool.logs.kinds import Decoded, Kind, Raws, stamp_ns


def points(raws: Raws, ros1: bool) -> Decoded:
    """Decode geometry_msgs/PointStamped: stamp, x, y (M,)."""
    c = Cursor(raws, ros1)
    stamp = c.header()
    xyz = c.take("<f8", 3)
    c.done()
    return {"stamp": stamp, "x": xyz[:, 0].copy(), "y": xyz[:, 1].copy()}


def from_objects(msgs: Sequence[Any]) -> Decoded:
    return {
        "stamp": np.array([stamp_ns(x.header.stamp) for x in msgs], np.int64),
        "x": np.array([x.point.x for x in msgs], np.float64),
        "y": np.array([x.point.y for x in msgs], np.float64),
    }


KIND = Kind("point", ("geometry_msgs/msg/PointStamped",), ("geometry_msgs/PointStamped",), points, from_objects, "PointStamped", "object")
