"""irobot_create_msgs/HazardDetectionVector: the iRobot Create 3 / TurtleBot 4 bumper (ROS 2 only)."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from revtool.logs.decode import FastPathError
from revtool.logs.kinds import Decoded, Kind, Raws, stamp_ns

# HazardDetection types that mean the robot ran into something (irobot_create_msgs).
HAZARD_HIT_TYPES = (1, 3)  # BUMP, STALL


def hazards(raws: Raws, ros1: bool) -> Decoded:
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


def from_objects(msgs: Sequence[Any]) -> Decoded:
    return {
        "stamp": np.array([stamp_ns(x.header.stamp) for x in msgs], np.int64),
        "count": np.array([len(x.detections) for x in msgs], np.int64),
        "hit": np.array([any(d.type in HAZARD_HIT_TYPES for d in x.detections) for x in msgs], bool),
    }


KIND = Kind("hazard", ("irobot_create_msgs/msg/HazardDetectionVector",), (), hazards, from_objects, "HazardDetectionVector",
            "bumper", order=0)
