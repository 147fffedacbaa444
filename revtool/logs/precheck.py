"""A log's record structure, checked before any reader allocates what it declares.

rosbags (and the ``mcap`` library) read a record's length field and then read that many
bytes; a damaged length field (one flipped bit in a 146 KB file) asks Python for 2⁵⁶ bytes
and ends in a ``MemoryError``, and a valid file can declare a chunk that decompresses to
gigabytes (a *memory bomb*: a 164 KB MCAP holding one 2²⁸-float scan). This module walks the
records' headers without reading their payloads and refuses, with one :class:`LogError`
naming the file, the record and its byte offset:

- a record (or a length-prefixed field inside a summary record) whose declared length runs
  past the end of the file, its section or its record: ``damaged length field: ...``;
- a chunk that declares more than :func:`record_limit` bytes uncompressed, or a message record
  longer than that (``REVTOOL_MAX_RECORD_MB``, default 256 MiB): ``... more than the limit``;
- an MCAP summary section that fails its CRC (checked *before* anything parses it, so a
  damaged summary is reported as such, not as the UTF-8 or YAML error its damage causes).

MCAP (a ``.mcap`` file, or each ``.mcap`` storage file of a ROS 2 bag directory): the header,
the footer, every summary record with its fields, and every chunk the summary indexes (its
record header at the indexed offset: length, compression, declared sizes); without chunk
indexes in the summary, every top-level record of the data section (what rosbags' linear
scan reads). ROS 1 bags (format 2.0): every top-level record's header and data lengths, and
each chunk's declared uncompressed ``size``. Cheap: the payloads are not read (the 156 MB
benchmark log: a few hundred record headers).

:func:`explain_open_error` turns what rosbags raises while opening a log whose structure
passed (a channel's QoS YAML lacking a key, a schema that does not parse) into a sentence
naming the channel or schema.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from revtool.core.errors import InconsistentLogError, LogError

LIMIT_ENV = "REVTOOL_MAX_RECORD_MB"
DEFAULT_LIMIT_MB = 256
MAGIC = b"\x89MCAP0\r\n"
FOOTER = 9 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc

NAMES = {0x01: "Header", 0x02: "Footer", 0x03: "Schema", 0x04: "Channel", 0x05: "Message", 0x06: "Chunk",
         0x07: "MessageIndex", 0x08: "ChunkIndex", 0x09: "Attachment", 0x0A: "AttachmentIndex", 0x0B: "Statistics",
         0x0C: "Metadata", 0x0D: "MetadataIndex", 0x0E: "SummaryOffset", 0x0F: "DataEnd"}  # fmt: skip

# The fields of each MCAP record (the MCAP specification): fixed sizes in bytes, or "str" /
# "bytes4" / "map" (a u32 byte length, then that many bytes), "bytes8" (a u64 length), "rest".
# The field names are what the error messages say.
FIELDS: dict[int, tuple[tuple[str, Any], ...]] = {
    0x01: (("profile", "str"), ("library", "str")),
    0x03: (("id", 2), ("name", "str"), ("encoding", "str"), ("data", "bytes4")),
    0x04: (("id", 2), ("schema_id", 2), ("topic", "str"), ("message_encoding", "str"), ("metadata", "map")),
    0x05: (("channel_id", 2), ("sequence", 4), ("log_time", 8), ("publish_time", 8), ("data", "rest")),
    0x06: (("message_start_time", 8), ("message_end_time", 8), ("uncompressed_size", 8), ("uncompressed_crc", 4),
           ("compression", "str"), ("records", "bytes8")),
    0x07: (("channel_id", 2), ("records", "bytes4")),
    0x08: (("message_start_time", 8), ("message_end_time", 8), ("chunk_start_offset", 8), ("chunk_length", 8),
           ("message_index_offsets", "map"), ("message_index_length", 8), ("compression", "str"),
           ("compressed_size", 8), ("uncompressed_size", 8)),
    0x09: (("log_time", 8), ("create_time", 8), ("name", "str"), ("media_type", "str"), ("data", "bytes8"), ("crc", 4)),
    0x0A: (("offset", 8), ("length", 8), ("log_time", 8), ("create_time", 8), ("data_size", 8), ("name", "str"),
           ("media_type", "str")),
    0x0B: (("message_count", 8), ("schema_count", 2), ("channel_count", 4), ("attachment_count", 4),
           ("metadata_count", 4), ("chunk_count", 4), ("message_start_time", 8), ("message_end_time", 8),
           ("channel_message_counts", "map")),
    0x0C: (("name", "str"), ("metadata", "map")),
    0x0D: (("offset", 8), ("length", 8), ("name", "str")),
    0x0E: (("group_opcode", 1), ("group_start", 8), ("group_length", 8)),
    0x0F: (("data_section_crc", 4),),
}  # fmt: skip


def record_limit() -> int:
    """The largest chunk (uncompressed) or message a log may declare, in bytes:
    ``REVTOOL_MAX_RECORD_MB`` (MiB; default 256). Raise it to read logs with larger chunks."""
    text = os.environ.get(LIMIT_ENV, "").strip()
    if not text:
        return DEFAULT_LIMIT_MB << 20
    try:
        mb = float(text)
    except ValueError:
        mb = float("nan")
    if not mb > 0 or mb == float("inf"):
        raise LogError(f"{LIMIT_ENV}={text!r}: expected a positive number of MiB (the largest chunk or message a log may declare)")
    return int(mb * (1 << 20))


def _mib(n: int) -> str:
    return f"{n / (1 << 20):.1f} MiB" if n < 1 << 40 else f"{n:.3g} bytes"


def too_large(path: Path | str, what: str, size: int, limit: int) -> LogError:
    return LogError(f"{path}: {what} declares {size} bytes ({_mib(size)}), more than the limit of {_mib(limit)} "
                    f"({LIMIT_ENV}; raise it to read this log if it is genuine)")  # fmt: skip


def _damaged(path: Path, what: str, at: int, declared: int, where: str) -> LogError:
    return LogError(f"{path}: damaged length field: {what} at byte {at} declares {declared} bytes, {where}")


@contextlib.contextmanager
def _mapped(path: Path) -> Iterator[memoryview | None]:
    with path.open("rb") as fh:
        size = fh.seek(0, 2)
        if size == 0:
            yield None
            return
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        mem = memoryview(mm)
        try:
            yield mem
        finally:
            with contextlib.suppress(BufferError):
                mem.release()
                mm.close()


def _uint(mem: memoryview, at: int, n: int) -> int:
    return int.from_bytes(mem[at : at + n], "little")


def _fields(path: Path, mem: memoryview, op: int, body: int, end: int, what: str) -> dict[str, Any]:
    """The fixed-size fields of the record whose body is ``mem[body:end]`` (and, for each
    length-prefixed field, its (start, length)); every length checked against the record."""
    out: dict[str, Any] = {}
    pos = body
    for name, kind in FIELDS.get(op, ()):
        if kind == "rest":
            out[name] = (pos, end - pos)
            pos = end
            continue
        width = kind if isinstance(kind, int) else (8 if kind == "bytes8" else 4)
        if pos + width > end:
            raise LogError(f"{path}: damaged record: {what} ends at byte {end} inside its {name} field "
                           "(the record's length field or its content is damaged)")  # fmt: skip
        value = _uint(mem, pos, width)
        pos += width
        if isinstance(kind, int):
            out[name] = value
            continue
        if pos + value > end:
            raise _damaged(path, f"the {name} field of {what}", pos - width, value,
                           f"past the record's end at byte {end} ({end - pos} bytes left)")
        out[name] = (pos, value)
        pos += value
    return out


def _walk(path: Path, mem: memoryview, start: int, stop: int, section: str,
          prev: tuple[int, int, int] | None = None) -> Iterator[tuple[int, int, int, int]]:
    """(offset, opcode, body start, end) of each record in ``mem[start:stop]``, lengths checked.

    ``prev``: (offset, opcode, length) of the record before ``start``. Where a record's length
    lands on bytes that are no record (an unknown opcode, or stray bytes at the end), the
    length field at fault is that earlier record's, and the message names it."""
    pos = start
    while pos < stop:
        op = mem[pos]
        if pos + 9 > stop or op not in NAMES:
            if prev is not None:
                raise _damaged(path, f"the {NAMES.get(prev[1], '?')} record", prev[0], prev[2],
                               f"after which byte {pos} holds no record (opcode 0x{op:02x})")
            raise LogError(f"{path}: damaged record: byte {pos} of the {section} holds no record (opcode 0x{op:02x})")
        length = _uint(mem, pos + 1, 8)
        if length > stop - pos - 9:
            raise _damaged(path, f"the {NAMES[op]} record", pos, length,
                           f"past the end of the {section} at byte {stop} ({stop - pos - 9} bytes left)")
        yield pos, op, pos + 9, pos + 9 + length
        prev = (pos, op, length)
        pos += 9 + length


def check_mcap(path: Path) -> None:
    """Check an MCAP file's record structure (module docstring); LogError naming the file."""
    limit = record_limit()
    with _mapped(path) as mem:
        if mem is None or len(mem) < 2 * len(MAGIC) + FOOTER + 9 or bytes(mem[:8]) != MAGIC:
            return  # empty, truncated before a footer or not MCAP: the reader says which
        size = len(mem)
        footer_at = size - len(MAGIC) - FOOTER
        if bytes(mem[-8:]) != MAGIC:
            raise LogError(f"{path}: truncated or damaged: the file ({size} bytes) does not end with MCAP's magic, "
                           "so it has no footer (a log cut short, e.g. by a recorder that did not close it)")  # fmt: skip
        if mem[footer_at] != 0x02 or _uint(mem, footer_at + 1, 8) != 20:
            raise LogError(f"{path}: damaged footer: byte {footer_at} holds opcode 0x{mem[footer_at]:02x} with length "
                           f"{_uint(mem, footer_at + 1, 8)}, not the Footer record (opcode 0x02, 20 bytes)")  # fmt: skip
        if mem[8] != 0x01:
            return  # no header record: rosbags' "Unexpected record"
        header_len = _uint(mem, 9, 8)
        if header_len > footer_at - 17:
            raise _damaged(path, "the Header record", 8, header_len, f"past the end of the file ({size} bytes)")
        _fields(path, mem, 0x01, 17, 17 + header_len, "the Header record at byte 8")
        data_start = 17 + header_len
        if mem[data_start] not in NAMES:
            raise _damaged(path, "the Header record", 8, header_len,
                           f"after which byte {data_start} holds no record (opcode 0x{mem[data_start]:02x})")
        if _uint(mem, data_start + 1, 8) > footer_at - data_start - 9:
            raise _damaged(path, f"the {NAMES[mem[data_start]]} record", data_start, _uint(mem, data_start + 1, 8),
                           f"past the end of the data section at byte {footer_at}")
        summary_start = _uint(mem, footer_at + 9, 8)
        summary_crc = _uint(mem, footer_at + 25, 4)
        data_end = footer_at
        chunk_indexes: list[dict[str, Any]] = []
        if summary_start:
            if not data_start <= summary_start <= footer_at:
                raise LogError(f"{path}: damaged footer: its summary_start {summary_start} is outside the file's "
                               f"data and summary sections (bytes {data_start}..{footer_at})")  # fmt: skip
            if summary_crc and zlib.crc32(mem[summary_start : footer_at + FOOTER - 4]) != summary_crc:
                raise InconsistentLogError(f"{path}: the MCAP summary section fails its CRC (it was modified or damaged): "
                                           "its statistics, channels and index cannot be trusted")  # fmt: skip
            data_end = summary_start
            for at, op, body, end in _walk(path, mem, summary_start, footer_at, "summary section"):
                if op == 0x02:
                    break
                f = _fields(path, mem, op, body, end, f"the summary's {NAMES.get(op, f'opcode 0x{op:02x}')} record at byte {at}")
                if op == 0x08:
                    chunk_indexes.append({**f, "at": at})
        if chunk_indexes:
            for ci in chunk_indexes:
                _check_indexed_chunk(path, mem, ci, data_start, data_end, limit)
            return
        # No chunk index: rosbags scans the data section record by record (every chunk decompressed).
        for at, op, body, end in _walk(path, mem, data_start, data_end, "data section", (8, 0x01, header_len)):
            if op == 0x06:
                f = _fields(path, mem, op, body, end, f"the Chunk record at byte {at}")
                if f["uncompressed_size"] > limit:
                    raise too_large(path, f"the chunk at byte {at}", f["uncompressed_size"], limit)
            elif op == 0x05 and end - body > limit:
                raise too_large(path, f"the message record at byte {at}", end - body, limit)
            elif op == 0x02:
                break


def _check_indexed_chunk(path: Path, mem: memoryview, ci: dict[str, Any], data_start: int, data_end: int, limit: int) -> None:
    at, start, length = ci["at"], ci["chunk_start_offset"], ci["chunk_length"]
    what = f"the summary's ChunkIndex record at byte {at}"
    if not data_start <= start < data_end or length > data_end - start:
        raise LogError(f"{path}: damaged chunk index: {what} places its chunk at bytes {start}..{start + length}, "
                       f"outside the data section (bytes {data_start}..{data_end})")  # fmt: skip
    if ci["uncompressed_size"] > limit:
        raise too_large(path, f"the chunk at byte {start} (its index)", ci["uncompressed_size"], limit)
    if ci["compressed_size"] > length:
        raise _damaged(path, f"the compressed_size field of {what}", at, ci["compressed_size"],
                       f"more than its chunk's {length} bytes")
    if ci["message_index_length"] > data_end - start - length:
        raise _damaged(path, f"the message_index_length field of {what}", at, ci["message_index_length"],
                       f"past the data section's end at byte {data_end}")
    first, stop = start + length, start + length + ci["message_index_length"]
    pos, span_end = ci["message_index_offsets"][0], sum(ci["message_index_offsets"])
    if (span_end - pos) % 10:
        raise _damaged(path, f"the message_index_offsets field of {what}", at, span_end - pos,
                       "not a whole number of (channel id, offset) entries")
    for k in range(pos, span_end, 10):
        offset = _uint(mem, k + 2, 8)
        if not first <= offset < stop:
            raise LogError(f"{path}: damaged chunk index: {what} lists the message index of channel {_uint(mem, k, 2)} "
                           f"at byte {offset}, outside its chunk's message index section (bytes {first}..{stop})")  # fmt: skip
    if mem[start] != 0x06 or _uint(mem, start + 1, 8) != length - 9:
        raise LogError(f"{path}: damaged chunk index: {what} points at byte {start}, which holds no chunk of "
                       f"{length} bytes")  # fmt: skip
    rec = _fields(path, mem, 0x06, start + 9, start + length, f"the Chunk record at byte {start}")
    if rec["uncompressed_size"] > limit:
        raise too_large(path, f"the chunk at byte {start}", rec["uncompressed_size"], limit)
    comp = bytes(mem[rec["compression"][0] : sum(rec["compression"])]).decode("utf-8", "replace")
    index_comp = bytes(mem[ci["compression"][0] : sum(ci["compression"])]).decode("utf-8", "replace")
    said = {"compression": index_comp, "compressed size": ci["compressed_size"], "uncompressed size": ci["uncompressed_size"]}
    held = {"compression": comp, "compressed size": rec["records"][1], "uncompressed size": rec["uncompressed_size"]}
    for key in said:
        if said[key] != held[key]:
            raise LogError(f"{path}: damaged chunk index: {what} gives its chunk's {key} as {said[key]!r}, the chunk "
                           f"record at byte {start} as {held[key]!r}")  # fmt: skip
    if comp not in ("", "zstd", "lz4"):
        raise LogError(f"{path}: the chunk at byte {start} has the compression {comp!r}, which no reader here knows "
                       "(MCAP logs use zstd, lz4 or none)")  # fmt: skip


def check_ros1(path: Path) -> None:
    """Check a ROS 1 bag's (format 2.0) record lengths and declared chunk sizes."""
    limit = record_limit()
    with _mapped(path) as mem:
        if mem is None or len(mem) < 13 or bytes(mem[:13]) != b"#ROSBAG V2.0\n":
            return
        size, pos = len(mem), 13
        while pos < size:
            if pos + 4 > size:
                raise LogError(f"{path}: damaged record: {size - pos} stray bytes at byte {pos} at the end of the bag")
            hlen = _uint(mem, pos, 4)
            if hlen > size - pos - 8:
                raise _damaged(path, "the record header", pos, hlen,
                               f"past the end of the file ({size} bytes): the bag is truncated or this field is damaged")
            header = _ros1_header(mem, pos + 4, pos + 4 + hlen)
            if header is None:
                raise LogError(f"{path}: damaged record: the header of the record at byte {pos} has a field that runs "
                               "past the header's end")  # fmt: skip
            dat = pos + 4 + hlen
            dlen = _uint(mem, dat, 4)
            if dlen > size - dat - 4:
                op = header.get(b"op", b"?")
                raise _damaged(path, f"the data of the record at byte {pos} (op {op.hex()})", dat, dlen,
                               f"past the end of the file ({size} bytes): the bag is truncated or this field is damaged")
            if header.get(b"op") == b"\x05":  # chunk: its uncompressed size
                declared = int.from_bytes(header.get(b"size", b""), "little")
                if declared > limit:
                    raise too_large(path, f"the chunk at byte {pos}", declared, limit)
            pos = dat + 4 + dlen


def _ros1_header(mem: memoryview, start: int, end: int) -> dict[bytes, bytes] | None:
    out: dict[bytes, bytes] = {}
    pos = start
    while pos < end:
        if pos + 4 > end:
            return None
        n = _uint(mem, pos, 4)
        if n > end - pos - 4:
            return None
        field = bytes(mem[pos + 4 : pos + 4 + n])
        key, _, value = field.partition(b"=")
        out[key] = value
        pos += 4 + n
    return out


def check_structure(path: Path, fmt: str) -> None:
    """:func:`check_mcap` / :func:`check_ros1` for the storage files of a log of format ``fmt``."""
    try:
        if fmt == "mcap":
            check_mcap(path)
        elif fmt == "rosbag2-mcap" and path.is_dir():
            for file in sorted(path.glob("*.mcap")):
                check_mcap(file)
        elif fmt == "rosbag1":
            check_ros1(path)
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror or err})") from err


# -- after the structure passed: which record rosbags could not parse ---------------------


def explain_open_error(path: Path, fmt: str, err: BaseException) -> str | None:
    """A sentence naming the channel or schema whose content made rosbags fail to open an MCAP
    log (a KeyError's bare key, a YAML or definition parse error), or None."""
    files = [path] if fmt == "mcap" else sorted(path.glob("*.mcap")) if fmt == "rosbag2-mcap" and path.is_dir() else []
    for file in files:
        try:
            _explain_mcap(file)
        except _Found as found:
            return str(found)
        except Exception:  # the explanation is best effort: the caller has rosbags' error
            continue
    return None


def _explain_mcap(file: Path) -> None:
    """Raise :class:`_Found` with the first summary record rosbags or ``mcap`` cannot parse."""
    from rosbags.rosbag2.metadata import parse_qos

    from revtool.logs.parse_cache import types_from_idl, types_from_msg

    with _mapped(file) as mem:
        if mem is None:
            return
        footer_at = len(mem) - len(MAGIC) - FOOTER
        start = _uint(mem, footer_at + 9, 8)
        if not start:
            return
        defined: dict[str, tuple[str, Any]] = {}
        for at, op, body, end in _walk(file, mem, start, footer_at, "summary section"):
            if op == 0x02:
                break
            name = NAMES.get(op, f"opcode 0x{op:02x}")
            what = f"the summary's {name} record at byte {at}"
            f = _fields(file, mem, op, body, end, what)
            if "id" in f:
                what += f" ({name.lower()} {f['id']})"
            texts = {k: _text(mem, f[k], f"{what}: its {k}") for k, kind in FIELDS.get(op, ()) if kind == "str"}
            if op in (0x04, 0x0C):
                meta = _string_map(mem, f["metadata"], f"{what}: its metadata")
            if op == 0x03:
                label = f"schema {f['id']} ({texts['name']}, record at byte {at})"
                enc = texts["encoding"]
                if enc not in ("ros2msg", "ros2idl", "omgidl", ""):
                    raise _Found(f"{label}: unknown schema encoding {enc!r} (expected ros2msg, ros2idl or omgidl)")
                text = _text(mem, f["data"], f"{label}: its message definition")
                try:
                    types = types_from_idl(text) if enc in ("ros2idl", "omgidl") else types_from_msg(text, texts["name"])
                except Exception as exc:
                    raise _Found(f"{label}: its message definition cannot be parsed ({_short(exc)})") from None
                for typename, definition in types.items():
                    other = defined.setdefault(typename, (label, definition))
                    if other[1] != definition:
                        raise _Found(f"{label}: its message definition defines {typename} differently from {other[0]}")
            elif op == 0x04:
                label = f"channel {f['id']} ({texts['topic']}, record at byte {at})"
                qos = meta.get("offered_qos_profiles")
                if qos:
                    try:
                        parse_qos(qos)
                    except KeyError as exc:
                        raise _Found(f"{label}: its offered_qos_profiles (QoS YAML) lacks the field {exc.args[0]!r}") from None
                    except Exception as exc:
                        raise _Found(f"{label}: its offered_qos_profiles (QoS YAML) cannot be read ({_short(exc)})") from None


class _Found(Exception):
    pass


def _short(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:160] + " ..."


def _text(mem: memoryview, span: tuple[int, int], what: str) -> str:
    raw = bytes(mem[span[0] : span[0] + span[1]])
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _Found(f"{what} is not valid UTF-8 (byte 0x{raw[exc.start]:02x} at position {exc.start})") from None


def _string_map(mem: memoryview, span: tuple[int, int], what: str) -> dict[str, str]:
    out: dict[str, str] = {}
    pos, end = span[0], span[0] + span[1]
    while pos < end:
        parts = []
        for _ in range(2):
            n = _uint(mem, pos, 4) if pos + 4 <= end else -1
            if n < 0 or pos + 4 + n > end:
                raise _Found(f"{what}: a key or value length runs past the map's end (damaged)")
            parts.append(_text(mem, (pos + 4, n), what))
            pos += 4 + n
        out[parts[0]] = parts[1]
    return out


__all__ = ["DEFAULT_LIMIT_MB", "LIMIT_ENV", "check_mcap", "check_ros1", "check_structure", "explain_open_error", "record_limit",
           "too_large"]
