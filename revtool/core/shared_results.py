"""Worker results through shared memory: large arrays skip the pipe back to the parent.

A loky worker sends its result to the parent through a pipe: pickled, written 64 KiB at a
time while the parent reads it, unpickled into new arrays. A step table of a 20 000-step
log is about 5 MB, and while the parent reads it the worker waits (on 2 cores, for a core).
Here a worker's result whose numpy arrays take at least :data:`SHIP_BYTES` is pickled with
its arrays out of band (pickle protocol 5): the arrays go into one file of the parent's
private folder in ``/dev/shm`` (tmpfs: memory, no disk), the worker returns only the small
pickle and the file's name, and the parent maps the file (copy on write) and unpickles the
arrays onto the mapping, without copying them; the file is unlinked as soon as it is
mapped. The value is the same, array for array (tests/test_shared_results.py).

The folder (``revtool-<pid>-...``, mode 0700) is removed when the pool's work ends, however
it ends (an error, Ctrl-C); the callers stop the workers before that. Where ``/dev/shm`` is
missing or full, or a result is small, it goes through the pipe as before. Only this
process's own workers write there: the pickles are theirs (never a user's file).
"""

from __future__ import annotations

import contextlib
import dataclasses
import mmap
import os
import pickle
import shutil
import tempfile
from collections.abc import Iterator
from typing import Any

import numpy as np

from revtool.core.errors import RevtoolError

#: Results whose arrays take fewer bytes than this go through the pipe.
SHIP_BYTES = 1 << 20
SHARED_MEMORY = "/dev/shm"


@dataclasses.dataclass(frozen=True)
class Shipped:
    """A worker's result waiting in ``path``: its pickle without the arrays, and the sizes of
    the arrays' buffers, stored one after the other in the file."""

    head: bytes
    sizes: tuple[int, ...]
    path: str


def _array_bytes(value: Any) -> int:
    """The bytes of the numpy arrays among a dataclass's fields (0 for anything else)."""
    if not dataclasses.is_dataclass(value) or isinstance(value, type):
        return 0
    return sum(v.nbytes for v in (getattr(value, f.name) for f in dataclasses.fields(value)) if isinstance(v, np.ndarray))


@contextlib.contextmanager
def results_folder() -> Iterator[str | None]:
    """A private folder in ``/dev/shm`` for the workers' results of one pool's work (None where
    there is no writable ``/dev/shm``); removed, with whatever is left in it, when the block ends."""
    folder = None
    if os.path.isdir(SHARED_MEMORY) and os.access(SHARED_MEMORY, os.W_OK):
        with contextlib.suppress(OSError):
            folder = tempfile.mkdtemp(prefix=f"revtool-{os.getpid()}-", dir=SHARED_MEMORY)
    try:
        yield folder
    finally:
        if folder is not None:
            for _ in range(3):  # a worker being stopped may still add a file while it goes
                shutil.rmtree(folder, ignore_errors=True)
                if not os.path.exists(folder):
                    break


def ship(value: Any, folder: str | None) -> Any:
    """In a worker: ``value``, or a :class:`Shipped` whose arrays wait in ``folder``."""
    if folder is None or _array_bytes(value) < SHIP_BYTES:
        return value
    buffers: list[pickle.PickleBuffer] = []
    head = pickle.dumps(value, protocol=5, buffer_callback=buffers.append)
    raws = [b.raw() for b in buffers]
    try:
        fd, path = tempfile.mkstemp(dir=folder, suffix=".result")
    except OSError:  # the folder is gone: the work is being stopped
        return value
    try:
        with os.fdopen(fd, "wb") as fh:
            for raw in raws:
                fh.write(raw)
    except OSError:  # /dev/shm is full: through the pipe
        with contextlib.suppress(OSError):
            os.unlink(path)
        return value
    return Shipped(head, tuple(r.nbytes for r in raws), path)


def receive(value: Any) -> Any:
    """In the parent: the value a worker's :func:`ship` stands for (anything else as it is)."""
    if not isinstance(value, Shipped):
        return value
    try:
        with open(value.path, "rb") as fh:
            mem: Any = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_COPY) if sum(value.sizes) else b""
    except OSError as err:  # removed from /dev/shm meanwhile, by someone else
        raise RevtoolError(f"{value.path}: a worker's result is gone ({err.strerror or err})") from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(value.path)
    view = memoryview(mem)
    buffers, offset = [], 0
    for size in value.sizes:
        buffers.append(view[offset : offset + size])
        offset += size
    return pickle.loads(value.head, buffers=buffers)


__all__ = ["SHARED_MEMORY", "SHIP_BYTES", "Shipped", "receive", "results_folder", "ship"]
