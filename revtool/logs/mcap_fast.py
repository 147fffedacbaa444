"""The MCAP fast path of the reading layer: a few topics straight from the chunks.

rosbags' ``AnyReader`` hands every message over as a Python ``bytes`` object, one at a
time. For an indexed MCAP file (a single ``.mcap`` or a ROS 2 bag directory with one
``.mcap`` storage file) this module reads the messages of the wanted topics itself, on the
``mcap`` library's records (its summary reader for the channels and chunk indexes, its
``Chunk`` record reader): each chunk that holds a wanted message is decompressed once, the
chunk's message indexes give every message's offset, and the messages of one topic are
gathered with one numpy pass into the rows of a staging array, which
:mod:`revtool.logs.decode` decodes batch by batch. No object per message.

rosbags stays the reference. The fast path reads only what rosbags would read the same
way, message for message, in the same order: ``rosbags`` sorts each chunk's messages by log
time and merges the chunks by ``(log time, chunk offset)``, so a topic whose messages are in
file order with non-decreasing log times comes out in file order. Anything else raises
:class:`NotCovered` and the caller reads the file with rosbags instead, which gives the
authoritative result or error:

- no summary, no chunk indexes, no message indexes, an unknown compression;
- a chunk whose CRC, size, record layout or message indexes disagree (every record of a
  chunk read here is accounted for: the indexed messages tile the chunk, and the records
  between them are not messages);
- a message outside its chunk's time range, log times that go back within a topic, a
  topic with a channel rosbags would not map to it, a non-CDR channel.

tests/test_logs_fast.py compares this path with rosbags' on every scenario's reference
log, the real MCAP bag and damaged files.
"""

from __future__ import annotations

import contextlib
import mmap
import threading
import weakref
from collections.abc import Callable, Collection, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.reader import SeekingReader
from mcap.records import Chunk
from numpy.lib.stride_tricks import as_strided, sliding_window_view

from revtool.logs.decode import Packed

try:  # ISA-L's CRC-32: the same checksum as zlib's, several times faster
    from isal.isal_zlib import crc32
except ImportError:  # pragma: no cover - isal is a dependency; zlib where it has no wheel
    from zlib import crc32

OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
MESSAGE_HEADER = 22  # channel_id u16, sequence u32, log_time u64, publish_time u64
STAGE_BYTES = 8 << 20  # messages of one topic gathered before a batch is decoded
DIRECT_BYTES = 1024  # messages this long (and evenly spaced) are decoded in their chunk, one batch per chunk

Feed = Callable[[Packed, np.ndarray], None]
"""Receives one batch of a topic's messages and their log times (int64 ns), in order."""


class NotCovered(Exception):  # a signal to fall back, not an error
    """The fast path does not cover this file (or this part of it): read it with rosbags."""


def storage_file(reader: Any, path: Path, topics: Collection[str]) -> Path | None:
    """The one ``.mcap`` file the fast path can read for ``reader`` (an open ``AnyReader``),
    or None when the log is not covered (not MCAP, several storage files, compressed bag files,
    a topic whose bag metadata rosbags would not match to the storage's channel)."""
    readers = getattr(reader, "readers", None)
    if not reader.is2 or not readers or len(readers) != 1:
        return None
    storage = getattr(readers[0], "storage", None)
    if path.is_file():
        return path if path.suffix == ".mcap" else None
    # A ROS 2 bag directory: rosbags maps the metadata.yaml topics onto the storage's
    # channels by (topic, type, serialization format and QoS, type hash).
    meta = getattr(storage, "metadata", None)
    if meta is None or getattr(meta, "compression_mode", True):  # '' or None: not compressed
        return None
    storages = getattr(storage, "storages", None)
    if not storages or len(storages) != 1:
        return None
    inner = storages[0]
    file = getattr(inner, "path", None)
    if not isinstance(file, Path) or file.suffix != ".mcap":
        return None
    outer_conns = [c for c in reader.connections if c.topic in topics]
    inner_conns = [c for c in inner.connections if c.topic in topics]
    for topic in topics:
        outer = [c for c in outer_conns if c.topic == topic]
        inner_t = [c for c in inner_conns if c.topic == topic]
        if len(outer) != 1 or len(inner_t) != 1:
            return None
        o, i = outer[0], inner_t[0]
        if (o.msgtype, o.ext) != (i.msgtype, i.ext) or (o.digest and i.digest and o.digest != i.digest):
            return None
    return file


# -- the file ---------------------------------------------------------------------------


class _View:
    """A read-only file-like view of a memory map: ``read`` returns memoryview slices (no copy)."""

    def __init__(self, mem: memoryview, pos: int) -> None:
        self.mem, self.pos = mem, pos

    def read(self, n: int) -> memoryview:
        out = self.mem[self.pos : self.pos + n]
        self.pos += len(out)
        return out


@dataclass(frozen=True)
class _ChunkPlan:
    """What to take from one chunk: per wanted channel, its messages' offsets and log times."""

    index: Any  # mcap.records.ChunkIndex
    wanted: dict[int, np.ndarray]  # channel id -> (n, 2) uint64 (log_time, offset), sorted by offset
    offsets: np.ndarray  # every indexed message of the chunk (all channels), sorted
    channels: np.ndarray  # their channel ids
    times: np.ndarray  # their log times


def _u64(mem: memoryview, off: int) -> int:
    return int.from_bytes(mem[off : off + 8], "little")


def _message_indexes(mem: memoryview, ci: Any) -> dict[int, np.ndarray]:
    """The chunk's MessageIndex records, {channel id: (n, 2) uint64 (log_time, offset)}.

    They must tile the message-index section after the chunk exactly (rosbags counts each
    channel's messages from the gaps between these records' offsets)."""
    first = ci.chunk_start_offset + ci.chunk_length
    end = first + ci.message_index_length
    if end > len(mem) or not ci.message_index_offsets:
        raise NotCovered("chunk without message indexes")
    out: dict[int, np.ndarray] = {}
    pos = first
    for offset, cid in sorted((o, c) for c, o in ci.message_index_offsets.items()):
        if offset != pos or pos + 15 > end or mem[pos] != OP_MESSAGE_INDEX:
            raise NotCovered("message index records do not tile their section")
        length = _u64(mem, pos + 1)
        n_bytes = int.from_bytes(mem[pos + 11 : pos + 15], "little")
        if int.from_bytes(mem[pos + 9 : pos + 11], "little") != cid or length != 6 + n_bytes or n_bytes % 16:
            raise NotCovered("inconsistent message index record")
        if pos + 9 + length > end:
            raise NotCovered("message index runs past its section")
        entries = np.frombuffer(mem, "<u8", count=n_bytes // 8, offset=pos + 15).reshape(-1, 2)
        o = entries[:, 1]
        out[cid] = entries if (o[1:] >= o[:-1]).all() else entries[np.argsort(o, kind="stable")]
        pos += 9 + length
    if pos != end:
        raise NotCovered("message index section has unindexed bytes")
    return out


def _plan(mem: memoryview, summary: Any, channels: Mapping[int, str]) -> list[_ChunkPlan]:
    """The chunks holding wanted messages, in file order, with the checks that make the
    fast path read exactly what rosbags reads."""
    indexes = sorted(summary.chunk_indexes, key=lambda ci: ci.chunk_start_offset)
    starts = [ci.chunk_start_offset for ci in indexes]
    if not indexes or len(set(starts)) != len(starts):
        raise NotCovered("no chunk index, or a chunk listed twice")
    plans = []
    last: dict[str, int] = {}
    for ci in indexes:
        if ci.compression not in ("", "zstd", "lz4"):
            raise NotCovered(f"chunk compression {ci.compression!r}")
        if not any(c in channels for c in ci.message_index_offsets):
            continue  # no wanted message here (rosbags selects chunks by these keys too)
        idx = _message_indexes(mem, ci)
        wanted = {c: e for c, e in idx.items() if c in channels and len(e)}
        if not wanted:
            continue  # rosbags skips such chunks too
        for cid, e in wanted.items():
            t = e[:, 0]
            if int(t.min()) < ci.message_start_time or int(t.max()) > ci.message_end_time:
                raise NotCovered("a message outside its chunk's time range")
            topic = channels[cid]
            if (t[1:] < t[:-1]).any() or int(t[0]) < last.get(topic, -(2**63)):
                raise NotCovered(f"{topic}: log times not in file order")
            last[topic] = int(t[-1])
        # Two channels of one topic in one chunk would interleave by time: not covered.
        topics_here = [channels[c] for c in wanted]
        if len(set(topics_here)) != len(topics_here):
            raise NotCovered("several channels of one topic in a chunk")
        entries = list(idx.values())
        offsets = np.concatenate([e[:, 1] for e in entries]).astype(np.int64)
        times = np.concatenate([e[:, 0] for e in entries])
        ids = np.repeat(np.fromiter(idx, np.int64, len(idx)), [len(e) for e in entries])
        if len(entries) > 1:
            order = np.argsort(offsets, kind="stable")
            offsets, times, ids = offsets[order], times[order], ids[order]
        plans.append(_ChunkPlan(ci, wanted, offsets, ids, times))
    return plans


_local = threading.local()


def _zstd() -> Any:
    """This thread's zstd decompression context, made once (each ``ZstdDecompressor``
    allocates one; an instance must not be shared between threads)."""
    d = getattr(_local, "zstd", None)
    if d is None:
        import zstandard

        d = _local.zstd = zstandard.ZstdDecompressor()
    return d


def _decompress(chunk: Chunk, size: int) -> bytes | memoryview:
    if chunk.compression == "zstd":
        out: bytes = _zstd().decompress(chunk.data, max_output_size=size)
        return out
    if chunk.compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(chunk.data)  # type: ignore[no-any-return]
    return bytes(chunk.data)  # a copy: nothing may view the map afterwards


# The summary section parsed for a scope (an open reader): the log check and each topic
# read of one read use it, parsed once.
_summaries: weakref.WeakKeyDictionary[Any, tuple[tuple[Any, ...], Any]] = weakref.WeakKeyDictionary()


def read_summary(fh: Any, file: Path, scope: Any = None) -> Any:
    """The ``mcap`` summary of the open file ``fh`` (None without one), parsed once per ``scope``."""
    st = file.stat()
    key = (str(file), st.st_size, st.st_mtime_ns)
    cached = _summaries.get(scope) if scope is not None else None
    if cached is not None and cached[0] == key:
        return cached[1]
    fh.seek(0)
    out = SeekingReader(fh).get_summary()
    if scope is not None:
        _summaries[scope] = (key, out)
    return out


# The last chunk decompressed for a scope (an open reader): the run info's chunk is read
# again at once for the steps, and is then decompressed only once per read.
_last_chunk: weakref.WeakKeyDictionary[Any, tuple[tuple[Any, ...], bytes]] = weakref.WeakKeyDictionary()


def _records(mem: memoryview, plan: _ChunkPlan, file_id: tuple[Any, ...], scope: Any) -> np.ndarray:
    """The chunk's decompressed records as uint8, checked against its index and CRC."""
    ci = plan.index
    key = (*file_id, ci.chunk_start_offset)
    cached = _last_chunk.get(scope) if scope is not None else None
    if cached is not None and cached[0] == key:
        buf = np.frombuffer(cached[1], np.uint8)
        _check_tiling(buf, plan)
        return buf
    if mem[ci.chunk_start_offset] != OP_CHUNK:
        raise NotCovered("chunk index points at no chunk")
    chunk = Chunk.read(ReadDataStream(_View(mem, ci.chunk_start_offset + 9)))  # type: ignore[arg-type]
    if (chunk.compression, len(chunk.data), chunk.uncompressed_size) != (ci.compression, ci.compressed_size, ci.uncompressed_size):
        raise NotCovered("chunk record and chunk index disagree")
    raw = _decompress(chunk, ci.uncompressed_size)
    if len(raw) != ci.uncompressed_size:
        raise NotCovered("chunk size mismatch")
    if chunk.uncompressed_crc and crc32(raw) != chunk.uncompressed_crc:
        raise NotCovered("chunk CRC mismatch")
    if scope is not None:
        _last_chunk[scope] = (key, bytes(raw))
    buf = np.frombuffer(raw, np.uint8)
    _check_tiling(buf, plan)
    return buf


def _field(buf: np.ndarray, dtype: str) -> np.ndarray:
    """The ``dtype`` value starting at each byte of ``buf``: ``_field(buf, "<u8")[k]`` is the
    little-endian u64 at offset ``k`` (an unaligned strided view, no copy)."""
    size = np.dtype(dtype).itemsize
    return np.ndarray((max(len(buf) - size + 1, 0),), dtype, buffer=buf, strides=(1,))


def _check_tiling(buf: np.ndarray, plan: _ChunkPlan) -> None:
    """Every indexed offset holds a message record of its channel and log time, and the
    bytes between message records are whole records that are not messages: the messages a
    record-by-record walk (rosbags) finds are exactly the indexed ones."""
    offs, size = plan.offsets, len(buf)
    if len(offs) == 0 or offs[0] < 0 or offs[-1] + 9 + MESSAGE_HEADER > size:
        raise NotCovered("message offsets outside the chunk")
    # Each message record's head (opcode, length, channel id, sequence, log time) in one gather.
    head = as_strided(buf, shape=(size - 22, 23), strides=(1, 1), writeable=False)[offs]
    length = head[:, 1:9].view("<u8")[:, 0]
    bad = (head[:, 0] != OP_MESSAGE) | (length < MESSAGE_HEADER) | (length > size)
    bad |= head[:, 9:11].view("<u2")[:, 0] != plan.channels
    bad |= head[:, 15:23].view("<u8")[:, 0] != plan.times
    if bad.any():
        raise NotCovered("message index disagrees with the chunk's records")
    u64 = _field(buf, "<u8")
    ends = offs + 9 + length.astype(np.int64)
    if ends[-1] > size or (offs[1:] < ends[:-1]).any():
        raise NotCovered("overlapping message records")
    gaps = np.flatnonzero(offs[1:] > ends[:-1])
    spans = [(0, int(offs[0])), *((int(ends[g]), int(offs[g + 1])) for g in gaps.tolist()), (int(ends[-1]), size)]
    for pos, stop in spans:
        while pos < stop:  # schema and channel records (a few, in the first chunks)
            if pos + 9 > stop or buf[pos] == OP_MESSAGE:
                raise NotCovered("an unindexed message or a broken record in a chunk")
            pos += 9 + int(u64[pos + 1])
        if pos != stop:
            raise NotCovered("a record runs into the next message")


# -- gathering one topic's messages -------------------------------------------------------


class _Gather:
    """Collects one topic's messages (equal lengths: rows of a staging array) into batches."""

    def __init__(self, feed: Feed) -> None:
        self.feed = feed
        self.stage: np.ndarray | None = None
        self.times: list[np.ndarray] = []
        self.k = 0

    def add(self, buf: np.ndarray, data_off: np.ndarray, lens: np.ndarray, times: np.ndarray) -> None:
        length = int(lens[0])
        if np.any(lens != length):  # variable lengths (a rare layout): one batch where the messages are
            # (the chunk's buffer is this read's own copy; a gathered copy would cost an int64
            # index per byte: 9x the chunk for one large message)
            self.flush()
            self.feed(Packed(buf, data_off.astype(np.int64), lens.astype(np.int64)), times)
            return
        step = int(data_off[1] - data_off[0]) if len(data_off) > 1 else length
        even = length > 0 and step >= length and bool(np.all(np.diff(data_off) == step))
        if even and length >= DIRECT_BYTES:
            # Large messages evenly spaced (scans between small messages of fixed sizes):
            # decoded straight from the chunk, no staging copy.
            self.flush()
            self.feed(Packed.strided(buf, int(data_off[0]), step, len(lens), length), times)
            return
        if self.stage is not None and (self.stage.shape[1] != length or len(self.stage) < len(lens)):
            self.flush()
            self.stage = None
        if self.stage is None:
            # Reused from batch to batch (its pages faulted in once, warm in the cache): the
            # feeds copy what they keep.
            self.stage = np.empty((max(len(lens), STAGE_BYTES // max(length, 1)), length), np.uint8)
        if self.k + len(lens) > len(self.stage):
            self.flush()
            return self.add(buf, data_off, lens, times)
        rows = self.stage[self.k : self.k + len(lens)]
        if even:
            # Evenly spaced messages (one topic interleaved with others of fixed sizes, the
            # usual layout): one strided view, copied in one pass.
            rows[...] = as_strided(buf[int(data_off[0]) :], shape=rows.shape, strides=(step, 1), writeable=False)
        else:
            rows[...] = sliding_window_view(buf, length)[data_off] if length else 0
        self.times.append(times)
        self.k += len(lens)

    def flush(self) -> None:
        if self.stage is not None and self.k:
            self.feed(Packed.rows(self.stage[: self.k]), np.concatenate(self.times).astype(np.int64))
        self.times, self.k = [], 0


@contextmanager
def _mapped(file: Path) -> Iterator[tuple[Any, memoryview]]:
    """The open file and a memoryview of its memory map (page cache, no copy)."""
    with file.open("rb") as fh:
        if fh.seek(0, 2) == 0:
            raise NotCovered("empty file")
        fh.seek(0)
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        mem = memoryview(mm)
        try:
            yield fh, mem
        finally:
            # Everything handed out is a copy; a view still alive (an exception's traceback)
            # keeps the map open until it is collected.
            with contextlib.suppress(BufferError):
                mem.release()
                mm.close()


def read_topics(file: Path, topics: Mapping[str, str], feeds: Mapping[str, Feed],
                on_progress: Callable[[int, int], None] | None = None, scope: Any = None) -> None:
    """Feed every message of ``topics`` ({topic: msgtype}) in ``file`` to ``feeds[topic]``,
    batch by batch in rosbags' order; raise :class:`NotCovered` where the fast path cannot
    guarantee that. The batches hold copies: nothing refers to the file afterwards. Reads
    with the same ``scope`` (the open reader of one read) share the last decompressed chunk."""
    with _mapped(file) as (fh, mem):
        file_id = (str(file),)
        summary = read_summary(fh, file, scope)
        if summary is None:
            raise NotCovered("no summary section")
        channels: dict[int, str] = {}
        for cid, ch in summary.channels.items():
            if ch.topic not in topics:
                continue
            schema = summary.schemas.get(ch.schema_id)
            if ch.message_encoding != "cdr" or schema is None or schema.name != topics[ch.topic]:
                raise NotCovered(f"{ch.topic}: channel {cid} is not CDR of {topics[ch.topic]}")
            channels[cid] = ch.topic
        plans = _plan(mem, summary, channels)
        total = sum(len(e) for p in plans for e in p.wanted.values())
        gathers = {t: _Gather(feeds[t]) for t in topics}
        done = 0
        for plan in plans:
            buf = _records(mem, plan, file_id, scope)
            for cid, entries in plan.wanted.items():
                off = entries[:, 1].astype(np.int64)
                lens = _field(buf, "<u8")[off + 1].astype(np.int64) - MESSAGE_HEADER
                gathers[channels[cid]].add(buf, off + 9 + MESSAGE_HEADER, lens, entries[:, 0])
                done += len(entries)
            if on_progress is not None:
                on_progress(done, total)
        for g in gathers.values():
            g.flush()


def first_message(file: Path, topic: str, msgtype: str, scope: Any = None) -> bytes | None:
    """The raw bytes of the first message of ``topic`` in ``file`` (None if it has none)."""
    got: list[bytes] = []

    def keep(batch: Packed, times: np.ndarray) -> None:
        if not got:
            got.append(batch[0])

    read_topics(file, {topic: msgtype}, {topic: keep}, scope=scope)
    return got[0] if got else None


__all__ = ["Feed", "NotCovered", "first_message", "read_summary", "read_topics", "storage_file"]
