"""Putting a finished file in place without clobbering anyone (revtool's outputs and the simulator's run writer).

A writer fills a temporary that is unique to its process and then *publishes* it: with
``os.link``, which fails if the final name exists (so a file another process finished
meanwhile is never replaced), or with ``os.replace`` when the caller was told to overwrite.
revtool's output mechanism (revtool/core/outputs.py) and sim_logger's run writer use the same
function, so there is one definition of "no clobber" for both packages (this module imports
only the standard library: it is one of the two revtool modules sim_logger may import).

Only regular files (and symbolic links that are dangling or point to a regular file: the
link is replaced, never its target) are ever renamed over. What :func:`target_kind` calls
``"through"`` — an existing character device or FIFO (``/dev/null``, a named pipe, a
terminal), also reached through a symbolic link, and an open descriptor's link
(``/dev/stdout``, ``/dev/fd/N``, ``/proc/PID/fd/N``) whatever it refers to — is *written
through*: opened ``O_WRONLY | O_APPEND`` without ``O_CREAT`` and the finished bytes copied
into it, so nothing is created or replaced (no ``force`` needed). A directory, a symbolic
link to one, a block device, a socket or any other kind of file is never written:
:class:`NotWritableError`, with or without ``force``.
"""

from __future__ import annotations

import errno
import os
import re
import stat
from pathlib import Path

# Filesystems without hard links answer os.link with one of these.
_NO_LINKS = (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV, errno.EMLINK)

# The folder of a process's open descriptors, as os.path.realpath spells it (/dev/fd -> /proc/PID/fd).
_FD_DIR = re.compile(r"/proc/(?:self|thread-self|\d+)(?:/task/\d+)?/fd")

#: The kinds of :func:`target_kind` that are written through, never replaced.
THROUGH = "through"


class NotWritableError(OSError):
    """A path revtool never writes or replaces (a directory, a link to one, a block device, a socket...)."""


def is_descriptor_link(path: str | Path) -> bool:
    """``path`` is, or leads through symbolic links to, an open descriptor's entry
    (``/dev/stdout``, ``/dev/fd/1``, ``/proc/self/fd/1``): a descriptor, not a name to replace."""
    p = os.path.abspath(path)
    for _ in range(40):  # the kernel's own limit on symbolic links in a row
        parent = os.path.realpath(os.path.dirname(p))
        if _FD_DIR.fullmatch(parent):
            return True
        full = os.path.join(parent, os.path.basename(p))
        if not os.path.islink(full):
            return False
        p = os.path.normpath(os.path.join(parent, os.readlink(full)))
    return False


def target_kind(path: str | Path) -> str:
    """What is at ``path``, as far as writing it goes.

    ``"missing"``; ``"file"`` (a regular file, or a symbolic link that dangles or points to a
    regular file); ``"dir"``; ``"link-dir"`` (a symbolic link to a directory); ``"through"``
    (written through, see the module docstring); otherwise the kind of a file that is never
    written: ``"block device"``, ``"socket"``, ``"special file"``.
    """
    p = os.fspath(path)
    try:
        lst = os.lstat(p)
    except OSError:  # nothing there (or an unsearchable folder: writing there fails with its own message)
        return "missing"
    try:
        st = os.stat(p)
    except OSError:
        return "file"  # a dangling link (or a loop): a name, replaced like a regular file
    mode = st.st_mode
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return THROUGH
    if stat.S_ISREG(mode):
        return THROUGH if stat.S_ISLNK(lst.st_mode) and is_descriptor_link(p) else "file"
    if stat.S_ISDIR(mode):
        return "link-dir" if stat.S_ISLNK(lst.st_mode) else "dir"
    if stat.S_ISBLK(mode):
        return "block device"
    if stat.S_ISSOCK(mode):
        return "socket"
    return "special file"


def refusal(path: str | Path, kind: str) -> str | None:
    """Why ``path`` (of :func:`target_kind` ``kind``) may never be written as a file; ``None`` if it may."""
    if kind == "dir":
        return f"{path}: is a directory; name a file to write"
    if kind == "link-dir":
        return f"{path}: is a symbolic link to a directory; name a file to write (the link is never replaced)"
    if kind not in ("missing", "file", THROUGH):
        return (f"{path}: is a {kind}; only regular files are written, and character devices and FIFOs "
                "written through — name another output")
    return None


def write_through(part: str | Path, final: str | Path) -> None:
    """Copy the finished file ``part`` into the existing character device, FIFO or descriptor
    ``final`` (a FIFO waits for its reader); ``part`` is left for the caller.

    Opened without ``O_CREAT``: a ``final`` that vanished is an error, never a new file.
    """
    fd = os.open(final, os.O_WRONLY | os.O_APPEND | os.O_NOCTTY | os.O_CLOEXEC)
    try:
        mode = os.fstat(fd).st_mode
        if not (stat.S_ISCHR(mode) or stat.S_ISFIFO(mode) or (stat.S_ISREG(mode) and is_descriptor_link(final))):
            raise NotWritableError(errno.EINVAL, "no longer a character device, FIFO or descriptor", str(final))
        with open(part, "rb") as src:
            while chunk := src.read(1 << 20):
                view = memoryview(chunk)
                while view:
                    view = view[os.write(fd, view):]
    finally:
        os.close(fd)


def publish(part: str | Path, final: str | Path, *, force: bool = False, through: bool = True) -> None:
    """Move the finished file ``part`` onto ``final``.

    ``force``: ``os.replace`` (an existing ``final`` is replaced atomically). Otherwise
    ``os.link`` then remove ``part``; raises :class:`FileExistsError` (``part`` left for the
    caller to remove) when ``final`` exists. Without hard links: check, then rename.
    A ``final`` that is written through (a character device, FIFO, ``/dev/stdout``) gets
    ``part``'s bytes and ``part`` is removed — unless ``through`` is false, then it is a
    :class:`NotWritableError` like a directory, block device or socket always is.
    """
    kind = target_kind(final)
    if kind == THROUGH and through:
        write_through(part, final)
        os.unlink(part)
        return
    why = refusal(final, kind) if kind != THROUGH else f"{final}: became a character device or FIFO meanwhile"
    if why is not None:
        raise NotWritableError(errno.EEXIST if kind == THROUGH else errno.EINVAL, why, str(final))
    if force:
        os.replace(part, final)
        return
    try:
        os.link(part, final, follow_symlinks=False)
    except FileExistsError:
        raise
    except OSError as err:
        if err.errno not in _NO_LINKS:
            raise
        if os.path.lexists(final):
            raise FileExistsError(errno.EEXIST, "File exists", str(final)) from None
        os.rename(part, final)
        return
    os.unlink(part)


__all__ = ["THROUGH", "NotWritableError", "is_descriptor_link", "publish", "refusal", "target_kind", "write_through"]
