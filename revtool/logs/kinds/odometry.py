"""nav_msgs/Odometry: the pose (x, y, yaw) of the odometry or the simulator's ground truth."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from revtool.logs.decode import Cursor
from revtool.logs.kinds import Decoded, Kind, Raws, stamp_ns


def quaternion_yaw(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yaw of quaternions and their norms. The yaw formula is invariant to the quaternion's
    scale (a non-normalised quaternion gives its rotation's yaw); a zero quaternion has no
    rotation at all (yaw 0, norm 0), which the segmentation refuses to read as one."""
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz)
    return yaw, np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)


def odometry(raws: Raws, ros1: bool) -> Decoded:
    """Decode nav_msgs/Odometry: stamp, x, y, yaw, qnorm (M,) (see :func:`quaternion_yaw`)."""
    c = Cursor(raws, ros1)
    stamp = c.header()
    c.skip_string()  # child_frame_id
    pose = c.take("<f8", 7)
    c.take("<f8", 36)
    c.take("<f8", 6)
    c.take("<f8", 36)
    c.done()
    yaw, qnorm = quaternion_yaw(pose[:, 3], pose[:, 4], pose[:, 5], pose[:, 6])
    return {"stamp": stamp, "x": pose[:, 0].copy(), "y": pose[:, 1].copy(), "yaw": yaw, "qnorm": qnorm}


def from_objects(msgs: Sequence[Any]) -> Decoded:
    m = len(msgs)
    q = np.array([[o.x, o.y, o.z, o.w] for o in (x.pose.pose.orientation for x in msgs)], np.float64).reshape(m, 4)
    yaw, qnorm = quaternion_yaw(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    return {
        "stamp": np.array([stamp_ns(x.header.stamp) for x in msgs], np.int64),
        "x": np.array([x.pose.pose.position.x for x in msgs], np.float64),
        "y": np.array([x.pose.pose.position.y for x in msgs], np.float64),
        "yaw": yaw,
        "qnorm": qnorm,
    }


KIND = Kind("odom", ("nav_msgs/msg/Odometry",), ("nav_msgs/Odometry",), odometry, from_objects, "Odometry", "odometry")
