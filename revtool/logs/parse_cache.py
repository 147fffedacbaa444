"""rosbags' per-file parsing of message definitions and QoS profiles, done once per text.

Opening a log with ``AnyReader`` parses every connection's message definition (rosbags'
PEG parser) and, in ROS 2 bags and MCAP files, its QoS profiles (a YAML document per
channel, read with ruamel.yaml). Logs of one robot carry the same texts, file after file:
on the simulator's 8-channel logs, about a sixth of the CPU of reading a 20 000-step log
(``benchmarks/bench_read_many.py --parse-cache`` times both). :func:`install` puts memoized versions
of those parsers where rosbags looks them up: each distinct text is parsed once per process
and every later file gets a copy of the result. Nothing else changes: a text that fails to
parse is not cached (it raises again, the same error, for every file), definitions are keyed
by their whole text (two bags that define one type name differently each get their own), and
the results are rebuilt per call (a dict copy, a new list of rosbags' immutable ``Qos``
tuples), so one reader cannot change what the next one gets.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from typing import Any

import rosbags.highlevel.anyreader as _anyreader
from rosbags.typesys import get_types_from_idl as _idl
from rosbags.typesys import get_types_from_msg as _msg

CACHE_SIZE = 512
"""Distinct texts kept, per parser (a message definition is a few KB)."""


@functools.lru_cache(maxsize=CACHE_SIZE)
def _msg_types(text: str, name: str) -> Any:
    return _msg(text, name)


@functools.lru_cache(maxsize=CACHE_SIZE)
def _idl_types(text: str) -> Any:
    return _idl(text)


def types_from_msg(text: str, name: str) -> Any:
    """``rosbags.typesys.msg.get_types_from_msg``, parsed once per (text, name)."""
    return dict(_msg_types(text, name))


def types_from_idl(text: str) -> Any:
    """``rosbags.typesys.idl.get_types_from_idl``, parsed once per text."""
    return dict(_idl_types(text))


def _memoized_qos(parse_qos: Callable[[Any], Any]) -> Callable[[Any], Any]:
    cached = functools.lru_cache(maxsize=CACHE_SIZE)(lambda text: tuple(parse_qos(text)))

    def qos(dcts: Any) -> Any:
        return list(cached(dcts)) if isinstance(dcts, str) else parse_qos(dcts)

    qos.cache_info = cached.cache_info  # type: ignore[attr-defined]
    return qos


def _qos_modules() -> list[Any]:
    """The rosbags modules that call ``parse_qos`` on a file's YAML text."""
    import importlib

    modules = []
    for name in ("rosbags.rosbag2.storage_mcap", "rosbags.rosbag2.storage_sqlite3", "rosbags.rosbag2.reader"):
        try:
            module = importlib.import_module(name)
        except ImportError:  # pragma: no cover - a rosbags without that storage plugin
            continue
        if callable(getattr(module, "parse_qos", None)):
            modules.append(module)
    return modules


_REPLACED: list[tuple[Any, str, Any, Any]] = []
"""(module, name, rosbags' function, the memoized one) for each name :func:`install` replaced."""


def install() -> None:
    """Put the memoized parsers in place (once; later calls do nothing)."""
    if _REPLACED:
        return
    memoized = [(_anyreader, "get_types_from_msg", types_from_msg), (_anyreader, "get_types_from_idl", types_from_idl)]
    memoized += [(module, "parse_qos", _memoized_qos(module.parse_qos)) for module in _qos_modules()]
    for module, name, fn in memoized:
        _REPLACED.append((module, name, getattr(module, name), fn))
        setattr(module, name, fn)


@contextlib.contextmanager
def rosbags_own() -> Iterator[None]:
    """rosbags' own parsers back in place for the block (``benchmarks/bench_read_many.py --parse-cache`` times
    reading with and without the cache in one run)."""
    for module, name, original, _ in _REPLACED:
        setattr(module, name, original)
    try:
        yield
    finally:
        for module, name, _, fn in _REPLACED:
            setattr(module, name, fn)


def cache_info() -> dict[str, Any]:
    """Hits and misses of each memoized parser (for tests and benchmarks)."""
    info: dict[str, Any] = {"msg": _msg_types.cache_info(), "idl": _idl_types.cache_info()}
    for module in _qos_modules():
        if hasattr(module.parse_qos, "cache_info"):
            info[f"qos:{module.__name__.rsplit('.', 1)[-1]}"] = module.parse_qos.cache_info()
    return info


__all__ = ["CACHE_SIZE", "cache_info", "install", "rosbags_own", "types_from_idl", "types_from_msg"]
