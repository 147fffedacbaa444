"""Atomic output: write to a temporary sibling, then rename into place.

No command ever leaves a half-written file at a final path, and no existing file is
replaced unless the caller passes ``force=True``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from revtool.errors import OutputExistsError, RevtoolError


def check_writable(path: Path, *, force: bool) -> None:
    """Raise if ``path`` exists and ``force`` is false, or if its folder cannot be created."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path}: already exists (use --force to overwrite)")
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise RevtoolError(f"{parent}: not a directory")


@contextlib.contextmanager
def atomic_path(path: Path | str, *, force: bool = False, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    The temporary keeps ``path``'s suffix (or ``suffix``) so writers that look at the
    extension behave. On any exception the temporary is removed and ``path`` is untouched.
    Works for files and for directories (the temporary is then a directory).
    """
    path = Path(path)
    check_writable(path, force=force)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RevtoolError(f"{path.parent}: cannot create directory ({err.strerror})") from err
    sfx = path.suffix if suffix is None else suffix
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".part{sfx}", dir=path.parent)
    os.close(fd)
    os.unlink(tmp_name)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise RevtoolError(f"{path}: nothing was written")
        if path.exists():
            if not force:
                raise OutputExistsError(f"{path}: already exists (use --force to overwrite)")
            if path.is_dir() and not tmp.is_dir():
                shutil.rmtree(path)
        if tmp.is_dir() and path.is_dir():
            shutil.rmtree(path)
        os.replace(tmp, path)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise


def write_bytes(path: Path | str, data: bytes, *, force: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path, force=force) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: Path | str, text: str, *, force: bool = False) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"), force=force)


__all__ = ["atomic_path", "check_writable", "write_bytes", "write_text"]
