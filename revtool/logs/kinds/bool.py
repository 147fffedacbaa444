"""std_msgs/Bool: a bumper that says only whether it is pressed (``bumper_topic``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from revtool.logs.decode import Cursor
from revtool.logs.kinds import Decoded, Kind, Raws


def bools(raws: Raws, ros1: bool) -> Decoded:
    """Decode std_msgs/Bool: hit (data)."""
    c = Cursor(raws, ros1)
    data = c.take("u1", 1)
    c.done(exact=False)
    return {"hit": data[:, 0] != 0}


def from_objects(msgs: Sequence[Any]) -> Decoded:
    return {"hit": np.array([bool(x.data) for x in msgs], bool)}


# Only where the topic map names it (bumper_topic): a Bool topic is no bumper by its type.
KIND = Kind("bool", ("std_msgs/msg/Bool",), ("std_msgs/Bool",), bools, from_objects, "Bool", "bumper", order=1)
