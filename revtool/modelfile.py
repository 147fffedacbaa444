"""The self-describing model file (SPEC §8): a zip of ``manifest.json`` + ``arrays.npz``.

Used for reversibility models, Q tables and cycle tables alike; ``manifest["format"]``
says which. Format history (``FORMAT_VERSION``, semantic versioning):

- 1.0.0 — first release: ``manifest.json`` (format, format_version, kind, revtool_version,
  created_by, ... kind-specific keys), ``arrays.npz`` (plain numeric arrays, no objects),
  ``manifest["arrays_sha256"]`` = SHA-256 of the ``arrays.npz`` bytes and
  ``manifest["arrays"]`` = {name: {"dtype", "shape"}}.

A reader accepts any file whose major version it knows and rejects a newer major version.
Arrays are loaded with ``allow_pickle=False``: files come from other people.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from revtool import __version__
from revtool.atomic import atomic_path
from revtool.errors import ModelFileError

FORMAT_NAME = "revtool-model"
FORMAT_VERSION = "1.0.0"
MANIFEST = "manifest.json"
ARRAYS = "arrays.npz"


def _major(version: str) -> int:
    try:
        return int(str(version).split(".")[0])
    except ValueError:
        raise ModelFileError(f"unreadable format version {version!r}") from None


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


def save(path: Path | str, kind: str, manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], *, force: bool = False) -> Path:
    """Write a model file of ``kind`` (e.g. "reversibility", "qtable", "cycle-table") atomically."""
    buf = io.BytesIO()
    clean: dict[str, np.ndarray] = {}
    for name, arr in arrays.items():
        a = np.asarray(arr)
        if a.dtype == object:
            raise ModelFileError(f"array {name!r}: object arrays cannot be stored")
        clean[name] = a
    np.savez(buf, **clean)  # type: ignore[arg-type]  # numpy's stubs type **kwds as allow_pickle
    npz = buf.getvalue()
    full = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "revtool_version": __version__,
        **dict(manifest),
        "arrays": {n: {"dtype": str(a.dtype), "shape": list(a.shape)} for n, a in clean.items()},
        "arrays_sha256": hashlib.sha256(npz).hexdigest(),
    }
    text = json.dumps(full, indent=2, sort_keys=False, allow_nan=False)
    with atomic_path(path, force=force) as tmp:
        # Fixed timestamps so the same model gives the same bytes.
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name, data in ((MANIFEST, text.encode()), (ARRAYS, npz)):
                info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                zf.writestr(info, data)
    return Path(path)


def load(path: Path | str, kind: str | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read and verify a model file; return ``(manifest, arrays)``.

    Raises :class:`ModelFileError` naming the file for: a missing or unreadable file, a
    damaged zip, a missing manifest or array, a newer major version, a different kind,
    or an arrays checksum that does not match.
    """
    path = Path(path)
    if not path.exists():
        raise ModelFileError(f"{path}: no such file")
    if path.is_dir():
        raise ModelFileError(f"{path}: is a directory, expected a revtool model file")
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
            if MANIFEST not in names:
                raise ModelFileError(f"{path}: not a revtool model file (no {MANIFEST})")
            manifest = json.loads(zf.read(MANIFEST).decode("utf-8"))
            if ARRAYS not in names:
                raise ModelFileError(f"{path}: damaged model file ({ARRAYS} is missing)")
            npz = zf.read(ARRAYS)
    except ModelFileError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError, ValueError, UnicodeDecodeError, KeyError, NotImplementedError) as err:
        raise ModelFileError(f"{path}: damaged or not a revtool model file ({type(err).__name__}: {err})") from err
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT_NAME:
        raise ModelFileError(f"{path}: not a revtool model file (format {manifest.get('format') if isinstance(manifest, dict) else None!r})")
    version = str(manifest.get("format_version", ""))
    if _major(version) > _major(FORMAT_VERSION):
        raise ModelFileError(
            f"{path}: model format {version} is newer than this revtool reads ({FORMAT_VERSION}); upgrade revtool"
        )
    if kind is not None and manifest.get("kind") != kind:
        raise ModelFileError(f"{path}: holds a {manifest.get('kind')!r}, expected a {kind!r}")
    if hashlib.sha256(npz).hexdigest() != manifest.get("arrays_sha256"):
        raise ModelFileError(f"{path}: checksum mismatch: the arrays were modified or damaged")
    try:
        with np.load(io.BytesIO(npz), allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (ValueError, OSError, zipfile.BadZipFile, zlib.error, EOFError, KeyError) as err:
        raise ModelFileError(f"{path}: damaged arrays ({err})") from err
    for name in manifest.get("arrays", {}):
        if name not in arrays:
            raise ModelFileError(f"{path}: damaged model file (array {name!r} is missing)")
    return manifest, arrays


__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "load", "save", "sha256_file"]
