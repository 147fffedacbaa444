"""The self-describing model file (docs/design.md, 'Model file'): a zip of ``manifest.json`` + ``arrays.npz``.

Used for reversibility models, Q tables and cycle tables alike; ``manifest["kind"]`` says
which, and :mod:`revtool.files.modelkinds` says what each kind must contain. Format history
(``FORMAT_VERSION``, semantic versioning):

- 1.0.0 — first release: ``manifest.json`` (format, format_version, kind, revtool_version,
  created_by, ... kind-specific keys), ``arrays.npz`` (plain numeric arrays, no objects),
  ``manifest["arrays_sha256"]`` = SHA-256 of the ``arrays.npz`` bytes and
  ``manifest["arrays"]`` = {name: {"dtype", "shape"}}.
- 1.1.0 — a third member ``manifest.sha256`` holds the SHA-256 (hex) of the
  ``manifest.json`` bytes, so the manifest is covered by a checksum too. Readers of 1.0
  ignore the extra member (hence a minor bump); this reader requires it from 1.1 on.
  A 1.0.0 file (whose manifest no checksum covers: an edited threshold would pass) is
  refused unless the caller asks for it (``allow_unsigned=True``, ``--allow-unsigned``),
  and then read with an :class:`~revtool.core.errors.UnsignedModelWarning` (:func:`unsigned`).

A reader accepts any file whose major version it knows and rejects a newer major version.
Arrays are loaded with ``allow_pickle=False``: files come from other people. Nothing is
allocated before its declared size has been checked against the file and the caps
(``MAX_MANIFEST_BYTES``; ``max_array_bytes()``, 4 GiB unless ``REVTOOL_MAX_MODEL_BYTES``
says otherwise), and the arrays are hashed as a stream before they are read.

Imports only numpy and the standard library (the numpy-only runtime reads files with it).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import re
import warnings
import zipfile
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from revtool import __version__
from revtool.core.digests import MAX_JSON_DEPTH, parse_json, sha256_file, versioned
from revtool.core.errors import ModelFileError, UnsignedModelWarning

FORMAT_NAME = "revtool-model"
FORMAT_VERSION = "1.1.0"
MANIFEST = "manifest.json"
ARRAYS = "arrays.npz"
MANIFEST_SHA = "manifest.sha256"
MAX_MANIFEST_BYTES = 16 << 20
DEFAULT_MAX_ARRAY_BYTES = 4 << 30
# Deflate cannot expand by more than ~1032:1; a member declaring more lies about its size.
_MAX_DEFLATE_RATIO = 1032
_FIXED_DATE = (1980, 1, 1, 0, 0, 0)
# Numeric dtypes only: booleans, integers, floats (no objects, strings, records or voids).
_ARRAY_KINDS = "biuf"
_VERSION = re.compile(r"^(\d+)\.(\d+)\.(\d+)$")


def max_array_bytes() -> int:
    """The cap on the uncompressed size of a file's arrays (``REVTOOL_MAX_MODEL_BYTES``)."""
    text = os.environ.get("REVTOOL_MAX_MODEL_BYTES", "")
    try:
        return int(text) if text.strip() else DEFAULT_MAX_ARRAY_BYTES
    except ValueError:
        raise ModelFileError(f"REVTOOL_MAX_MODEL_BYTES: expected a number of bytes, got {text!r}") from None


def parse_version(version: Any, source: str) -> tuple[int, int, int]:
    """``"1.1.0"`` -> (1, 1, 0); a ModelFileError naming ``source`` for anything else."""
    m = _VERSION.match(version) if isinstance(version, str) else None
    if m is None:
        raise ModelFileError(f"{source}: unreadable format version {version!r} (expected 'MAJOR.MINOR.PATCH')")
    return int(m[1]), int(m[2]), int(m[3])


def unsigned(source: str, what: str, allow_unsigned: bool) -> None:
    """The one rule for a file whose format has no checksum (``what`` says which, e.g.
    "model format 1.0.0 has no manifest checksum"): a ModelFileError, or, when the caller
    asked for it, an :class:`~revtool.core.errors.UnsignedModelWarning` and the file is read."""
    if not allow_unsigned:
        raise ModelFileError(f"{source}: {what}, so a modified file cannot be detected; refused "
                             "(to read it anyway: --allow-unsigned, or allow_unsigned=True in Python)")
    warnings.warn(f"{source}: {what}: read anyway (--allow-unsigned); a modified file cannot be detected",
                  UnsignedModelWarning, stacklevel=3)


# -- JSON ---------------------------------------------------------------------------------


# -- arrays (.npz) --------------------------------------------------------------------------


def _fixed_info(name: str) -> zipfile.ZipInfo:
    return zipfile.ZipInfo(name, date_time=_FIXED_DATE)


def write_npz(fh: IO[bytes], arrays: Mapping[str, np.ndarray]) -> None:
    """Write the ``.npz`` of ``arrays`` to ``fh`` (``np.savez``: its members carry zipfile's
    fixed 1980 date, so the same arrays give the same bytes); object arrays are refused."""
    clean = {}
    for name, arr in arrays.items():
        a = np.asanyarray(arr)
        if a.dtype.hasobject:
            raise ModelFileError(f"array {name!r}: object arrays cannot be stored")
        clean[name] = a
    np.savez(fh, **clean)  # type: ignore[arg-type]  # numpy's stubs type **kwds as allow_pickle


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """The ``.npz`` bytes of ``arrays`` (:func:`write_npz`)."""
    buf = io.BytesIO()
    write_npz(buf, arrays)
    return buf.getvalue()


def _check_member(info: zipfile.ZipInfo, container_bytes: int, cap: int, source: str) -> None:
    """Refuse a zip member whose flags or declared sizes cannot be right, before reading it."""
    name = info.filename
    if info.flag_bits & 0x1:
        raise ModelFileError(f"{source}: member {name!r} is encrypted; revtool files never are")
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise ModelFileError(f"{source}: member {name!r} uses zip compression method {info.compress_type}; "
                             "revtool files are stored or deflated")
    if info.compress_size > container_bytes:
        raise ModelFileError(f"{source}: member {name!r} declares {info.compress_size} bytes in a "
                             f"{container_bytes}-byte file (truncated or damaged)")
    if info.compress_type == zipfile.ZIP_STORED and info.file_size != info.compress_size:
        raise ModelFileError(f"{source}: member {name!r} is stored but declares two different sizes (damaged)")
    if info.file_size > _MAX_DEFLATE_RATIO * info.compress_size + 1024:
        raise ModelFileError(f"{source}: member {name!r} declares {info.file_size} bytes from "
                             f"{info.compress_size} compressed bytes, more than deflate can hold (damaged)")
    if info.file_size > cap:
        raise ModelFileError(f"{source}: member {name!r} declares {info.file_size} bytes, over the cap of "
                             f"{cap} bytes (REVTOOL_MAX_MODEL_BYTES raises it)")


def _members(zf: zipfile.ZipFile, source: str) -> dict[str, zipfile.ZipInfo]:
    infos = zf.infolist()
    names = [i.filename for i in infos]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ModelFileError(f"{source}: damaged: the zip holds member(s) {', '.join(map(repr, dup))} twice")
    return {i.filename: i for i in infos}


def declared_arrays(manifest: Mapping[str, Any], source: str) -> dict[str, tuple[np.dtype[Any], tuple[int, ...]]]:
    """``manifest["arrays"]`` checked: {name: (dtype, shape)}, numeric dtypes, sizes under the cap."""
    table = manifest.get("arrays")
    if not isinstance(table, dict):
        raise ModelFileError(f"{source}: manifest field 'arrays' must be an object {{name: {{dtype, shape}}}}, "
                             f"got {type(table).__name__}")
    out: dict[str, tuple[np.dtype[Any], tuple[int, ...]]] = {}
    total = 0
    cap = max_array_bytes()
    for name, spec in table.items():
        where = f"{source}: manifest field 'arrays.{name}'"
        if not isinstance(spec, dict) or not isinstance(spec.get("dtype"), str) or not isinstance(spec.get("shape"), list):
            raise ModelFileError(f"{where} must be {{\"dtype\": str, \"shape\": [int, ...]}}")
        shape = spec["shape"]
        if len(shape) > 8 or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
            raise ModelFileError(f"{where}.shape must be a list of at most 8 integers >= 0, got {shape!r}")
        try:
            dtype = np.dtype(spec["dtype"])
        except (TypeError, ValueError):
            raise ModelFileError(f"{where}.dtype: unknown dtype {spec['dtype']!r}") from None
        if dtype.kind not in _ARRAY_KINDS or dtype.fields is not None or dtype.subdtype is not None:
            raise ModelFileError(f"{where}.dtype: {spec['dtype']!r} is not a plain numeric dtype")
        total += math.prod(shape) * dtype.itemsize
        if total > cap:
            raise ModelFileError(f"{source}: the manifest declares more than {cap} bytes of arrays, over the cap "
                                 "(REVTOOL_MAX_MODEL_BYTES raises it)")
        out[str(name)] = (dtype, tuple(shape))
    return out


def _read_npy(fh: IO[bytes], info: zipfile.ZipInfo, name: str, want: tuple[np.dtype[Any], tuple[int, ...]] | None,
              source: str) -> np.ndarray:
    """One ``.npy`` member: header checked against the declaration and the member size, then read."""
    try:
        major, _ = np.lib.format.read_magic(fh)
        read_header = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read_header(fh, max_header_size=10_000)
    except (ValueError, SyntaxError, TypeError, EOFError, OSError) as err:
        raise ModelFileError(f"{source}: array {name!r} has a damaged header ({err})") from err
    if dtype.kind not in _ARRAY_KINDS or dtype.hasobject or dtype.fields is not None:
        raise ModelFileError(f"{source}: array {name!r} has dtype {dtype}, not a plain numeric one")
    if want is not None and (dtype != want[0] or tuple(shape) != want[1]):
        raise ModelFileError(f"{source}: array {name!r} is {dtype} {tuple(shape)}, the manifest says "
                             f"{want[0]} {want[1]}")
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes != info.file_size - fh.tell():
        raise ModelFileError(f"{source}: array {name!r} declares {nbytes} bytes of data, its member holds "
                             f"{info.file_size - fh.tell()} (damaged)")
    data = fh.read(nbytes)
    if len(data) != nbytes:
        raise ModelFileError(f"{source}: array {name!r} is truncated")
    arr = np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    return arr.copy()


def read_npz(data: bytes, source: str, declared: Mapping[str, tuple[np.dtype[Any], tuple[int, ...]]] | None = None,
             *, extra: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Arrays of an ``.npz`` held in ``data``, every member checked before it is read.

    With ``declared`` ({name: (dtype, shape)}), the members must be exactly those arrays
    (plus the names in ``extra``) with those dtypes and shapes.
    """
    cap = max_array_bytes()
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            members = _members(zf, source)
            arrays: dict[str, np.ndarray] = {}
            for member, info in members.items():
                name = member.removesuffix(".npy")
                if not member.endswith(".npy") or (declared is not None and name not in declared and name not in extra):
                    raise ModelFileError(f"{source}: unexpected member {member!r} in the arrays")
                _check_member(info, len(data), cap, source)
                with zf.open(info) as fh:
                    arrays[name] = _read_npy(fh, info, name, declared.get(name) if declared else None, source)
    except ModelFileError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError, ValueError, KeyError,
            NotImplementedError, RuntimeError, OverflowError) as err:
        raise ModelFileError(f"{source}: damaged arrays ({type(err).__name__}: {err})") from err
    for name in declared or {}:
        if name not in arrays:
            raise ModelFileError(f"{source}: damaged model file (array {name!r} is missing)")
    return arrays


# -- the model file -----------------------------------------------------------------------


def save(path: Path | str, kind: str, manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], *, force: bool = False) -> Path:
    """Write a model file of ``kind`` (e.g. "reversibility", "qtable", "cycle-table") atomically.

    The arrays go to an unnamed temporary file (beside the output when its folder takes one,
    else the system's temporary folder; nothing is left on any exit), are hashed and then
    streamed into the zip in blocks: no in-memory copy of the arrays' bytes.
    """
    import tempfile

    clean = {name: np.asarray(arr) for name, arr in arrays.items()}
    try:
        npz_file = tempfile.TemporaryFile(dir=Path(path).parent)
    except OSError:  # an output in a folder that takes no files of ours (e.g. /dev/null)
        npz_file = tempfile.TemporaryFile()
    with npz_file as npz:
        write_npz(npz, clean)
        size = npz.tell()
        npz.seek(0)
        digest = hashlib.sha256()
        for block in iter(lambda: npz.read(1 << 20), b""):
            digest.update(block)
        _save_zip(path, kind, manifest, clean, npz, size, digest.hexdigest(), force=force)
    return Path(path)


def _save_zip(path: Path | str, kind: str, manifest: Mapping[str, Any], clean: Mapping[str, np.ndarray], npz: IO[bytes],
              size: int, npz_sha256: str, *, force: bool) -> None:
    from revtool.core.atomic import atomic_path

    full = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "revtool_version": __version__,
        **dict(manifest),
        "arrays": {n: {"dtype": str(a.dtype), "shape": list(a.shape)} for n, a in clean.items()},
        "arrays_sha256": npz_sha256,
    }
    try:
        text = json.dumps(full, indent=2, sort_keys=False, allow_nan=False).encode("utf-8")
    except ValueError as err:
        raise ModelFileError(f"{path}: the manifest holds a non-finite number ({err})") from err
    with atomic_path(path, force=force) as tmp:
        # Fixed dates so the same model gives the same bytes.
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name, data in ((MANIFEST, text), (ARRAYS, None), (MANIFEST_SHA, hashlib.sha256(text).hexdigest().encode())):
                info = _fixed_info(name)
                info.compress_type = zipfile.ZIP_DEFLATED
                if data is not None:
                    zf.writestr(info, data)
                    continue
                info.file_size = size  # as writestr sets it: the same local header, the same bytes
                npz.seek(0)
                with zf.open(info, "w") as dest:
                    for block in iter(lambda: npz.read(1 << 20), b""):
                        dest.write(block)


def _stream(zf: zipfile.ZipFile, info: zipfile.ZipInfo, sink: Callable[[bytes], object]) -> None:
    with zf.open(info) as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            sink(block)


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> bytes:
    parts: list[bytes] = []
    _stream(zf, info, parts.append)
    return b"".join(parts)


def check_header(manifest: Any, source: str, kind: str | None = None) -> tuple[int, int, int]:
    """Format name, version (a newer major is refused) and kind of a parsed manifest."""
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT_NAME:
        got = manifest.get("format") if isinstance(manifest, dict) else type(manifest).__name__
        raise ModelFileError(f"{source}: not a revtool model file (format {got!r})")
    version = parse_version(manifest.get("format_version"), source)
    if version[0] > parse_version(FORMAT_VERSION, "revtool")[0]:
        raise ModelFileError(f"{source}: model format {manifest['format_version']} is newer than this revtool reads "
                             f"({FORMAT_VERSION}); upgrade revtool")
    if not isinstance(manifest.get("kind"), str):
        raise ModelFileError(f"{source}: manifest field 'kind' must be a string, got {manifest.get('kind')!r}")
    if kind is not None and manifest["kind"] != kind:
        raise ModelFileError(f"{source}: holds a {manifest['kind']!r}, expected a {kind!r}")
    return version


def load(path: Path | str, kind: str | None = None, *,
         allow_unsigned: bool = False) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read and verify a model file; return ``(manifest, arrays)``.

    Raises :class:`ModelFileError` naming the file for: a missing or unreadable file, a
    damaged or crafted zip (encrypted members, sizes that cannot be, over the caps), a
    manifest that is not strict JSON, a missing manifest or array, a newer major version,
    a different kind, a manifest or arrays checksum that does not match, arrays that
    differ from what the manifest declares, or a 1.0.0 file (no manifest checksum) unless
    ``allow_unsigned`` (then an :class:`~revtool.core.errors.UnsignedModelWarning`). What each
    kind must contain is checked by its loader (:mod:`revtool.files.modelkinds`).
    """
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise ModelFileError(f"{source}: no such file")
    if path.is_dir():
        raise ModelFileError(f"{source}: is a directory, expected a revtool model file")
    try:
        size = path.stat().st_size
        with zipfile.ZipFile(path) as zf:
            return _load_zip(zf, size, source, kind, allow_unsigned)
    except ModelFileError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError, ValueError, UnicodeDecodeError,
            KeyError, NotImplementedError, RuntimeError, OverflowError) as err:
        raise ModelFileError(f"{source}: damaged or not a revtool model file ({type(err).__name__}: {err})") from err


def _load_zip(zf: zipfile.ZipFile, size: int, source: str, kind: str | None,
              allow_unsigned: bool) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    members = _members(zf, source)
    if MANIFEST not in members:
        raise ModelFileError(f"{source}: not a revtool model file (no {MANIFEST})")
    _check_member(members[MANIFEST], size, MAX_MANIFEST_BYTES, source)
    raw_manifest = _read_member(zf, members[MANIFEST])
    manifest = parse_json(raw_manifest, source, "damaged manifest")
    version = check_header(manifest, source, kind)
    if MANIFEST_SHA in members:
        _check_member(members[MANIFEST_SHA], size, 1024, source)
        want = _read_member(zf, members[MANIFEST_SHA]).decode("ascii", "replace").strip()
        if hashlib.sha256(raw_manifest).hexdigest() != want:
            raise ModelFileError(f"{source}: manifest checksum mismatch: the manifest was modified or damaged")
    if ARRAYS not in members:
        raise ModelFileError(f"{source}: damaged model file ({ARRAYS} is missing)")
    declared = declared_arrays(manifest, source)
    info = members[ARRAYS]
    _check_member(info, size, max_array_bytes() + (64 << 10) * (len(declared) + 1), source)
    want_sha = manifest.get("arrays_sha256")
    if not isinstance(want_sha, str):
        raise ModelFileError(f"{source}: manifest field 'arrays_sha256' must be a string")
    h = hashlib.sha256()
    _stream(zf, info, h.update)  # hash first, holding one block at a time
    if h.hexdigest() != want_sha:
        raise ModelFileError(f"{source}: checksum mismatch: the arrays were modified or damaged")
    if MANIFEST_SHA not in members and version[:2] >= (1, 1):
        raise ModelFileError(f"{source}: damaged model file (the manifest checksum {MANIFEST_SHA} is missing; "
                             f"format {manifest['format_version']} has one)")
    arrays = read_npz(_read_member(zf, info), source, declared)
    if MANIFEST_SHA not in members:  # format 1.0.0: nothing covers the manifest
        unsigned(source, f"model format {manifest['format_version']} has no manifest checksum", allow_unsigned)
    return manifest, arrays


__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "MAX_JSON_DEPTH", "MAX_MANIFEST_BYTES", "check_header", "declared_arrays", "load",
           "max_array_bytes", "npz_bytes", "parse_json", "parse_version", "read_npz", "save", "sha256_file", "unsigned",
           "versioned"]
