"""Vectorised decoding of raw messages: many messages at once, no per-message objects.

The hot path of the reading layer. A batch of raw messages (``bytes`` from rosbags'
``AnyReader.messages()``) is joined into one ``uint8`` buffer; a :class:`_Cursor` walks
all messages in lock-step, one field at a time, with numpy gathers at per-message offsets
(variable-length strings such as ``header.frame_id`` give each message its own offsets).

Both wire formats are handled: ROS 2 CDR (4-byte encapsulation header, little endian,
alignment to the field size counted from the end of the encapsulation header) and ROS 1
(packed, ``header.seq`` first, strings without the trailing NUL).

Anything unusual (big-endian CDR, a message that ends early, a string that runs past the
end) raises :class:`FastPathError`; the caller then falls back to rosbags' deserializer,
which gives the authoritative answer or error. The decoders of each message kind live in
:mod:`revtool.logs.kinds` (one module per kind, built on :class:`Cursor`);
tests/test_logs_decode.py checks every decoder against that deserializer.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class FastPathError(Exception):
    """The vectorised decoder cannot take this batch; use the deserializer."""


class Packed(Sequence[bytes]):
    """A batch of messages already laid out in one ``uint8`` buffer (the MCAP fast path
    gathers them there straight from a decompressed chunk): message ``i`` is
    ``buf[start[i] : start[i] + lens[i]]``. Indexing gives ``bytes``, so the fallback to
    rosbags' deserializer works on a packed batch as on a list of raw messages."""

    def __init__(self, buf: np.ndarray, start: np.ndarray, lens: np.ndarray, grid: np.ndarray | None = None) -> None:
        self.buf, self.start, self.lens = buf, start, lens
        self.grid = grid  # messages of one length: an (M, L) view of them in buf (any row stride), or None

    @classmethod
    def rows(cls, rows: np.ndarray) -> Packed:
        """M messages of one length L: the rows of a contiguous (M, L) array."""
        m, length = rows.shape
        return cls(rows.reshape(-1), np.arange(m, dtype=np.int64) * length, np.full(m, length, np.int64), rows)

    @classmethod
    def strided(cls, buf: np.ndarray, first: int, step: int, m: int, length: int) -> Packed:
        """M messages of one length L evenly spaced in ``buf`` (``step`` bytes apart from
        offset ``first``), decoded where they are: no copy."""
        grid = np.lib.stride_tricks.as_strided(buf[first:], shape=(m, length), strides=(step, 1), writeable=False)
        return cls(buf, first + np.arange(m, dtype=np.int64) * step, np.full(m, length, np.int64), grid)

    def __len__(self) -> int:
        return len(self.start)

    def __getitem__(self, i):  # type: ignore[no-untyped-def]
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        s = int(self.start[i])
        return self.buf[s : s + int(self.lens[i])].tobytes()


class Cursor:
    """Walks a batch of messages field by field.

    When every message of the batch has the same length and the cursor sits at the same
    offset in each (the usual case: fixed ``frame_id``, fixed beam count), the batch is one
    (M, length) view and the offset a Python int (``self.off``): each field is one slice,
    no per-message offset arrays. A field that differs between messages (a string length)
    switches to per-message offsets (``self.pos``).
    """

    def __init__(self, raws: Sequence[bytes | memoryview], ros1: bool) -> None:
        if not raws:
            raise FastPathError("empty batch")
        if isinstance(raws, Packed):
            lens, self.buf, self.start = raws.lens, raws.buf, raws.start
        else:
            lens = np.fromiter(map(len, raws), np.int64, len(raws))
            self.buf = np.frombuffer(b"".join(raws), np.uint8)
            self.start = np.zeros(len(raws), np.int64)
            np.cumsum(lens[:-1], out=self.start[1:])
        self.lens = lens
        self.end = self.start + lens
        self.ros1 = ros1
        self.hdr = 0 if ros1 else 4
        if not ros1:
            if lens.min() < 4:
                raise FastPathError("message shorter than the CDR header")
            grid = raws.grid if isinstance(raws, Packed) else None
            b0, b1 = (grid[:, 0], grid[:, 1]) if grid is not None else (self.buf[self.start], self.buf[self.start + 1])
            if (b0 != 0).any() or (b1 != 1).any():
                raise FastPathError("not little-endian CDR")
        self.base = self.start + self.hdr
        self.length = int(lens[0])
        self.off: int | None = None
        self._pos = self.base.copy()
        if isinstance(raws, Packed):
            if raws.grid is not None:
                self.rows, self.off = raws.grid, self.hdr
        elif len(self.buf) == len(lens) * self.length and np.all(lens == self.length):
            self.rows = self.buf.reshape(len(lens), self.length)
            self.off = self.hdr

    @property
    def pos(self) -> np.ndarray:
        """(M,) absolute offsets of the cursor in the joined buffer."""
        return np.asarray(self.start + self.off) if self.off is not None else self._pos

    @pos.setter
    def pos(self, value: np.ndarray) -> None:
        self._pos = value
        self.off = None

    def align(self, size: int) -> None:
        if not self.ros1 and size > 1:
            if self.off is not None:
                self.off = self.hdr + (self.off - self.hdr + size - 1) // size * size
                return
            off = self._pos - self.base
            self._pos = self.base + (off + size - 1) // size * size

    def _check(self, nbytes: np.ndarray | int) -> None:
        if self.off is not None:
            if isinstance(nbytes, int):
                if self.off + nbytes > self.length:
                    raise FastPathError("message ends early")
            elif (self.off + nbytes > self.length).any():
                raise FastPathError("message ends early")
        elif (self._pos + nbytes > self.end).any():
            raise FastPathError("message ends early")

    def advance(self, nbytes: np.ndarray) -> None:
        """Move on by (M,) per-message byte counts (checked)."""
        if self.off is not None:
            first = int(nbytes[0])
            if (nbytes == first).all():
                self._check(first)
                self.off += first
                return
        self._check(nbytes)
        self.pos = self.pos + nbytes

    def take(self, dtype: str, count: int = 1) -> np.ndarray:
        """(M, count) values of ``dtype`` at the cursor, aligned (CDR) and advanced.

        May be a read-only view into the batch buffer: copy before modifying.
        """
        size = np.dtype(dtype).itemsize
        self.align(size)
        nbytes = size * count
        self._check(nbytes)
        if self.off is not None:
            # No copy on the common path: a (read-only) view into the joined buffer.
            rows = self.rows[:, self.off : self.off + nbytes]
            self.off += nbytes
        elif nbytes >= 16:  # one window per message: no (M, nbytes) int64 index (8x the data)
            rows = np.lib.stride_tricks.sliding_window_view(self.buf, nbytes)[self._pos]
            self._pos = self._pos + nbytes
        else:
            rows = self.buf[self._pos[:, None] + np.arange(nbytes)]
            self._pos = self._pos + nbytes
        return rows.view(dtype)

    def scalar(self, dtype: str) -> np.ndarray:
        return self.take(dtype, 1)[:, 0]

    def skip_string(self) -> np.ndarray:
        """Skip a string; return its byte length (without NUL)."""
        n = self.scalar("<u4").astype(np.int64)
        if not self.ros1 and (n < 1).any():
            raise FastPathError("CDR string without NUL")
        self.advance(n)  # checked there
        return n if self.ros1 else n - 1

    def strings(self) -> list[str]:
        """Decode a string field (one Python str per message: use for small batches only)."""
        n = self.scalar("<u4").astype(np.int64)
        self._check(n)
        body = n - (0 if self.ros1 else 1)
        if np.any(body < 0):
            raise FastPathError("CDR string without NUL")
        out = [bytes(self.buf[p : p + k]).decode("utf-8", "replace") for p, k in zip(self.pos, body, strict=True)]
        self.pos = self.pos + n
        return out

    def short_strings(self, max_len: int = 64) -> np.ndarray:
        """A short string field (a label) as an (M,) fixed-width bytes array, vectorised."""
        n = self.scalar("<u4").astype(np.int64)
        self._check(n)
        body = n - (0 if self.ros1 else 1)
        if np.any(body < 0) or np.any(body > max_len):
            raise FastPathError("CDR string without NUL, or longer than a label")
        width = max(int(body.max()), 1)
        cols = np.arange(width)
        idx = np.minimum(self.pos[:, None] + cols, len(self.buf) - 1)
        chars = np.where(cols < body[:, None], self.buf[idx], 0).astype(np.uint8)
        self.advance(n)
        return np.ascontiguousarray(chars).view(f"S{width}").reshape(-1)

    def header(self) -> np.ndarray:
        """std_msgs/Header: return the stamp as int ns."""
        if self.ros1:
            self.scalar("<u4")  # seq
            sec = self.scalar("<u4").astype(np.int64)
        else:
            sec = self.scalar("<i4").astype(np.int64)
        nsec = self.scalar("<u4").astype(np.int64)
        self.skip_string()
        return sec * 1_000_000_000 + nsec

    def time(self) -> np.ndarray:
        sec = self.scalar("<u4" if self.ros1 else "<i4").astype(np.int64)
        return sec * 1_000_000_000 + self.scalar("<u4").astype(np.int64)

    def done(self, exact: bool = True) -> None:
        if exact and self.off is not None:  # every message of one length, the cursor at one offset
            slack = self.length - self.off
            if slack and (self.ros1 or slack < 0 or slack >= 8):
                raise FastPathError("unexpected trailing bytes")
        elif exact and not np.all(self.pos == self.end):
            # CDR may pad the end to 4 (or 8) bytes; anything more means another layout.
            slack = self.end - self.pos
            if self.ros1 or np.any((slack < 0) | (slack >= 8)):
                raise FastPathError("unexpected trailing bytes")


__all__ = ["Cursor", "FastPathError", "Packed"]
