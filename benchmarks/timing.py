"""Timing helpers shared by the benchmark scripts (imported as ``timing``: the scripts'
folder is first on ``sys.path`` when one of them runs)."""

from __future__ import annotations

import collections
import contextlib
import time
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def timed_parts(parts: list[tuple[Any, str, str]], clock: Any = time.process_time) -> Iterator[collections.Counter[str]]:
    """Within the block, each ``(owner, attribute, key)`` method adds the seconds of ``clock``
    (CPU time by default) its calls take to ``spent[key]`` (the Counter yielded): the parts of
    a run timed where it calls them. The originals are put back when the block ends."""
    spent: collections.Counter[str] = collections.Counter()
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in parts]
    for (owner, name, fn), (_, _, key) in zip(originals, parts, strict=True):

        def timed(*a: Any, _fn: Any = fn, _key: str = key, **k: Any) -> Any:
            c = clock()
            try:
                return _fn(*a, **k)
            finally:
                spent[_key] += clock() - c

        setattr(owner, name, timed)
    try:
        yield spent
    finally:
        for owner, name, fn in originals:
            setattr(owner, name, fn)
