"""Scratch space and free resources: where a command keeps what does not fit in memory.

- :func:`scratch_folder`: a private folder ``.revtool-scratch-<pid>-XXXX`` created in a
  given folder (the output's), removed when the block ends — normally, on an error, on
  Ctrl-C or SIGTERM (:mod:`revtool.core.interrupts` makes both a KeyboardInterrupt), with
  the signals held back while it is removed. Only that folder is ever removed: it is
  created fresh (``mkdtemp``), so it never holds a user's file.
- :func:`available_memory`: the memory this process may still use, in bytes: the kernel's
  ``MemAvailable`` (``/proc/meminfo``), lowered to the cgroup's limit less its use where
  the process runs in a limited cgroup (a container); ``REVTOOL_MEMORY_AVAILABLE_MB``
  overrides it (tests, or a machine where the figure misleads). None where the system
  says nothing (not Linux): the callers then skip their checks.
- :func:`available_disk`: the free bytes of a folder's file system (``shutil.disk_usage``);
  ``REVTOOL_SCRATCH_AVAILABLE_MB`` overrides it.

>>> import tempfile
>>> base = Path(tempfile.mkdtemp())
>>> with scratch_folder(base) as s:
...     s.name.startswith(".revtool-scratch-"), s.parent == base
(True, True)
>>> s.exists()
False
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from revtool.core.errors import RevtoolError
from revtool.core.interrupts import deferred

SCRATCH_PREFIX = ".revtool-scratch-"
MEMORY_ENV = "REVTOOL_MEMORY_AVAILABLE_MB"
DISK_ENV = "REVTOOL_SCRATCH_AVAILABLE_MB"
MIB = 1 << 20


def _env_mb(name: str) -> int | None:
    text = os.environ.get(name)
    if text is None or not text.strip():
        return None
    try:
        value = float(text)
    except ValueError:
        raise RevtoolError(f"{name}={text!r}: expected a number of MiB") from None
    if not (value >= 0 and math.isfinite(value) and value * MIB < 2**63):
        raise RevtoolError(f"{name}={text!r}: expected a finite number of MiB >= 0")
    return int(value * MIB)


def _meminfo_available(path: str = "/proc/meminfo") -> int | None:
    try:
        with open(path, encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_left() -> int | None:
    """The cgroup v2 limit less the current use of this process's cgroup (None: no limit)."""
    try:
        with open("/proc/self/cgroup", encoding="ascii") as fh:
            rel = next((line.split(":", 2)[2].strip() for line in fh if line.startswith("0::")), None)
        if rel is None:
            return None
        base = Path("/sys/fs/cgroup") / rel.lstrip("/")
        limit = (base / "memory.max").read_text(encoding="ascii").strip()
        if limit == "max":
            return None
        used = int((base / "memory.current").read_text(encoding="ascii").strip())
        return max(int(limit) - used, 0)
    except (OSError, ValueError, StopIteration):
        return None


def available_memory() -> tuple[int | None, str]:
    """``(bytes this process may still use, where the figure comes from)``; bytes None when unknown.

    >>> import os
    >>> os.environ["REVTOOL_MEMORY_AVAILABLE_MB"] = "512"
    >>> available_memory()
    (536870912, 'REVTOOL_MEMORY_AVAILABLE_MB')
    >>> del os.environ["REVTOOL_MEMORY_AVAILABLE_MB"]
    """
    given = _env_mb(MEMORY_ENV)
    if given is not None:
        return given, MEMORY_ENV
    avail = _meminfo_available()
    left = _cgroup_left()
    if avail is None:
        return left, "the cgroup's memory.max" if left is not None else "unknown"
    if left is not None and left < avail:
        return left, "the cgroup's memory.max"
    return avail, "MemAvailable"


def available_disk(folder: Path | str) -> tuple[int, str]:
    """``(free bytes of the file system holding folder, where the figure comes from)``."""
    given = _env_mb(DISK_ENV)
    if given is not None:
        return given, DISK_ENV
    return int(shutil.disk_usage(folder).free), "free disk space"


def mib(n: int | float) -> str:
    """``n`` bytes as MiB or GiB, for messages.

    >>> mib(3 << 20), mib(5 << 30), mib(300 << 20), mib(1 << 19)
    ('3.0 MiB', '5.0 GiB', '300 MiB', '0.5 MiB')
    """
    if n >= 1 << 30:
        return f"{n / (1 << 30):.1f} GiB"
    return f"{n / MIB:.0f} MiB" if n >= 10 * MIB else f"{n / MIB:.1f} MiB"


@contextlib.contextmanager
def scratch_folder(where: Path | str) -> Iterator[Path]:
    """A new private folder ``.revtool-scratch-<pid>-XXXX`` in the folder ``where`` (which must
    exist), removed with everything in it when the block ends, however it ends."""
    try:
        path = Path(tempfile.mkdtemp(prefix=f"{SCRATCH_PREFIX}{os.getpid()}-", dir=os.path.abspath(where)))
    except OSError as err:
        raise RevtoolError(f"{where}: cannot create a scratch folder there ({err.strerror or err})") from err
    try:
        yield path
    finally:
        with deferred():  # Ctrl-C while removing must not leave half of it
            shutil.rmtree(path, ignore_errors=True)


__all__ = ["DISK_ENV", "MEMORY_ENV", "SCRATCH_PREFIX", "available_disk", "available_memory", "mib", "scratch_folder"]
