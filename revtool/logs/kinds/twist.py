"""geometry_msgs/Twist (and TwistStamped): velocity commands, v = linear.x, w = angular.z."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from revtool.logs.decode import Cursor
from revtool.logs.kinds import Decoded, Kind, Raws


def twists(raws: Raws, ros1: bool) -> Decoded:
    """Decode geometry_msgs/Twist: v (linear.x), w (angular.z) (M,). A TwistStamped (header
    first) does not fit the layout: FastPathError, and the deserializer reads it."""
    c = Cursor(raws, ros1)
    vals = c.take("<f8", 6)
    c.done()
    return {"v": vals[:, 0].copy(), "w": vals[:, 5].copy()}


def from_objects(msgs: Sequence[Any]) -> Decoded:
    tw = [x.twist if hasattr(x, "twist") else x for x in msgs]  # TwistStamped too
    return {"v": np.array([t.linear.x for t in tw], np.float64), "w": np.array([t.angular.z for t in tw], np.float64)}


KIND = Kind("twist", ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"), ("geometry_msgs/Twist", "geometry_msgs/TwistStamped"), twists, from_objects, "Twist",
            "velocity commands")
