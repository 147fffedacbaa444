"""Opening logs: the one place revtool touches rosbags' ``AnyReader``.

Accepted: a single ``.mcap`` file, a ROS 2 bag directory (``metadata.yaml`` with
``.db3`` or ``.mcap`` storage), a single ``.db3`` file, a ROS 1 ``.bag`` (format 2.0).
Bags without embedded message definitions are read with rosbags' bundled typestore of
``ros_distro`` (default humble). Every failure of the underlying readers — rosbags'
errors, but also the ``AssertionError``/``struct.error``/``KeyError`` a damaged file can
provoke inside them — becomes a :class:`revtool.core.errors.LogError` naming the file.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from revtool.core.errors import LogError, RevtoolError
from revtool.logs import parse_cache, precheck

parse_cache.install()  # each message definition and QoS text parsed once per process, not per file

ROS1_MAGIC = b"#ROSBAG V2.0"
MCAP_MAGIC = b"\x89MCAP0\r\n"


def typestore_for(distro: str) -> Any:
    """rosbags' bundled typestore of a ROS distribution name (``humble``, ``noetic``, ...)."""
    name = "ROS1_NOETIC" if distro == "noetic" else f"ROS2_{distro.upper()}"
    try:
        return get_typestore(Stores[name])
    except KeyError:
        raise LogError(f"unknown ROS distribution {distro!r}") from None


def detect_format(path: Path) -> str:
    """'mcap', 'rosbag2-sqlite3', 'rosbag2-mcap', 'rosbag1'; LogError for anything else.

    >>> import tempfile, pathlib, sim_logger
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "k.mcap"
    >>> _ = sim_logger.run("khepera-triangle-v1", "pairs", 20, 1, log)  # a 20-step simulator log
    >>> detect_format(log)
    'mcap'
    """
    if not path.exists():
        raise LogError(f"{path}: no such file or directory")
    if path.is_dir():
        entries = sorted(p.name for p in path.iterdir())
        if not entries:
            raise LogError(f"{path}: empty directory, expected a ROS 2 bag directory (metadata.yaml + .db3/.mcap)")
        if "metadata.yaml" not in entries:
            raise LogError(f"{path}: not a ROS 2 bag directory (no metadata.yaml; found {', '.join(entries[:5])})")
        suffixes = {Path(e).suffix for e in entries}
        if ".db3" in suffixes:
            return "rosbag2-sqlite3"
        if ".mcap" in suffixes:
            return "rosbag2-mcap"
        raise LogError(f"{path}: ROS 2 bag directory without .db3 or .mcap storage files")
    try:
        with path.open("rb") as fh:
            head = fh.read(16)
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror})") from err
    if not head:
        raise LogError(f"{path}: empty file")
    if head.startswith(b"#ROSRECORD V1.") or head.startswith(b"#ROSBAG V1."):
        version = head[1:].split(b"\n", 1)[0].decode("ascii", "replace")
        raise LogError(
            f"{path}: {version} is the pre-2.0 ROS 1 bag format (rosrecord v1.x), which rosbags cannot read; "
            "convert it to bag format 2.0 with ROS 1's rosbag first (e.g. `rosbag filter old.bag new.bag True`)"
        )
    if head.startswith(b"#ROSBAG"):
        if not head.startswith(ROS1_MAGIC):
            raise LogError(f"{path}: unsupported ROS 1 bag version {head[:13]!r} (only 2.0 is supported)")
        return "rosbag1"
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(b"SQLite format 3"):
        return "rosbag2-sqlite3"
    kind = "text" if all(32 <= b < 127 or b in (9, 10, 13) for b in head) else "binary"
    raise LogError(f"{path}: not a log: {kind} file that is neither MCAP, a ROS 1 bag nor a ROS 2 bag (starts with {head[:8]!r})")


def _reader_path(path: Path, fmt: str) -> Path:
    # rosbags picks its storage plugin by suffix; an MCAP or ROS 1 bag with another
    # name would be refused, so hand it a path it recognises.
    if fmt == "mcap" and path.suffix != ".mcap":
        raise LogError(f"{path}: an MCAP file must be named *.mcap to be read")
    if fmt == "rosbag1" and path.suffix != ".bag":
        raise LogError(f"{path}: a ROS 1 bag must be named *.bag to be read")
    return path


def wrap(path: Path, err: BaseException, during: str = "reading") -> LogError:
    """A LogError naming ``path`` for an exception raised by rosbags or a damaged file."""
    msg = " ".join(str(a) for a in getattr(err, "args", ()) if a is not None).strip()
    if isinstance(err, AssertionError):
        msg = "AssertionError inside rosbags' reader: its index or chunk records are inconsistent"
    elif isinstance(err, KeyError):  # a bare key name says nothing: say what it is
        msg = f"a record lacks the field {msg!r} (KeyError inside rosbags' reader)"
    elif isinstance(err, MemoryError):
        msg = "MemoryError: a length or size field declares more than this machine can hold (damaged, or far too large)"
    elif not msg:
        msg = type(err).__name__
    msg = " ".join(msg.split())  # one line: rosbags quotes whole message definitions
    if len(msg) > 240:
        msg = msg[:240] + " ..."
    if "magic" in msg.lower():
        return LogError(f"{path}: damaged or not a valid bag while {during} ({msg})")
    return LogError(f"{path}: damaged, truncated or unreadable while {during} ({msg})")


@contextlib.contextmanager
def open_log(path: Path | str, ros_distro: str = "humble") -> Iterator[tuple[AnyReader, str]]:
    """Open one log with ``AnyReader``; yield ``(reader, format)``.

    Exceptions escaping the block from rosbags are wrapped too (reading messages
    can fail late, e.g. on a truncated chunk).

    >>> import tempfile, pathlib, sim_logger
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "k.mcap"
    >>> _ = sim_logger.run("khepera-triangle-v1", "pairs", 20, 1, log)  # a 20-step simulator log
    >>> with open_log(log) as (reader, fmt):
    ...     topics = sorted(c.topic for c in reader.connections)
    >>> fmt, topics[-2:]
    ('mcap', ['/tf', '/tf_static'])
    """
    path = Path(path)
    fmt = detect_format(path)
    rpath = _reader_path(path, fmt)
    store = typestore_for(ros_distro)
    # Record lengths, declared chunk sizes and the MCAP summary CRC before rosbags reads what
    # they declare (a damaged length field would ask for petabytes: revtool.logs.precheck).
    precheck.check_structure(path, fmt)
    try:
        reader = AnyReader([rpath], default_typestore=store)
        reader.open()
    except RevtoolError:
        raise
    except Exception as err:  # a damaged file can raise anything inside rosbags
        why = precheck.explain_open_error(path, fmt, err)
        if why is not None:
            raise LogError(f"{path}: damaged or unreadable while opening: {why}") from err
        raise wrap(path, err, "opening") from err
    try:
        yield reader, fmt
    except (RevtoolError, TypeError, AttributeError, NameError):
        raise  # ours, or a bug: not the file's fault
    except MemoryError as err:  # too large for this machine: say so, never "damaged"
        raise LogError(f"{path}: out of memory while reading (the log, or what the settings ask of it, "
                       "is too large for this machine)") from err
    except Exception as err:
        why = precheck.explain_open_error(path, fmt, err)
        if why is not None:
            raise LogError(f"{path}: damaged or unreadable: {why}") from err
        raise wrap(path, err) from err
    finally:
        with contextlib.suppress(Exception):
            reader.close()


__all__ = ["detect_format", "open_log", "typestore_for", "wrap"]
