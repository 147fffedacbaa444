"""Checking a log's summary and index against themselves, before anything is read from them.

rosbags (and the MCAP fast path) read a log through its summary and index; a damaged or
edited one would silently give wrong results (a negative duration, 10¹² messages, a topic
gone, every message of a chunk twice). What can be verified without reading the messages
is verified here, once per opened log (:func:`check_log`, called by the reading layer and by
``inspect``):

MCAP (a ``.mcap`` file, or the ``.mcap`` storage of a ROS 2 bag):

- the summary section's CRC (the footer's ``summary_crc``, when the writer set one):
  a mismatch is an **error** — the summary cannot be trusted;
- every channel that the chunk indexes give messages must be described by the summary
  (a removed channel record would drop its topic), and every channel's schema must exist:
  an **error**;
- the statistics record (message count, per-channel counts, time range) against the
  message indexes: a disagreement is a **warning** (the log is read through its data and
  indexes; ``inspect`` shows the counts and times of the indexes and lists the warning).

ROS 1 bags: a chunk listed twice in the index, a message indexed twice, or a chunk whose
index data disagree with its chunk-info counts are an **error** (rosbags would yield those
messages twice: the 45-step TurtleBot3 sample bag read as 303 steps).

ROS 2 ``.db3`` bags are read by SQL queries over their rows; there is no separate index
to disagree with, so nothing is checked here.
"""

from __future__ import annotations

import struct
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from revtool.core.errors import InconsistentLogError, LogError

_FOOTER = 1 + 8 + 8 + 8 + 4  # opcode, record length, summary_start, summary_offset_start, summary_crc
_MAGIC = 8
_OP_FOOTER = 0x02
_OP_MESSAGE_INDEX = 0x07
_MESSAGE_HEADER = 22  # a message record's channel id, sequence, log and publish times


@dataclass(frozen=True)
class LogCheck:
    """What :func:`check_log` found (errors are raised, not returned)."""

    warnings: tuple[str, ...] = ()
    # per-topic message counts and the time range from the indexes, where the summary's
    # statistics disagree with them (None: the statistics agree, or there is nothing to check)
    counts: dict[str, int] | None = None
    start_ns: int | None = None
    end_ns: int | None = None
    checked: tuple[str, ...] = field(default=())  # what was verified, for inspect's JSON


def check_log(path: Path, fmt: str, reader: Any) -> LogCheck:
    """Verify an opened log's summary and index (module docstring); LogError naming the file."""
    if fmt == "mcap":
        return _check_mcap(path, reader)
    if fmt == "rosbag2-mcap":
        files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
        parts = [_check_mcap(f, reader) for f in files]
        if len(parts) == 1:
            return parts[0]
        return LogCheck(tuple(w for p in parts for w in p.warnings), None, None, None,
                        tuple(c for p in parts for c in p.checked))
    if fmt == "rosbag1":
        return _check_rosbag1(path, reader)
    return LogCheck()


# -- MCAP ---------------------------------------------------------------------------------


def _check_mcap(path: Path, reader: Any) -> LogCheck:
    from revtool.logs.mcap_fast import read_summary

    try:
        with path.open("rb") as fh:
            size = fh.seek(0, 2)
            if size < 2 * _MAGIC + _FOOTER:
                return LogCheck()
            fh.seek(size - _MAGIC - _FOOTER)
            footer = fh.read(_FOOTER)
            if footer[0] != _OP_FOOTER:
                return LogCheck()  # not a footer: rosbags has already refused or will
            length, summary_start, _, summary_crc = struct.unpack("<QQQI", footer[1:])
            footer_start = size - _MAGIC - _FOOTER
            if length != _FOOTER - 9 or summary_start == 0 or summary_start > footer_start:
                return LogCheck()
            checked = []
            if summary_crc:
                # The CRC covers the summary section and the footer up to its summary_crc field.
                fh.seek(summary_start)
                covered = fh.read(footer_start + _FOOTER - 4 - summary_start)
                if zlib.crc32(covered) != summary_crc:
                    raise InconsistentLogError(f"{path}: the MCAP summary section fails its CRC (it was modified or damaged): "
                                   "its statistics, channels and index cannot be trusted")
                checked.append("summary CRC")
            summary = read_summary(fh, path, reader)  # parsed once for the whole read
            if summary is None:
                return LogCheck(checked=tuple(checked))
            counted, start, end, index_warnings = _index_counts(fh, summary, size, path)
            # an unindexed file (rosbags scans it) has no index to compare the statistics with
            per_channel: dict[int, int] | None = counted if summary.chunk_indexes else None
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror or err})") from err
    for cid in sorted(counted):
        if cid not in summary.channels:
            raise InconsistentLogError(f"{path}: {counted[cid]} message(s) on channel {cid}, which the MCAP summary does not "
                           "describe (a channel record is missing): the log is inconsistent")
    for cid, ch in summary.channels.items():
        if ch.schema_id and ch.schema_id not in summary.schemas:
            raise InconsistentLogError(f"{path}: channel {cid} ({ch.topic}) refers to schema {ch.schema_id}, which the MCAP summary "
                           "does not hold: the log is inconsistent")
    checked.append("channels and schemas against the chunk indexes")
    stats = summary.statistics
    if stats is None or per_channel is None:
        return LogCheck(tuple(index_warnings), None, None, None, tuple(checked))
    warnings = list(index_warnings)
    total = sum(per_channel.values())
    if stats.message_count != total:
        warnings.append(f"the MCAP statistics say {stats.message_count} messages, its message indexes hold {total}")
    for cid in sorted(set(stats.channel_message_counts) | set(per_channel)):
        said, held = stats.channel_message_counts.get(cid, 0), per_channel.get(cid, 0)
        if said != held:
            topic = summary.channels[cid].topic if cid in summary.channels else f"channel {cid}"
            warnings.append(f"{topic}: the statistics say {said} messages, the indexes hold {held}")
    if total and (stats.message_start_time, stats.message_end_time) != (start, end):
        warnings.append(f"the MCAP statistics give the time range [{stats.message_start_time}, {stats.message_end_time}] ns, "
                        f"the chunk indexes [{start}, {end}] ns")
    checked.append("statistics against the message indexes")
    if not warnings:
        return LogCheck(checked=tuple(checked))
    counts: Counter[str] = Counter()
    for cid, n in per_channel.items():
        counts[summary.channels[cid].topic] += n
    return LogCheck(tuple(warnings), dict(counts), start if total else None, end if total else None, tuple(checked))


def _index_counts(fh: Any, summary: Any, size: int, path: Path) -> tuple[dict[int, int], int, int, list[str]]:
    """Messages per channel from the MessageIndex records, the chunks' time range, and a
    warning for each MessageIndex record whose declared entry count its own length, section
    or chunk contradicts (those chunks' messages are counted from the chunk instead)."""
    per: Counter[int] = Counter()
    start, end = 2**64, 0
    warnings: list[str] = []
    for ci in summary.chunk_indexes:
        has = False
        section_end = ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
        recount: list[tuple[int, str]] = []
        for cid, offset in ci.message_index_offsets.items():
            if not 0 < offset <= size - 15:
                raise InconsistentLogError(f"{path}: a chunk index points outside the file (message index at byte {offset})")
            fh.seek(offset)
            head = fh.read(15)
            op, length, channel, n_bytes = struct.unpack("<BQHI", head)
            if op != _OP_MESSAGE_INDEX or channel != cid:
                raise InconsistentLogError(f"{path}: the chunk index at byte {ci.chunk_start_offset} points at no message index of "
                               f"channel {cid}: the index is damaged")
            # Each entry is 16 bytes (log time, offset) of a message record (at least 31 bytes) of the chunk.
            if (n_bytes % 16 or length != 6 + n_bytes or offset + 9 + length > section_end
                    or n_bytes // 16 > ci.uncompressed_size // (9 + _MESSAGE_HEADER)):  # fmt: skip
                recount.append((cid, f"declares {n_bytes // 16} entries ({n_bytes} bytes) in a record of {length} bytes"))
                continue
            per[cid] += n_bytes // 16
            has = has or n_bytes > 0
        if recount:
            held = _count_chunk(fh, ci, path)
            for cid, why in recount:
                topic = summary.channels[cid].topic if cid in summary.channels else f"channel {cid}"
                warnings.append(f"{topic}: the message index of the chunk at byte {ci.chunk_start_offset} is damaged ({why}): "
                                f"its {held.get(cid, 0)} message(s) there were counted from the chunk")
                per[cid] += held.get(cid, 0)
                has = has or cid in held
        if has:
            start, end = min(start, ci.message_start_time), max(end, ci.message_end_time)
    return dict(per), (start if end else 0), end, warnings


def _count_chunk(fh: Any, ci: Any, path: Path) -> dict[int, int]:
    """Messages per channel in one chunk, from its records (decompressed; its size was checked
    against the record limit before the log was opened)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    from revtool.logs.mcap_fast import _decompress

    fh.seek(ci.chunk_start_offset + 9)
    try:
        chunk = Chunk.read(ReadDataStream(fh))
        raw = memoryview(_decompress(chunk, chunk.uncompressed_size))
    except Exception as err:
        raise LogError(f"{path}: the chunk at byte {ci.chunk_start_offset} cannot be read to recount its damaged message "
                       f"index ({type(err).__name__}: {err})") from err  # fmt: skip
    counts: Counter[int] = Counter()
    pos = 0
    while pos + 9 <= len(raw):
        op, length = raw[pos], int.from_bytes(raw[pos + 1 : pos + 9], "little")
        if op == 0x05 and pos + 11 <= len(raw):
            counts[int.from_bytes(raw[pos + 9 : pos + 11], "little")] += 1
        pos += 9 + length
    return dict(counts)


# -- ROS 1 ----------------------------------------------------------------------------------


def _check_rosbag1(path: Path, reader: Any) -> LogCheck:
    bags = [r for r in getattr(reader, "readers", ()) if hasattr(r, "chunk_infos")]
    for bag in bags:
        positions = Counter(ci.pos for ci in bag.chunk_infos)
        twice = sorted(p for p, n in positions.items() if n > 1)
        if twice:
            raise InconsistentLogError(f"{path}: the bag's index lists the chunk at byte {twice[0]} {positions[twice[0]]} times "
                           f"({len(twice)} chunk(s) listed more than once): its messages would be read twice")
        for conn in bag.connections:
            entries = bag.indexes.get(conn.id, [])
            seen = Counter((e.chunk_pos, e.offset) for e in entries)
            dup = next((k for k, n in seen.items() if n > 1), None)
            if dup is not None:
                raise InconsistentLogError(f"{path}: {conn.topic}: the message at byte {dup[1]} of the chunk at byte {dup[0]} is "
                               "indexed twice: the bag's index is inconsistent")
            per_chunk = Counter(e.chunk_pos for e in entries)
            for ci in bag.chunk_infos:
                said, held = ci.connection_counts.get(conn.id, 0), per_chunk.get(ci.pos, 0)
                if said != held:
                    raise InconsistentLogError(f"{path}: {conn.topic}: the chunk at byte {ci.pos} says {said} messages, its index "
                                   f"data {held}: the bag's index is inconsistent")
    return LogCheck(checked=("chunk infos against the index data",) if bags else ())


__all__ = ["LogCheck", "check_log"]
