"""Message kinds of the reading layer: one module per kind of message (docs/logs.md, 'Message kinds').

Each module of this package declares one :class:`Kind` as ``KIND``: the ROS type names it
reads (ROS 2 and ROS 1 spellings), its fast decoder of raw CDR / ROS 1 bytes (a batch at a
time, raising :class:`revtool.logs.decode.FastPathError` for anything unusual), its decoder
of rosbags' deserialized messages (the reference, and the fallback) and, for a kind that
can hold the state, a :class:`StateSource`: how a decoded batch becomes fixed-width state
rows. Both decoders return the same dict of column arrays. The modules are found by
listing the package (a new kind is a new module, nothing else to register).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

Decoded = dict[str, np.ndarray]
Raws = Sequence[bytes | memoryview]


def _same(out: Decoded, params: Mapping[str, Any]) -> Decoded:
    return out


@dataclass(frozen=True)
class StateSource:
    """How a state kind's decoded batch becomes state rows.

    ``rows(decoded, params)`` returns the batch with ``ranges`` (M, C) float32 (REP 117:
    +inf = no return, -inf = too close, NaN = invalid) and (M,) ``angle_min``,
    ``angle_max``, ``angle_increment``, ``range_min``, ``range_max`` (float64) and
    ``stamp`` (int ns); ``params`` is the run info's ``state`` object (``{}`` without one).
    ``widths``/``width_of``: a message's declared row width from its raw bytes / its
    deserialized object, for kinds whose width can change between messages (the error
    names the first message that differs); None where the width is fixed by ``rows``.
    """

    rows: Callable[[Decoded, Mapping[str, Any]], Decoded] = _same
    widths: Callable[[Raws, bool], np.ndarray] | None = None
    width_of: Callable[[Any], int] | None = None


@dataclass(frozen=True)
class Kind:
    """One kind of message (module docstring). ``types`` are what a topic's type is compared with
    (rosbags names ROS 1 types the ROS 2 way); ``of_type`` knows the ROS 1 spellings too. ``name`` keys the decoded stream (``"scan"``),
    ``label`` names it in messages (``"LaserScan"``), ``role`` says what the reader uses it
    for (``"state"``, ``"odometry"``, ``"velocity commands"``, ``"bumper"``, ``"steps"``,
    ``"object"``); ``order`` sorts the kinds of one role (the first is the conventional one)."""

    name: str
    types: tuple[str, ...]  # ROS 2 spellings, ``pkg/msg/Type`` (rosbags' names, also for ROS 1 bags)
    ros1_types: tuple[str, ...]  # ROS 1 spellings, ``pkg/Type`` (a connection's type as a ROS 1 bag writes it)
    fast: Callable[[Raws, bool], Decoded]
    objects: Callable[[Sequence[Any]], Decoded]
    label: str
    role: str
    order: int = 100
    state: StateSource | None = None


@cache
def kinds() -> tuple[Kind, ...]:
    """Every kind of the package, by role, then ``order``, then name."""
    found = []
    for mod in pkgutil.iter_modules(__path__):
        kind = getattr(importlib.import_module(f"{__name__}.{mod.name}"), "KIND", None)
        if isinstance(kind, Kind):
            found.append(kind)
    names = [k.name for k in found]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise RuntimeError(f"message kinds declared twice: {', '.join(sorted(dup))}")
    return tuple(sorted(found, key=lambda k: (k.role, k.order, k.name)))


@cache
def _by_name() -> dict[str, Kind]:
    return {k.name: k for k in kinds()}


@cache
def _by_type() -> dict[str, Kind]:
    out: dict[str, Kind] = {}
    for k in kinds():
        for ty in (*k.types, *k.ros1_types):
            out.setdefault(ty, k)
    return out


def get(name: str) -> Kind:
    """The kind called ``name`` (KeyError when there is none)."""
    return _by_name()[name]


def of_type(msgtype: str) -> Kind | None:
    """The kind that reads ``msgtype`` (``pkg/msg/Type`` or ROS 1's ``pkg/Type``), or None."""
    return _by_type().get(msgtype)


def with_role(role: str) -> tuple[Kind, ...]:
    """The kinds of one role, the conventional one first."""
    return tuple(k for k in kinds() if k.role == role)


def types_of(role: str) -> tuple[str, ...]:
    """Every type name the kinds of ``role`` read."""
    return tuple(ty for k in with_role(role) for ty in k.types)


def state_kinds() -> tuple[Kind, ...]:
    """The kinds that can hold the state (LaserScan first)."""
    return tuple(k for k in kinds() if k.state is not None)


def state_types() -> tuple[str, ...]:
    return tuple(ty for k in state_kinds() for ty in k.types)


def stamp_ns(stamp: Any) -> int:
    """A deserialized ``builtin_interfaces/Time`` (or ROS 1 time) as int ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


__all__ = ["Decoded", "Kind", "Raws", "StateSource", "get", "kinds", "of_type", "stamp_ns", "state_kinds",
           "state_types", "types_of", "with_role"]
