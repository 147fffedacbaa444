"""Topics of one log as column arrays: the shared extraction layer of :mod:`revtool.logs.steps`
and :mod:`revtool.logs.segmented` (topic names and types, streaming and batched decoding of
messages of the kinds of :mod:`revtool.logs.kinds`, the scan range treatment (docs/design.md, 'Data contract'), states
from scan rows, NaN-step dropping). No step logic lives here; see :mod:`revtool.logs.steps`
for the range treatment's rules.
"""
from __future__ import annotations

import contextlib
import gc
import mmap
import sys
from array import array
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.digests import parse_json, versioned
from revtool.core.errors import LogError, StepTableError, TopicError
from revtool.logs import decode, kinds, mcap_fast
from revtool.logs.topicmap import check_scale, parse_channels

T_ODOM = "nav_msgs/msg/Odometry"
T_TWIST = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
T_ACTION = "revtool_msgs/msg/ActionStep"
T_STRING = "std_msgs/msg/String"
T_POINT = "geometry_msgs/msg/PointStamped"
RUN_TOPIC = "/revtool/run"
GROUND_TRUTH_TOPIC = "/ground_truth"
OBJECT_TOPIC = "/revtool/object"
ACTION_TOPIC = "/revtool/action"
BATCH = 8192
# The counted treatments in table.meta (summed over files, shown by inspect).
# Counted treatments of table.meta (summed over the logs of one table; shown by inspect).
TREATMENTS = ("dropped_nan_steps", "dropped_zero_duration_steps", "negative_ranges", "replaced_pos_inf", "replaced_neg_inf",
              "above_range_max", "dropped_partial_steps", "dropped_tiny_steps", "split_steps", "dropped_nan_odometry",
              "dropped_zero_quaternion", "dropped_backwards_odometry", "dropped_nan_cmd_vel", "dropped_unlabelled_steps",
              "stamp_mismatch_scans", "same_scan_steps")
# Decode whole batches on a worker thread too? Measured slower (bench_read.py): the decoder's
# many small numpy calls each hand the GIL back and forth with rosbags' pure-Python loop.
# Only the bulk copy into the state array runs on a worker (ScanPrep).
THREADED = False

ProgressFn = Callable[[int, int], None]


def norm_topic(name: str) -> str:
    """Topic names compare with one leading slash (ROS 1 allows ``right_scan``)."""
    return "/" + name.lstrip("/")


def topic_types(reader: Any) -> dict[str, str]:
    """{topic: msgtype} of a reader's connections."""
    return {c.topic: c.msgtype for c in reader.connections}


def topic_listing(types: dict[str, str]) -> str:
    return ", ".join(f"{t} ({ty})" for t, ty in sorted(types.items())) or "none"


def find_topic(types: dict[str, str], wanted: str | None, accept: Sequence[str], role: str, path: Path, flag: str) -> str | None:
    """The actual topic name for ``wanted`` (normalised), or the only topic of ``accept`` types.

    Returns None when nothing was asked for and no topic has an accepted type; raises
    :class:`TopicError` for a named topic that does not exist or has the wrong type, and
    for several candidates.
    """
    if wanted:
        hits = [t for t in types if norm_topic(t) == norm_topic(wanted)]
        if not hits:
            raise TopicError(f"{path}: no topic {wanted!r} ({flag}); topics: {topic_listing(types)}")
        topic = hits[0]
        if types[topic] not in accept:
            raise TopicError(f"{path}: topic {topic!r} is a {types[topic]}, not a {' or '.join(accept)} ({flag})")
        return topic
    cands = sorted(t for t, ty in types.items() if ty in accept)
    if len(cands) > 1:
        raise TopicError(f"{path}: several {role} topics ({', '.join(cands)}); choose one with {flag}")
    return cands[0] if cands else None


def state_topic(types: dict[str, str], wanted: str | None, path: Path) -> tuple[str, kinds.Kind] | None:
    """The topic holding the state and its kind: ``wanted`` (``--state-topic``, alias
    ``--scan-topic``) or the only topic of a state kind (:func:`revtool.logs.kinds.state_kinds`);
    None when nothing was asked for and the log has none. Errors as :func:`find_topic`'s."""
    accept = kinds.state_types()
    cands = sorted(t for t, ty in types.items() if ty in accept)
    labels = sorted({k.label for k in (kinds.of_type(types[t]) for t in cands) if k is not None}) or [kinds.state_kinds()[0].label]
    flag = "--scan-topic" if labels == ["LaserScan"] else "--state-topic"
    if wanted:
        hits = [t for t in types if norm_topic(t) == norm_topic(wanted)]
        if hits and types[hits[0]] not in accept:
            names = " or ".join(f"{k.types[0].replace('/msg/', '/')}" for k in kinds.state_kinds())
            raise TopicError(f"{path}: topic {hits[0]!r} is a {types[hits[0]]}, not a {names} (--state-topic)")
        topic = find_topic(types, wanted, accept, "state", path, "--state-topic")
    else:
        topic = find_topic(types, None, accept, " or ".join(labels), path, flag)
    if topic is None:
        return None
    kind = kinds.of_type(types[topic])
    assert kind is not None
    return topic, kind


def no_state_topic(types: dict[str, str], path: Path) -> TopicError:
    """The error for a log without a state topic."""
    first, *others = (k.types[0].replace("/msg/", "/") for k in kinds.state_kinds())
    nor = f" (nor a {' or '.join(others)} one)" if others else ""
    return TopicError(f"{path}: no {first} topic for the state{nor}; topics: {topic_listing(types)}")


# -- one pass over the messages ------------------------------------------------------


class _Stream:
    """Raw messages of one topic, decoded batch by batch."""

    def __init__(self, path: Path, topic: str, msgtype: str, kind: str, reader: Any, ros1: bool, on_scan: ScanPrep | None = None,
                 params: Mapping[str, Any] | None = None) -> None:
        self.path, self.topic, self.msgtype = path, topic, msgtype
        self.kind = kinds.get(kind)
        self.params: Mapping[str, Any] = params or {}
        self.reader, self.ros1 = reader, ros1
        self.raws: list[bytes] = []
        self.times = array("q")
        self.chunks: list[dict[str, np.ndarray]] = []
        self.count = 0
        self.beams: int | None = None
        self.on_scan = on_scan
        self.expected = sum(c.msgcount for c in reader.connections if c.topic == topic)
        self.pending: list[Future[None]] = []

    def flush(self, pool: ThreadPoolExecutor | None = None) -> None:
        """Hand the buffered messages to the decoder (on ``pool``'s worker thread if given)."""
        if not self.raws:
            return
        raws = self.raws[:]  # the hot loop holds self.raws.append: empty it in place
        self.raws.clear()
        first = self.count
        self.count += len(raws)
        if pool is None:
            self._process(raws, first)
            return
        # numpy releases the GIL: decoding overlaps rosbags' iteration on another core.
        while len(self.pending) >= 2:  # bound the memory held by queued batches
            self.pending.pop(0).result()
        self.pending.append(pool.submit(self._process, raws, first))

    def feed(self, batch: decode.Packed, times: np.ndarray) -> None:
        """Decode a batch gathered by the MCAP fast path (:mod:`revtool.logs.mcap_fast`)."""
        self.times.frombytes(np.ascontiguousarray(times, np.int64).tobytes())
        first = self.count
        self.count += len(batch)
        self._process(batch, first)
        # The batch is a view of the fast path's reused staging array (or of a chunk): what
        # is kept must be a copy (the decoders copy every field but the scans' ranges).
        kept = self.chunks[-1] if self.chunks else {}
        if "ranges" in kept:
            kept["ranges"] = np.array(kept["ranges"])

    def _process(self, raws: Sequence[bytes], first: int) -> None:
        kind = self.kind
        try:
            out = kind.fast(raws, self.ros1)
        except decode.FastPathError as err:
            if kind.state is not None and kind.state.widths is not None and "beam count" in str(err):
                self._beam_error(raws, first)
            out = self._slow(raws, first)
        if kind.state is not None:
            out = kind.state.rows(out, self.params)
            beams = out["ranges"].shape[1]
            if self.beams is None:
                self.beams = beams
            elif beams != self.beams:
                raise StepTableError(
                    f"{self.path}: {self.topic}: message {first} has {beams} beams, the topic's first message {self.beams}"
                )
            if self.on_scan is not None:
                out = self.on_scan(out, first, self.expected)
        self.chunks.append(out)

    def _beam_error(self, raws: Sequence[bytes], first: int) -> None:
        state = self.kind.state
        assert state is not None and state.widths is not None and state.width_of is not None
        try:
            n = state.widths(raws, self.ros1)
        except decode.FastPathError:
            n = np.array([state.width_of(self.reader.deserialize(r, self.msgtype)) for r in raws])
        self._check_declared(raws, first, n)
        ref = self.beams if self.beams is not None else int(n[0])
        bad = int(np.flatnonzero(n != ref)[0])
        raise StepTableError(
            f"{self.path}: {self.topic}: message {first + bad} has {int(n[bad])} beams, the topic's first message {ref}"
        )

    def _check_declared(self, raws: Sequence[bytes], first: int, n: np.ndarray) -> None:
        """A LaserScan whose declared ``ranges`` length needs more bytes than the message holds
        is damaged (its length field), whatever beam count it claims: say so."""
        lens = np.fromiter((len(r) for r in raws), np.int64, len(raws)) if not isinstance(raws, decode.Packed) else raws.lens
        over = np.flatnonzero(n * 4 > lens)
        if len(over):
            k = int(over[0])
            raise LogError(f"{self.path}: {self.topic}: message {first + k} declares {int(n[k])} ranges ({int(n[k]) * 4} bytes) "
                           f"but holds only {int(lens[k])} bytes: its ranges length field is damaged")

    def _slow(self, raws: Sequence[bytes], first: int) -> dict[str, np.ndarray]:
        msgs = []
        for i, raw in enumerate(raws):
            try:
                msgs.append(self.reader.deserialize(raw, self.msgtype))
            except Exception as err:  # rosbags raises assorted errors on damaged bytes
                widths = self.kind.state.widths if self.kind.state is not None else None
                if widths is not None:
                    with contextlib.suppress(decode.FastPathError):
                        self._check_declared([raw], first + i, widths([raw], self.ros1))
                raise LogError(f"{self.path}: {self.topic}: message {first + i} cannot be decoded ({type(err).__name__}: {err})") from err
        return self.kind.objects(msgs)

    def result(self) -> dict[str, np.ndarray]:
        self.flush()
        for fut in self.pending:
            fut.result()  # in order: the first failure is raised here
        self.pending = []
        t = np.frombuffer(self.times, np.int64).copy() if len(self.times) else np.zeros(0, np.int64)
        if not self.chunks:
            return {"t": t}
        out = {k: np.concatenate([c[k] for c in self.chunks]) for k in self.chunks[0] if k != "ranges"}
        if self.on_scan is not None:
            out["ranges"], out["nan_row"] = self.on_scan.ranges()
        elif "ranges" in self.chunks[0]:
            # One pass: float32 chunks straight into the float64 array the table uses.
            rows = sum(len(c["ranges"]) for c in self.chunks)
            ranges = np.empty((rows, self.chunks[0]["ranges"].shape[1]), np.float64)
            k = 0
            for c in self.chunks:
                ranges[k : k + len(c["ranges"])] = c["ranges"]
                k += len(c["ranges"])
            out["ranges"] = ranges
        self.chunks = []
        out["t"] = t
        return out


def collect_topics(reader: Any, path: Path, wanted: dict[str, str], on_progress: ProgressFn | None, on_scan: Any = None,
                   state_params: Mapping[str, Any] | None = None) -> dict[str, dict[str, np.ndarray]]:
    """Read the messages of ``wanted`` {topic: kind name (:mod:`revtool.logs.kinds`)} in one
    pass; decoded arrays per topic. A state kind's rows go through ``on_scan`` (a
    :class:`ScanPrep`); ``state_params`` (the run info's ``state`` object) reach its
    :class:`revtool.logs.kinds.StateSource`.

    An indexed MCAP log goes through the fast path (:mod:`revtool.logs.mcap_fast`); where
    that does not cover the file, or anything about it is unusual (an error included),
    rosbags reads it, as the reference.
    """
    multi = _shared_topics(reader, wanted)
    if multi:  # rare: a topic on several connections is read (and checked) by rosbags
        return _collect_rosbags(reader, path, wanted, on_progress, on_scan, multi, state_params)
    file = mcap_fast.storage_file(reader, path, wanted) if wanted else None
    if file is not None:
        try:
            return _collect_fast(reader, path, file, wanted, on_progress, on_scan, state_params)
        except Exception:  # rosbags gives the authoritative answer or error
            if on_scan is not None:
                on_scan.reset()
    return _collect_rosbags(reader, path, wanted, on_progress, on_scan, None, state_params)


def _streams(reader: Any, path: Path, wanted: dict[str, str], on_scan: Any, params: Mapping[str, Any] | None) -> dict[str, _Stream]:
    types = topic_types(reader)
    ros1 = not reader.is2
    return {t: _Stream(path, t, types[t], k, reader, ros1, on_scan if kinds.get(k).state is not None else None, params)
            for t, k in wanted.items()}


def _collect_fast(reader: Any, path: Path, file: Path, wanted: dict[str, str], on_progress: ProgressFn | None, on_scan: Any,
                  params: Mapping[str, Any] | None) -> dict[str, dict[str, np.ndarray]]:
    streams = _streams(reader, path, wanted, on_scan, params)
    if on_scan is not None:
        on_scan.threaded = False  # the fast path's margin must not rest on a helper thread
    mcap_fast.read_topics(file, {t: s.msgtype for t, s in streams.items()}, {t: s.feed for t, s in streams.items()}, on_progress,
                          scope=reader)
    return {t: s.result() for t, s in streams.items()}


def _shared_topics(reader: Any, wanted: dict[str, str]) -> set[str]:
    """The wanted topics that more than one connection (channel) of the log carries."""
    from collections import Counter

    counts = Counter(c.topic for c in reader.connections if c.topic in wanted)
    return {t for t, n in counts.items() if n > 1}


def _check_shared(path: Path, topic: str, spans: dict[int, list[int]]) -> None:
    """Several connections of one topic are one stream when they follow each other in time (a
    driver restarted); interleaved, they are two sources under one name, and which one holds
    the state (or the motion) is ambiguous: an error."""
    order = sorted((lo, hi, cid, n) for cid, (lo, hi, n) in spans.items())
    lo1, hi1, c1, n1 = order[0]
    for lo2, hi2, c2, n2 in order[1:]:
        if lo2 > hi1:
            lo1, hi1, c1, n1 = lo2, hi2, c2, n2
            continue
        raise TopicError(f"{path}: {topic} is on {len(spans)} connections (channels) whose messages interleave in time "
                         f"(connection {c1}: {n1} messages over [{lo1 * 1e-9:.3f}, {hi1 * 1e-9:.3f}] s; connection {c2}: "
                         f"{n2} over [{lo2 * 1e-9:.3f}, {hi2 * 1e-9:.3f}] s): which one to read is ambiguous; "
                         "keep one of them (e.g. with rosbags' or mcap's filter tools)")  # fmt: skip


def _collect_rosbags(reader: Any, path: Path, wanted: dict[str, str], on_progress: ProgressFn | None, on_scan: Any,
                     multi: set[str] | None = None, params: Mapping[str, Any] | None = None) -> dict[str, dict[str, np.ndarray]]:
    streams = _streams(reader, path, wanted, on_scan, params)
    conns = [c for c in reader.connections if c.topic in streams]
    total = sum(c.msgcount for c in conns)
    if multi:
        spans: dict[str, dict[int, list[int]]] = {t: {} for t in multi}
        for conn, t, _ in reader.messages(connections=[c for c in conns if c.topic in multi]):
            span = spans[conn.topic].setdefault(conn.id, [t, t, 0])
            span[0], span[1], span[2] = min(span[0], t), max(span[1], t), span[2] + 1
        for topic, per in spans.items():
            _check_shared(path, topic, per)
    # The hot loop: two appends per message, nothing decoded here (see decode.py).
    sinks = {t: (s.raws.append, s.times.append) for t, s in streams.items()}
    n = 0
    # rosbags' iteration allocates GC-tracked objects for every message; the cyclic
    # collections they trigger cost ~10% of the read (bench_read.py). Nothing here makes
    # reference cycles, so the collector is paused for the loop.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    with ThreadPoolExecutor(max_workers=1) as pool:
        try:
            if conns:
                for conn, t, raw in reader.messages(connections=conns):
                    add_raw, add_t = sinks[conn.topic]
                    add_raw(raw)
                    add_t(t)
                    n += 1
                    if not n % BATCH:
                        for s in streams.values():
                            if len(s.raws) >= BATCH:
                                s.flush(pool if THREADED else None)
                        if on_progress is not None:
                            on_progress(n, total)
            for s in streams.values():
                for fut in s.pending:
                    fut.result()
                s.pending = []
        finally:
            if gc_was_enabled:
                gc.enable()
            for s in streams.values():
                for fut in s.pending:
                    fut.cancel()
    out = {t: s.result() for t, s in streams.items()}
    if on_progress is not None:
        on_progress(total, total)
    return out


# -- range treatment -------------------------------------------------------------------


_MAX_FINITE_F32 = int(np.array(np.finfo(np.float32).max, np.float32).view(np.uint32))


MAPPED_BYTES = 64 << 20  # state arrays this large live in their own mapping (StateArray)
PREALLOC_BYTES = 2 << 30  # the most a state array is allocated for before its messages are seen
# madvise(MADV_POPULATE_WRITE) (Linux 5.14): fault a range's pages in with one call.
_POPULATE_WRITE = getattr(mmap, "MADV_POPULATE_WRITE", 23 if sys.platform.startswith("linux") else None)


class StateArray:
    """The uninitialised float64 (rows, cols) state array of one read (``.array``).

    A large one is a private anonymous mapping whose pages are faulted in batch by batch,
    one ``madvise(MADV_POPULATE_WRITE)`` call per batch (:meth:`prepare`) before the batch
    is written. ``np.empty`` asks for transparent huge pages instead, which the kernel may
    have to compact memory for, fault by fault: ``bench_read.py --alloc`` (the benchmark's
    337 MB array, right after another read freed its memory) measured np.empty 0.38-0.62 s
    and this 0.24-0.30 s CPU while another job ran on the other core, but np.empty 0.12-0.31 s
    and this 0.23-0.32 s on an idle machine: steadier, not always cheaper; the reading bar's
    three consecutive runs need steady. Only the rows written are ever committed, as with
    ``np.empty``. Freed with its last view.
    """

    def __init__(self, rows: int, cols: int) -> None:
        self._mem: mmap.mmap | None = None
        self._row_bytes = cols * 8
        nbytes = rows * cols * 8
        if nbytes >= MAPPED_BYTES and _POPULATE_WRITE is not None:
            try:
                self._mem = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE)
            except (OSError, ValueError, TypeError):  # no such mapping here: the allocator's own
                self._mem = None
        if self._mem is not None:
            self.array = np.frombuffer(self._mem, np.float64).reshape(rows, cols)
        else:
            self.array = np.empty((rows, cols), np.float64)

    def prepare(self, first: int, count: int) -> None:
        """Fault in the pages of rows ``first .. first + count`` at once (where the kernel can)."""
        mem = self._mem
        if mem is None or count <= 0:
            return
        start = first * self._row_bytes // mmap.PAGESIZE * mmap.PAGESIZE
        stop = min(len(mem), (first + count) * self._row_bytes)
        try:
            mem.madvise(_POPULATE_WRITE, start, stop - start)  # type: ignore[arg-type]
        except (OSError, ValueError):  # an older kernel: the pages fault in as they are written
            self._mem = None


def alloc_states(rows: int, cols: int) -> np.ndarray:
    """An uninitialised float64 (rows, cols) array (a :class:`StateArray`'s, every page prepared)."""
    st = StateArray(rows, cols)
    st.prepare(0, rows)
    return st.array


class ScanPrep:
    """Selects channels and applies REP 117 treatment to each decoded scan batch.

    The batch's bulk work (two float32 reductions and the float32 -> float64 copy into the
    state array, which also faults its pages in) runs on a worker thread: three numpy calls
    that release the GIL for milliseconds each, so it overlaps rosbags' iteration on the
    main thread with only a few GIL hand-overs per batch.
    """

    def __init__(self, path: Path, topic: str, spec: str | None) -> None:
        self.path, self.topic, self.spec = path, topic, spec
        self.index: np.ndarray | None = None
        self.names: tuple[str, ...] = ()
        self.beams = 0
        self.pos_inf = self.neg_inf = self.above = self.negative = 0
        self.count = 0
        self.states = np.zeros((0, 0))
        self.store: StateArray | None = None
        self.nan_rows = np.zeros(0, bool)
        self.pool: ThreadPoolExecutor | None = None
        self.pending: list[Future[None]] = []
        self.threaded = True

    def reset(self) -> None:
        """Forget everything (a fast-path read failed; rosbags reads the file again)."""
        self._wait_quietly()
        self.__init__(self.path, self.topic, self.spec)  # type: ignore[misc]

    def _wait_quietly(self) -> None:
        for fut in self.pending:
            fut.cancel()
        try:
            self._wait()
        except Exception:  # the read is being redone
            self.pending = []

    def __call__(self, out: dict[str, np.ndarray], first_index: int, expected: int) -> dict[str, np.ndarray]:
        """Write the batch's selected channels into the float64 state array, treat inf/NaN."""
        r = out.pop("ranges")
        m = len(r)
        if self.index is None:
            self.beams = r.shape[1]
            if self.beams == 0:
                raise StepTableError(f"{self.path}: {self.topic}: LaserScan message {first_index} has no ranges")
            if self.spec:
                self.index, self.names = parse_channels(self.spec, self.beams, float(out["angle_min"][0]), float(out["angle_increment"][0]) or 1.0)
            else:
                self.index = np.arange(self.beams)
                self.names = tuple(f"beam{i}" for i in self.index)
            # ``expected`` is the summary's count (a damaged statistics record can say 10^18):
            # preallocate at most PREALLOC_BYTES; more messages grow the array below.
            rows = max(m, min(expected, PREALLOC_BYTES // (8 * len(self.index))))
            self.store = StateArray(rows, len(self.index))
            self.states = self.store.array
            self.nan_rows = np.zeros(rows, bool)
        if first_index + m > len(self.states):  # more messages than the index said
            self._wait()  # no batch may still be writing into the old array
            grow = max(first_index + m, 2 * len(self.states))
            self.states = np.concatenate([self.states, np.empty((grow - len(self.states), self.states.shape[1]))])
            self.store = None
            self.nan_rows = np.concatenate([self.nan_rows, np.zeros(grow - len(self.nan_rows), bool)])
        src = r[:, self.index] if self.spec else r
        self.count = first_index + m
        if not self.threaded:
            self._fill(src, first_index, out["range_min"], out["range_max"])
            return out
        if self.pool is None:
            self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="revtool-scans")
        while len(self.pending) >= 2:  # bound the batches held in memory
            self.pending.pop(0).result()
        self.pending.append(self.pool.submit(self._fill, src, first_index, out["range_min"], out["range_max"]))
        return out

    def _fill(self, src: np.ndarray, first_index: int, rmin: np.ndarray, rmax: np.ndarray) -> None:
        m = len(src)
        if self.store is not None:
            self.store.prepare(first_index, m)
        dst = self.states[first_index : first_index + m]
        # One reduction over the batch's bits finds whether any row needs attention: as
        # uint32, the floats in [+0, limit] are exactly the bit patterns up to limit's (a
        # sign bit, an infinity or a NaN is above); clean batches need nothing more. Row by
        # row (float32 max and min: NaN propagates, +inf is a max, -inf a min) only otherwise.
        dst[...] = src  # float32 -> float64 in one pass
        rmax32 = rmax.astype(np.float32)
        limit = rmax32.min() if len(rmax32) else np.float32(np.nan)
        if limit >= 0 and src.size and src.view(np.uint32).max() <= min(int(limit.view(np.uint32)), _MAX_FINITE_F32):
            return
        hi = src.max(axis=1)
        lo = src.min(axis=1)
        # NaN fails every comparison: such rows are checked too; so are negative readings.
        check = np.flatnonzero(~((lo >= 0) & (hi <= rmax32) & (hi < np.inf)))
        if len(check):
            sub = dst[check]
            pos = np.isposinf(sub)
            neg = np.isneginf(sub)
            self._check_limits(np.asarray(pos.any(axis=1)), np.asarray(neg.any(axis=1)), rmin[check], rmax[check],
                               first_index + check)
            # A finite negative range is no distance (invalid, like NaN): the step is dropped.
            negative = np.isfinite(sub) & (sub < 0)
            self.negative += int(negative.sum())
            self.nan_rows[first_index + check] = np.isnan(hi[check]) | np.isnan(lo[check]) | negative.any(axis=1)
            self.pos_inf += int(pos.sum())
            self.neg_inf += int(neg.sum())
            np.copyto(sub, np.broadcast_to(rmax[check, None], sub.shape), where=pos)
            np.copyto(sub, np.broadcast_to(rmin[check, None], sub.shape), where=neg)
            with np.errstate(invalid="ignore"):  # a range_max that is no distance (0, NaN) has no "above"
                limit_ok = (np.isfinite(rmax[check]) & (rmax[check] > 0))[:, None]
            self.above += int(np.count_nonzero((sub > rmax[check, None]) & limit_ok))
            dst[check] = sub

    def _check_limits(self, has_pos: np.ndarray, has_neg: np.ndarray, rmin: np.ndarray, rmax: np.ndarray,
                      index: np.ndarray) -> None:  # fmt: skip
        """REP 117 replaces +inf by range_max and -inf by range_min: a scan holding one needs that
        limit to be a distance (range_max > 0, not NaN, >= range_min; +inf, a sensor without a
        limit, keeps +inf; range_min finite, >= 0). ``range_max = 0`` would turn every "no
        return" into 0 m, NaN into NaN states."""
        with np.errstate(invalid="ignore"):
            bad_max = has_pos & ~((rmax > 0) & (rmax >= np.nan_to_num(rmin, nan=0.0)))
            bad_min = has_neg & ~(np.isfinite(rmin) & (rmin >= 0))
        for bad, name, value, what, inf in ((bad_max, "range_max", rmax, "a positive distance at or above range_min",
                                             "+inf (no return within range)"),
                                            (bad_min, "range_min", rmin, "a finite distance >= 0", "-inf (object too close)")):  # fmt: skip
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise StepTableError(f"{self.path}: {self.topic}: LaserScan message {int(index[k])} has {name} = {value[k]:g}, "
                                     f"not {what}: its {inf} readings cannot be replaced by it (REP 117) "
                                     f"({int(bad.sum())} such message(s) in this batch)")

    def _wait(self) -> None:
        """Finish the queued batches, in order (the first failure is raised here)."""
        try:
            while self.pending:
                self.pending.pop(0).result()
        finally:
            if self.pool is not None and not self.pending:
                self.pool.shutdown()
                self.pool = None

    def ranges(self) -> tuple[np.ndarray, np.ndarray]:
        self._wait()
        if self.index is None:
            return np.zeros((0, 0)), np.zeros(0, bool)
        return self.states[: self.count], self.nan_rows[: self.count]

    def meta(self) -> dict[str, Any]:
        self._wait()
        return {"replaced_pos_inf": self.pos_inf, "replaced_neg_inf": self.neg_inf, "above_range_max": self.above,
                "negative_ranges": self.negative, "beams": self.beams}


STAMP_TOLERANCE_S = 0.5
"""A scan whose header stamp differs from its log time by more than this, beyond the log's median
difference (a constant offset between the recorder's and the sensor's clocks is allowed), is
counted as contradicting its log time (``stamp_mismatch_scans``) and warned about: the states
are chosen by log time."""


def stamp_mismatch(sc: dict[str, np.ndarray]) -> tuple[int, float, float]:
    """(scans whose stamp contradicts their log time, the median offset s, the largest deviation s)."""
    t, stamp = sc.get("t"), sc.get("stamp")
    if t is None or stamp is None or len(t) == 0 or len(stamp) != len(t):
        return 0, 0.0, 0.0
    off = t - stamp
    med = int(np.median(off))
    dev = np.abs(off - med)
    n = int(np.count_nonzero(dev > int(STAMP_TOLERANCE_S * 1e9)))
    return n, med * 1e-9, float(dev.max()) * 1e-9


def stamp_warning(sc: dict[str, np.ndarray], topic: str) -> tuple[int, str | None]:
    """(count, warning line or None) of :func:`stamp_mismatch`."""
    n, med, worst = stamp_mismatch(sc)
    if not n:
        return 0, None
    return n, (f"{topic}: {n} of {len(sc['t'])} scans have a header stamp more than {STAMP_TOLERANCE_S:g} s away from "
               f"their log time (beyond the log's median difference of {med:.3f} s; up to {worst:.3f} s): the states "
               "are chosen by log time, so these scans may describe another moment than the one they are used for")  # fmt: skip


def read_run_info(reader: Any, path: Path, types: dict[str, str]) -> dict[str, Any] | None:
    topic = next((t for t in types if norm_topic(t) == RUN_TOPIC and types[t] == T_STRING), None)
    if topic is None:
        return None
    first = _first_message(reader, path, topic, types[topic])
    if first is not None:
        raw, msgtype = first
        try:
            text = reader.deserialize(raw, msgtype).data
        except Exception as err:
            raise LogError(f"{path}: {RUN_TOPIC}: cannot decode the run info ({type(err).__name__}: {err})") from err
        info = parse_json(str(text), f"{path}: {RUN_TOPIC}", "run info is not valid JSON", LogError)
        versioned(info, f"{path}: {RUN_TOPIC}", name="revtool-run", newest=1, what="revtool run info", error=LogError)
        return dict(info)
    return None


def run_scale(state: Any, path: Path) -> float:
    """The run info's ``state.scale`` (1.0 when absent), checked like ``--scale``."""
    value = state.get("scale", 1.0) if isinstance(state, dict) else 1.0
    return check_scale(value, f"{path}: {RUN_TOPIC}: run info state.scale", LogError)


def _first_message(reader: Any, path: Path, topic: str, msgtype: str) -> tuple[bytes, str] | None:
    """The first message of ``topic``: its raw bytes and type (None if it has none)."""
    file = mcap_fast.storage_file(reader, path, [topic])
    if file is not None:
        try:
            raw = mcap_fast.first_message(file, topic, msgtype, scope=reader)
            return None if raw is None else (raw, msgtype)
        except Exception:  # rosbags gives the authoritative answer or error
            pass
    for conn, _, raw in reader.messages(connections=[c for c in reader.connections if c.topic == topic]):
        return raw, conn.msgtype
    return None


def _rows(ranges: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``ranges[idx]``, as a view (no copy) when ``idx`` is a run of consecutive rows."""
    if len(idx) and idx[0] + len(idx) <= len(ranges) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return np.asarray(ranges[idx[0] : idx[0] + len(idx)])
    return np.asarray(ranges[idx])


def set_states(sc: dict[str, np.ndarray], idx_b: np.ndarray, idx_a: np.ndarray, scale: float, kw: dict[str, Any]) -> None:
    ranges = sc["ranges"]
    if scale != 1.0:
        ranges *= scale  # in place: the array is ours
    kw["state_before"], kw["state_after"] = _rows(ranges, idx_b), _rows(ranges, idx_a)
    kw["nan_step"] = sc["nan_row"][idx_b] | sc["nan_row"][idx_a]


def drop_nan_steps(table_kw: dict[str, Any]) -> int:
    """Drop the steps with a NaN reading; count them.

    The steps on either side of a dropped step were not consecutive, so each dropped run
    starts a new episode: no reversal is ever formed across the gap.
    """
    bad = table_kw.pop("nan_step")
    n = int(bad.sum())
    if n:
        keep = ~bad
        episode = np.asarray(table_kw["episode"], np.int64)
        new_episode = np.zeros(len(bad), bool)
        new_episode[1:] = (episode[1:] != episode[:-1]) | (bad[:-1] & ~bad[1:])
        table_kw["episode"] = np.cumsum(new_episode)
        for k, v in list(table_kw.items()):
            if isinstance(v, np.ndarray) and v.shape[:1] == bad.shape:
                table_kw[k] = v[keep]
    return n
