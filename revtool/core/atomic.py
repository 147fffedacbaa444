"""Atomic output of one file: write to a temporary, then move into place.

No command ever leaves a half-written file at a final path, and no existing file is
replaced unless the caller passes ``force=True``. A command's whole set of outputs goes
through :class:`revtool.core.outputs.Outputs`; these helpers are that mechanism for one file.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from revtool.core.errors import RevtoolError


def check_writable(path: Path | str, *, force: bool) -> None:
    """Raise unless the file ``path`` may be written: the checks of :class:`revtool.core.outputs.Outputs`
    (not the working directory, not an existing file without ``force``, a writable folder)."""
    from revtool.core.outputs import Outputs

    Outputs("write", files=[path], force=force)


@contextlib.contextmanager
def atomic_path(path: Path | str, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path for the file ``path``; on success move it onto ``path``.

    One file written through :class:`revtool.core.outputs.Outputs` (its rules: never the working
    directory, an exclusive claim, no existing file replaced without ``force``). The
    temporary has ``path``'s name, inside a private staging folder beside it, so writers
    that look at the extension behave. On any exception the temporary is removed and
    ``path`` is untouched.
    """
    from revtool.core.outputs import Outputs

    with Outputs("write", files=[path], force=force) as outs:
        tmp = outs.file(path)
        yield tmp
        if not tmp.exists():
            raise RevtoolError(f"{path}: nothing was written")


def write_bytes(path: Path | str, data: bytes, *, force: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path, force=force) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: Path | str, text: str, *, force: bool = False) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"), force=force)


__all__ = ["atomic_path", "check_writable", "write_bytes", "write_text"]
