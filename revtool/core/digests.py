"""Small numpy-free helpers of every file format revtool reads or writes: a file's SHA-256,
strict JSON, and the ``{"format": name, "version": N}`` check (model files, exports,
reverse-pair tables, log run info). :mod:`revtool.files.modelfile` re-exports them."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from revtool.core.errors import ModelFileError, RevtoolError

MAX_JSON_DEPTH = 32


def sha256_file(path: Path | str, chunk: int = 1 << 20) -> str:
    """SHA-256 hex digest of a file (or of every file in a directory, in sorted order)."""
    path = Path(path)
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        with f.open("rb") as fh:
            while block := fh.read(chunk):
                h.update(block)
    return h.hexdigest()


# -- JSON ---------------------------------------------------------------------------------


def _no_constant(name: str) -> Any:
    raise ValueError(f"non-finite number {name} (JSON has none; revtool never writes one)")


def _depth(obj: Any) -> int:
    """Nesting depth of a parsed JSON value, without recursion."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        value, d = stack.pop()
        deepest = max(deepest, d)
        if isinstance(value, dict):
            stack.extend((v, d + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, d + 1) for v in value)
    return deepest


def parse_json(data: bytes | str, source: str, what: str, error: type[RevtoolError] = ModelFileError) -> Any:
    """Strict JSON: UTF-8, no NaN/Infinity, nested at most ``MAX_JSON_DEPTH`` deep.

    Otherwise ``error("<source>: <what> (<reason>)")``, e.g. what = "damaged manifest".
    """
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
        doc = json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        raise error(f"{source}: {what} (nested too deeply)") from None
    except (UnicodeDecodeError, ValueError) as err:  # JSONDecodeError is a ValueError
        raise error(f"{source}: {what} ({err})") from err
    if _depth(doc) > MAX_JSON_DEPTH:
        raise error(f"{source}: {what} (nested more than {MAX_JSON_DEPTH} levels deep)")
    return doc


def versioned(doc: Any, source: str, *, name: str, newest: int, what: str,
              error: type[RevtoolError] = ModelFileError) -> int:
    """The integer ``version`` of a JSON document ``{"format": name, "version": N, ...}``.

    ``error`` naming ``source`` for another format, a version that is not an integer >= 1
    or one newer than ``newest`` (revtool's exports, reverse-pair tables, run info).
    """
    if not isinstance(doc, dict) or doc.get("format") != name:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise error(f"{source}: not a {what} (format {got!r}, expected {name!r})")
    version = doc.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise error(f"{source}: unreadable {what} version {version!r} (expected an integer >= 1)")
    if version > newest:
        raise error(f"{source}: {what} version {version} is newer than this revtool reads ({newest}); upgrade revtool")
    return version


__all__ = ["MAX_JSON_DEPTH", "parse_json", "sha256_file", "versioned"]
