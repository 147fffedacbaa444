"""The MCAP fast path (revtool.logs.mcap_fast) gives what rosbags gives, bit for bit.

Each comparison reads a file twice: once with the fast path required (rosbags' message loop
made to fail), once with the fast path switched off (rosbags as the reference).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from logfactory import write_log
from mcap.reader import make_reader

from revtool.app.inspect import inspect_log
from revtool.core.errors import RevtoolError
from revtool.core.steptable import SourceFile
from revtool.logs import TopicMap, decode, mcap_fast, messages, read_steps
from revtool.logs.kinds.laserscan import laser_scans
from revtool.logs.reader import open_log
from sim_logger.mcap_log import RunLogWriter, encode_laser_scan

ROOT = Path(__file__).resolve().parents[1]
SCENARIO_LOGS = sorted((ROOT / "datasets" / "logs").glob("*.mcap"))
ASET = {"F": (0.15, 0.0), "B": (-0.15, 0.0), "L": (0.0, 0.73), "R": (0.0, -0.73)}


def assert_same(a: Any, b: Any, where: str = "table") -> None:
    """Equal bit for bit: arrays by dtype, shape and bytes; mappings, sequences, dataclasses
    field by field (NaN equals NaN)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), where
        assert (a.dtype, a.shape) == (b.dtype, b.shape), where
        assert a.tobytes() == b.tobytes(), where
    elif hasattr(a, "keys"):
        assert set(a.keys()) == set(b.keys()), where
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, SourceFile):  # its digest may still be pending: compare the SHA-256 itself
        assert isinstance(b, SourceFile) and (a.path, a.sha256, a.format) == (b.path, b.sha256, b.format), where
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    else:
        assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), (where, a, b)


def _outcome(fn: Callable[[], Any]) -> tuple[str, Any]:
    try:
        return "ok", fn()
    except RevtoolError as err:
        return type(err).__name__, str(err)


def both_ways(monkeypatch: pytest.MonkeyPatch, fn: Callable[[], Any], *, fast: bool = True) -> tuple[Any, Any]:
    """(result via the fast path, result via rosbags); with ``fast`` the first must not
    touch rosbags' message loop (the fast path covered the whole read)."""
    with monkeypatch.context() as m:
        if fast:
            def refuse(*args: Any, **kwargs: Any) -> Any:
                raise AssertionError("the fast path fell back to rosbags")

            m.setattr(messages, "_collect_rosbags", refuse)
        got = _outcome(fn)
    with monkeypatch.context() as m:
        m.setattr(mcap_fast, "storage_file", lambda *a, **k: None)
        ref = _outcome(fn)
    return got, ref


@pytest.mark.slow
@pytest.mark.parametrize("log", SCENARIO_LOGS, ids=lambda p: p.stem)
def test_scenario_logs_same_table(monkeypatch, log):
    got, ref = both_ways(monkeypatch, lambda: read_steps(log))
    assert got[0] == "ok", got
    assert_same(got, ref)
    assert got[1].sources[0].sha256 and got[1].meta["source"] == "revtool"


@pytest.mark.slow
def test_scenario_log_segmented_from_cmd_vel_and_odom_same(monkeypatch):
    log = ROOT / "datasets" / "logs" / "scitos-box-v1-pairs-s1.mcap"
    for tm in (TopicMap(cmd_vel_topic="/cmd_vel", channels="0,2"), TopicMap(odom_topic="/odom")):
        got, ref = both_ways(monkeypatch, lambda tm=tm: read_steps(log, tm))
        assert_same(got, ref)


def test_scenario_log_inspect_same(monkeypatch):
    log = ROOT / "datasets" / "logs" / "coverage-room-v1-random-s1.mcap"
    got, ref = both_ways(monkeypatch, lambda: inspect_log(log))
    assert got[0] == "ok"
    assert_same(got, ref)


def test_real_mcap_bag_directory(monkeypatch, real_data):
    bag = real_data / "ccny_laser_scan_matcher_demo_mcap"

    def scans() -> dict[str, Any]:
        with open_log(bag) as (reader, _):
            return messages.collect_topics(reader, bag, {"/scan": "scan"}, None)

    got, ref = both_ways(monkeypatch, scans)
    assert got[0] == "ok" and got[1]["/scan"]["ranges"].shape == (360, 681)
    assert_same(got, ref)
    got, ref = both_ways(monkeypatch, lambda: inspect_log(bag))
    assert_same(got, ref)


@pytest.mark.parametrize("name", ["ccny_laser_scan_matcher_demo_ros1.bag", "aces3_utaustin_300s_db3", "fuse_turtlebot3_gazebo.bag"])
def test_not_mcap_is_read_by_rosbags(real_data, name):
    with open_log(real_data / name) as (reader, _):
        assert mcap_fast.storage_file(reader, real_data / name, ["/scan"]) is None


def _small_log(path: Path, n: int = 40, beams: int = 16, **kw: Any) -> Path:
    rng = np.random.default_rng(3)
    states = rng.uniform(0.05, 2.0, (n + 1, beams))
    states[4, 1], states[9, 3], states[12, 0] = np.inf, np.nan, -np.inf
    acts = rng.choice(list(ASET), n).tolist()
    return write_log(path, states, acts, action_set=ASET, collisions=rng.random(n) < 0.3, rewards=rng.normal(size=n), **kw)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_compressions_same(monkeypatch, tmp_path, compression):
    log = _small_log(tmp_path / "c.mcap", compression=compression)
    got, ref = both_ways(monkeypatch, lambda: read_steps(log, TopicMap(channels="0:16:2")))
    assert got[0] == "ok"
    assert_same(got, ref)


def _chunked_log(path: Path, n: int, order: Callable[[int], list[str]] | None = None, chunk_size: int = 2048,
                 beams: int = 24) -> Path:
    """A revtool log in many small chunks; ``order(i)`` gives the order of step i's messages."""
    rng = np.random.default_rng(7)
    info = {"scenario": "t-v1", "actions": [{"name": k, "vec": list(v)} for k, v in ASET.items()],
            "reverse": {"F": "B", "B": "F", "L": "R", "R": "L"}, "state": {"topic": "/scan", "scale": 1.0}}  # fmt: skip
    scans = rng.uniform(0.1, 3.0, (n + 1, beams)).astype(np.float32)
    step = 100_000_000
    with RunLogWriter(path, info, chunk_size=chunk_size) as log:
        log.scan(0, scans[0], -math.pi, 2 * math.pi / beams, 0.0, 5.0)
        for i in range(n):
            k = int(rng.integers(4))
            parts = {
                "scan": lambda i=i: log.scan((i + 1) * step, scans[i + 1], -math.pi, 2 * math.pi / beams, 0.0, 5.0),
                "action": lambda i=i, k=k: log.action(i * step, (i + 1) * step, step=i, action="FBLR"[k], action_id=k,
                                                      action_vec=ASET["FBLR"[k]]),
                "odom": lambda i=i: log.odom((i + 1) * step, 0.01 * i, 0.0, 0.0),
            }  # fmt: skip
            for name in order(i) if order else ["scan", "action", "odom"]:
                parts[name]()
    return path


def test_many_chunks_same(monkeypatch, tmp_path):
    log = _chunked_log(tmp_path / "m.mcap", 300)
    with log.open("rb") as fh:
        assert len(make_reader(fh).get_summary().chunk_indexes) > 20
    got, ref = both_ways(monkeypatch, lambda: read_steps(log))
    assert got[0] == "ok" and len(got[1]) == 300
    assert_same(got, ref)


@pytest.mark.slow
@pytest.mark.parametrize(("stage_bytes", "beams"), [(2048, 24), (1 << 20, 24), (2048, 300)])
def test_small_staging_batches_same(monkeypatch, tmp_path, stage_bytes, beams):
    # Many batches through the reused staging array (and, for scans of 300 beams, straight
    # from the chunks): what a reader keeps must be copies, for the table and for inspect.
    log = _chunked_log(tmp_path / "m.mcap", 300, chunk_size=8192, beams=beams)
    monkeypatch.setattr(mcap_fast, "STAGE_BYTES", stage_bytes)
    direct = []
    real = decode.Packed.strided.__func__  # type: ignore[attr-defined]
    monkeypatch.setattr(decode.Packed, "strided", classmethod(lambda cls, *a: direct.append(a) or real(cls, *a)))
    def scans() -> dict[str, np.ndarray]:  # without the table's ScanPrep: the decoded batches kept
        with open_log(log) as (reader, _):
            return messages.collect_topics(reader, log, {"/scan": "scan", "/odom": "odom"}, None)

    for fn in (lambda: read_steps(log), lambda: inspect_log(log), scans):
        got, ref = both_ways(monkeypatch, fn)
        assert got[0] == "ok", got
        assert_same(got, ref)
    assert bool(direct) == (beams == 300)  # 1 208-byte scans are decoded in their chunks


def test_out_of_order_log_times_fall_back(monkeypatch, tmp_path):
    # Scans written with log times going back: rosbags sorts each chunk by log time, so the
    # fast path must not serve this file (and the result is rosbags').
    log = tmp_path / "u.mcap"
    info = {"scenario": "t-v1", "actions": [{"name": "F", "vec": [0.1, 0]}], "state": {"topic": "/scan"}}
    with RunLogWriter(log, info) as w:
        for t in (0, 2, 1, 3):
            w.scan(t * 100, np.full(4, t + 1.0, np.float32), 0.0, 0.1, 0.0, 5.0)
        w.action(0, 100, step=0, action="F", action_id=0)
        w.action(200, 300, step=1, action="F", action_id=0)
    with pytest.raises(mcap_fast.NotCovered, match="log times"):
        mcap_fast.read_topics(log, {"/scan": "sensor_msgs/msg/LaserScan"}, {"/scan": lambda b, t: None})
    got, ref = both_ways(monkeypatch, lambda: read_steps(log), fast=False)
    assert got[0] == "ok" and got[1].state_after[:, 0].tolist() == [2.0, 4.0]
    assert_same(got, ref)


def _summary(path: Path) -> Any:
    with path.open("rb") as fh:
        return make_reader(fh).get_summary()


def test_damaged_message_index_falls_back(monkeypatch, tmp_path):
    log = _small_log(tmp_path / "d.mcap")
    ci = _summary(log).chunk_indexes[0]
    cid = next(c for c, ch in _summary(log).channels.items() if ch.topic == "/scan")
    data = bytearray(log.read_bytes())
    entry = ci.message_index_offsets[cid] + 15 + 16 * 3 + 8  # the 4th scan's offset
    data[entry] ^= 0x10
    log.write_bytes(bytes(data))
    with pytest.raises(mcap_fast.NotCovered):
        mcap_fast.read_topics(log, {"/scan": "sensor_msgs/msg/LaserScan"}, {"/scan": lambda b, t: None})
    got, ref = both_ways(monkeypatch, lambda: read_steps(log), fast=False)
    assert got[0] == "ok"  # rosbags does not use the message offsets: it reads the file fine
    assert_same(got, ref)


@pytest.mark.parametrize("damage", ["chunk-byte", "truncated", "summary", "footer"])
def test_damaged_file_same_error(monkeypatch, tmp_path, damage):
    log = _small_log(tmp_path / "d.mcap", n=60)
    data = bytearray(log.read_bytes())
    ci = _summary(log).chunk_indexes[0]
    if damage == "chunk-byte":
        data[ci.chunk_start_offset + ci.chunk_length - 100] ^= 0xFF
    elif damage == "truncated":
        data = data[: len(data) * 2 // 3]
    elif damage == "summary":
        start = int.from_bytes(data[-8 - 20 : -8 - 12], "little")
        data[start + 20 : start + 40] = bytes(20)
    else:
        data[-12:-8] = b"\xff\xff\xff\xff"
    log.write_bytes(bytes(data))
    got, ref = both_ways(monkeypatch, lambda: read_steps(log), fast=False)
    assert_same(got, ref)


def test_beam_count_change_same_error(monkeypatch, tmp_path):
    info = {"scenario": "t-v1", "actions": [{"name": "F", "vec": [0.1, 0]}], "state": {"topic": "/scan"}}
    with RunLogWriter(tmp_path / "b.mcap", info) as w:
        for i in range(6):
            w.scan(i * 100, np.ones(5 if i == 4 else 4, np.float32), 0.0, 0.1, 0.0, 5.0)
            if i:
                w.action((i - 1) * 100, i * 100, step=i - 1, action="F", action_id=0)
    got, ref = both_ways(monkeypatch, lambda: read_steps(tmp_path / "b.mcap"), fast=False)
    assert got[0] == "StepTableError" and "message 4 has 5 beams" in got[1]
    assert_same(got, ref)


def test_packed_batches_decode_like_lists():
    rng = np.random.default_rng(0)
    # frame ids of different lengths: per-message offsets
    raws = [encode_laser_scan(10**9 + i, "base" + "x" * i, rng.uniform(0, 1, 7).astype(np.float32), 0.0, 1.0, 0.1, 0.0, 5.0)
            for i in range(5)]  # fmt: skip
    lens = np.array([len(r) for r in raws])
    start = np.concatenate([[0], np.cumsum(lens[:-1])])
    packed = decode.Packed(np.frombuffer(b"".join(raws), np.uint8), start, lens)
    assert packed[2] == raws[2] and packed[1:3] == raws[1:3]
    assert_same(laser_scans(packed, False), laser_scans(raws, False))
    same_len = [encode_laser_scan(10**9 + i, "base", rng.uniform(0, 1, 7).astype(np.float32), 0.0, 1.0, 0.1, 0.0, 5.0) for i in range(4)]
    rows = np.frombuffer(b"".join(same_len), np.uint8).reshape(4, -1)
    assert_same(laser_scans(decode.Packed.rows(rows.copy()), False), laser_scans(same_len, False))


@pytest.mark.parametrize("special", [None, -0.0, 4.0, np.inf, -np.inf, np.nan, -1e-30, 4.000001])
def test_scan_batch_check_finds_every_row_needing_attention(special: float | None) -> None:
    """The one-reduction check of a scan batch (its uint32 bits against range_max's) lets a
    batch through untouched exactly when the row-by-row treatment would change nothing."""
    from revtool.logs.messages import ScanPrep

    rng = np.random.default_rng(3)
    src = rng.uniform(0.0, 4.0, (6, 5)).astype(np.float32)
    if special is not None:
        src[2, 3] = special
    prep = ScanPrep(Path("x.mcap"), "/scan", None)
    prep.states, prep.nan_rows = np.zeros((6, 5)), np.zeros(6, bool)
    rmin, rmax = np.full(6, 0.1), np.full(6, 4.0)
    prep._fill(src, 0, rmin, rmax)
    want = src.astype(np.float64)
    if special == np.inf:
        want[2, 3] = 4.0
    elif special == -np.inf:
        want[2, 3] = 0.1
    np.testing.assert_array_equal(prep.states, want)
    assert prep.pos_inf == (special == np.inf) and prep.neg_inf == (special == -np.inf)
    assert prep.above == (special == 4.000001)
    assert prep.negative == (special == -1e-30)
    assert prep.nan_rows.tolist() == [i == 2 and (special is not None and (np.isnan(special) or special == -1e-30))
                                      for i in range(6)]
