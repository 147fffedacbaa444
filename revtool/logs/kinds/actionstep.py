"""revtool_msgs/ActionStep: one step of a revtool log (fields of sim_logger/msg/.../ActionStep.msg)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from revtool.logs.decode import Cursor
from revtool.logs.kinds import Decoded, Kind, Raws, stamp_ns


def action_steps(raws: Raws, ros1: bool) -> Decoded:
    """Decode revtool_msgs/ActionStep."""
    c = Cursor(raws, ros1)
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


def from_objects(msgs: Sequence[Any]) -> Decoded:
    m = len(msgs)
    return {
        "end": np.array([stamp_ns(x.header.stamp) for x in msgs], np.int64),
        "start": np.array([stamp_ns(x.start) for x in msgs], np.int64),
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


KIND = Kind("action", ("revtool_msgs/msg/ActionStep",), ("revtool_msgs/ActionStep",), action_steps, from_objects, "ActionStep", "steps")
