"""Hostile logs, round 2 (issue 26 items 11, 15 and 18).

Every log here is written by a real writer (sim_logger's ``RunLogWriter``, or ``mcap``'s
``Writer`` copying a simulator log record by record with one thing changed) into tmp_path.

- item 11: a memory bomb (a valid MCAP whose one extra ``/scan`` decompresses to 32 MiB, its
  chunk declaring that size) is refused before anything is allocated, under a cap a user can
  raise (``REVTOOL_MAX_RECORD_MB``); the peak memory of a subprocess is measured.
- item 15: logs that used to give silently wrong results give an error or a ``warning:`` line.
- item 18: damaged length fields, missing QoS keys, damaged summaries and message indexes
  are reported as what they are, naming the record and its byte offset.
"""

from __future__ import annotations

import json
import math
import os
import re
import struct
import subprocess
import sys
import textwrap
import tracemalloc
import warnings
import zlib
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from revtool.app.inspect import inspect_log
from revtool.core.errors import InconsistentLogError, LogError, LogWarning, TopicError
from revtool.logs import TopicMap, read_steps
from revtool.pairs import read_with_actions
from sim_logger.mcap_log import TIME_OFFSET_NS, RunLogWriter, msgdef, typestore
from sim_logger.run import run

ROOT = Path(__file__).resolve().parents[1]
T_SCAN = "sensor_msgs/msg/LaserScan"
T_TWIST = "geometry_msgs/msg/Twist"
T_STRING = "std_msgs/msg/String"


def one_error_line(code: int, err: str, expect: int = 1) -> str:
    assert code == expect, err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def warning_lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if line.strip().startswith("warning:")]


# -- writing hostile logs ---------------------------------------------------------------------

Message = tuple[str, str, int, bytes]  # topic, type, log time (ns, absolute), CDR bytes


def rewrite(src: Path, dst: Path, edit: Callable[[str, str, int, bytes], Iterable[Message] | None] | None = None,
            extra: Iterable[Message | tuple[str, str, int, bytes, str]] = (), *, chunk_size: int = 1 << 20,
            index_types: IndexType = IndexType.ALL) -> Path:
    """Copy the MCAP log ``src`` to ``dst`` with mcap's ``Writer``: every message goes through
    ``edit(topic, type, log_time, data)`` (None keeps it, else the messages to write instead),
    then ``extra`` messages are added; messages are written in log-time order. A channel is
    registered at its first message, one per (topic, type, tag) — an extra message's fifth
    element, a tag, puts it on a channel of its own (two channels of one topic)."""
    with src.open("rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        msgs: list[tuple[int, int, str, str, bytes, str]] = []
        for k, (schema, channel, message) in enumerate(reader.iter_messages(log_time_order=False)):
            out = edit(channel.topic, schema.name, message.log_time, message.data) if edit else None
            for topic, ty, t, data in [(channel.topic, schema.name, message.log_time, message.data)] if out is None else out:
                msgs.append((t, k, topic, ty, data, ""))
        for k, m in enumerate(extra):
            topic, ty, t, data = m[:4]
            msgs.append((t, 10**9 + k, topic, ty, data, m[4] if len(m) > 4 else ""))  # type: ignore[misc]
    msgs.sort()
    with dst.open("wb") as out_fh:
        w = Writer(out_fh, chunk_size=chunk_size, compression=CompressionType.ZSTD, index_types=index_types)
        w.start(header.profile, header.library)
        schemas: dict[str, int] = {}
        channels: dict[tuple[str, str, str], int] = {}
        seq: dict[int, int] = {}
        for t, _, topic, ty, data, tag in msgs:
            if ty not in schemas:
                schemas[ty] = w.register_schema(ty, "ros2msg", msgdef(ty).encode())
            key = (topic, ty, tag)
            if key not in channels:
                channels[key] = w.register_channel(topic, "cdr", schemas[ty])
            cid = channels[key]
            seq[cid] = seq.get(cid, 0) + 1
            w.add_message(cid, t, data, t, sequence=seq[cid])
        w.finish()
    return dst


def cdr(ty: str, **fields) -> bytes:
    """A message of type ``ty`` serialized by rosbags (the fields given, defaults elsewhere)."""
    store = typestore()
    T = store.types

    def stamp(ns: int):
        return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    if ty == T_SCAN:
        r = np.asarray(fields["ranges"], np.float32)
        msg = T[ty](header=T["std_msgs/msg/Header"](stamp=stamp(fields["stamp"]), frame_id="base_scan"), angle_min=0.0,
                    angle_max=float(0.1 * max(len(r) - 1, 0)), angle_increment=0.1, time_increment=0.0, scan_time=0.0,
                    range_min=float(fields.get("range_min", 0.0)), range_max=float(fields.get("range_max", 5.0)),
                    ranges=r, intensities=np.zeros(0, np.float32))  # fmt: skip
    elif ty == T_TWIST:
        v3 = T["geometry_msgs/msg/Vector3"]
        msg = T[ty](linear=v3(x=float(fields.get("v", 0.0)), y=0.0, z=0.0), angular=v3(x=0.0, y=0.0, z=float(fields.get("w", 0.0))))
    elif ty == T_STRING:
        msg = T[ty](data=str(fields.get("data", "")))
    else:
        raise ValueError(ty)
    return bytes(store.serialize_cdr(msg, ty, little_endian=True))


def footer(raw: bytes | bytearray) -> tuple[int, int]:
    """(footer offset, summary_start) of an MCAP file's bytes."""
    at = len(raw) - 8 - 29
    return at, struct.unpack_from("<Q", raw, at + 9)[0]


def set_summary_crc(raw: bytearray, recompute: bool = True) -> bytes:
    at, start = footer(raw)
    crc = zlib.crc32(bytes(raw[start : at + 25])) if recompute else 0
    raw[at + 25 : at + 29] = crc.to_bytes(4, "little")
    return bytes(raw)


def records(raw: bytes, start: int, stop: int) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the records in raw[start:stop]."""
    out, pos = [], start
    while pos < stop:
        op, length = raw[pos], struct.unpack_from("<Q", raw, pos + 1)[0]
        out.append((pos, op, length))
        pos += 9 + length
    return out


@pytest.fixture(scope="module")
def k_log(tmp_path_factory) -> Path:
    """The issue's k.mcap: `revtool collect --scenario khepera-triangle-v1 --steps 400 --seed 1`."""
    path = tmp_path_factory.mktemp("k") / "k.mcap"
    run("khepera-triangle-v1", "pairs", 400, 1, path)
    return path


@pytest.fixture(scope="module")
def robot_log(tmp_path_factory) -> Path:
    """A robot-style simulator log (no /revtool/action; /cmd_vel, /odom, /scan, /hazard_detection)."""
    path = tmp_path_factory.mktemp("robot") / "robot.mcap"
    run("khepera-triangle-v1", "pairs", 80, 3, path, style="robot")
    return path


def robot_bag(path: Path, actions: list[tuple[float, float]], *, scan_every: int = 1, still_scans: bool = True,
              stamp_offset: Callable[[int], int] | None = None, range_max: float = 5.0,
              odom_gain: float = 1.0, scan_of: Callable[[float], np.ndarray] | None = None) -> Path:  # fmt: skip
    """A robot's bag: each action (m, rad) driven by one velocity command for 0.5 s with odometry
    at 20 Hz, 0.4 s still between actions, a /scan in every ``scan_every``-th still period
    (its header stamp shifted by ``stamp_offset(k)`` ns; its ranges ``scan_of(yaw)``, or random
    with some +inf). ``odom_gain``: the share of each command the odometry achieves."""
    rng = np.random.default_rng(0)
    dt = 50_000_000
    x = y = yaw = 0.0
    t = 0
    with RunLogWriter(path, {}, run_topic=False) as log:
        k_scan = 0

        def still(n: int, idx: int) -> None:
            nonlocal t, k_scan
            for j in range(n):
                log.odom(t, x, y, yaw)
                if j == n // 2 and still_scans and idx % scan_every == 0:
                    ranges = rng.uniform(0.2, 3.0, 16) if scan_of is None else scan_of(yaw) + rng.normal(0, 0.002, 16)
                    ranges[(rng.random(16) < 0.1) & (scan_of is None)] = math.inf
                    shift = stamp_offset(k_scan) if stamp_offset else 0
                    log.write("/scan", T_SCAN, t, cdr(T_SCAN, stamp=t + TIME_OFFSET_NS + shift, ranges=ranges, range_max=range_max))
                    k_scan += 1
                t += dt

        still(8, 0)
        for i, (m, r) in enumerate(actions):
            log.cmd_vel(t, m / 0.5, r / 0.5)
            for _ in range(10):
                x += odom_gain * m / 10 * math.cos(yaw)
                y += odom_gain * m / 10 * math.sin(yaw)
                yaw += odom_gain * r / 10
                t += dt
                log.odom(t, x, y, yaw)
            log.cmd_vel(t, 0.0, 0.0)
            still(8, i + 1)
    return path


PAIRS = [(0.15, 0.0), (-0.15, 0.0), (0.0, 0.73), (0.0, -0.73)] * 12


# -- item 11: memory bombs ---------------------------------------------------------------------

PEAK = textwrap.dedent("""
    import resource, sys
    from revtool.cli import main
    code = main(sys.argv[1:])
    print("PEAK_KB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "EXIT", code)
""")


def peak_run(*args: str, limit_mb: float | None = None) -> tuple[int, int, str]:
    """(exit code, peak RSS in KiB, stderr) of ``revtool ARGS`` in a fresh interpreter."""
    env = {k: v for k, v in os.environ.items() if k != "REVTOOL_MAX_RECORD_MB"}
    if limit_mb is not None:
        env["REVTOOL_MAX_RECORD_MB"] = str(limit_mb)
    proc = subprocess.run([sys.executable, "-c", PEAK, *args], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    last = proc.stdout.strip().splitlines()[-1].split()
    return int(last[3]), int(last[1]), proc.stderr


@pytest.fixture(scope="module")
def bomb(k_log, tmp_path_factory) -> Path:
    """k.mcap with one extra /scan of 2^23 floats (zeros): a chunk of 32 MiB, a file of ~150 KB."""
    t = 141 * 10**9 + 5
    return rewrite(k_log, tmp_path_factory.mktemp("bomb") / "bomb.mcap",
                   extra=[("/scan", T_SCAN, t, cdr(T_SCAN, stamp=t, ranges=np.zeros(1 << 23, np.float32), range_max=0.1))])


@pytest.mark.slow
def test_memory_bomb_is_refused_before_it_is_decompressed(bomb, k_log):
    assert bomb.stat().st_size < 200_000
    code, clean_kb, err = peak_run("inspect", str(k_log))
    assert code == 0, err
    for args in (["inspect", str(bomb)], ["learn", str(bomb), "-o", str(bomb.with_suffix(".rmodel"))]):
        code, kb, err = peak_run(*args, limit_mb=8)
        line = one_error_line(code, err)
        assert re.search(r"the chunk at byte \d+ \(its index\) declares \d+ bytes \(3\d\.\d MiB\), more than the limit of 8\.0 MiB "
                         r"\(REVTOOL_MAX_RECORD_MB; raise it", line), line
        # Nothing of the 32 MiB (and of rosbags' and the decoder's copies of it) was allocated.
        assert kb < clean_kb + 16 * 1024, (kb, clean_kb)
    assert not bomb.with_suffix(".rmodel").exists()


@pytest.mark.slow
def test_raised_limit_reads_the_bomb_with_bounded_memory(bomb, k_log):
    """Under a raised cap the 32 MiB scan is read (its beam count is the error) with a few copies
    of it at most: before, an int64 index per byte took 9x the chunk (18x in all)."""
    code, clean_kb, _ = peak_run("inspect", str(k_log))
    code, kb, err = peak_run("learn", str(bomb), "-o", str(bomb.with_suffix(".rmodel")), limit_mb=64)
    assert "message 401 has 8388608 beams, the topic's first message 8" in one_error_line(code, err)
    assert kb < clean_kb + 8 * 32 * 1024, (kb, clean_kb)


def test_bomb_without_chunk_indexes(k_log, monkeypatch, tmp_path):
    """No chunk index: rosbags scans the file and decompresses every chunk while opening it;
    the chunk records' declared sizes are checked first."""
    t = 141 * 10**9 + 5
    big = [("/scan", T_SCAN, t, cdr(T_SCAN, stamp=t, ranges=np.zeros(1 << 21, np.float32), range_max=0.1))]
    bomb = rewrite(k_log, tmp_path / "unindexed_bomb.mcap", extra=big, index_types=IndexType.NONE)
    plain = rewrite(k_log, tmp_path / "unindexed.mcap", index_types=IndexType.NONE)
    monkeypatch.setenv("REVTOOL_MAX_RECORD_MB", "2")
    with pytest.raises(LogError, match=r"the chunk at byte \d+ declares \d+ bytes \(\d\.\d MiB\), more than the limit of 2\.0 MiB"):
        read_steps(bomb)
    with warnings.catch_warnings():  # no chunk index is nothing to compare the statistics with
        warnings.simplefilter("error", LogWarning)
        assert len(read_steps(plain)) == 400


def test_default_limit_and_a_bad_setting(bomb, monkeypatch, tmp_path):
    from revtool.logs import precheck

    assert precheck.record_limit() == 256 << 20
    monkeypatch.setenv("REVTOOL_MAX_RECORD_MB", "lots")
    with pytest.raises(LogError, match=r"REVTOOL_MAX_RECORD_MB='lots': expected a positive number of MiB"):
        read_steps(bomb)
    monkeypatch.setenv("REVTOOL_MAX_RECORD_MB", "4")
    with pytest.raises(LogError, match=r"the chunk at byte \d+ \(its index\) declares \d+ bytes \(3\d\.\d MiB\)"):
        inspect_log(bomb)


def test_declared_sizes_are_checked_before_allocating(k_log, tmp_path):
    """A chunk (record and index) declaring 1 TiB uncompressed, and a scan declaring 2^28
    ranges in a 96-byte message: refused, and nothing near those sizes is allocated."""
    raw = bytearray(k_log.read_bytes())
    at, start = footer(raw)
    chunk_at = next(pos for pos, op, _ in records(bytes(raw), 8 + 9 + struct.unpack_from("<Q", raw, 9)[0], start) if op == 0x06)
    raw[chunk_at + 9 + 16 : chunk_at + 9 + 24] = (1 << 40).to_bytes(8, "little")  # the Chunk record's uncompressed_size
    index_at = next(pos for pos, op, _ in records(bytes(raw), start, at) if op == 0x08)
    ci = index_at + 9 + 32
    ci += 4 + struct.unpack_from("<I", raw, ci)[0] + 8  # past message_index_offsets, message_index_length
    ci += 4 + struct.unpack_from("<I", raw, ci)[0] + 8  # past compression, compressed_size
    raw[ci : ci + 8] = (1 << 40).to_bytes(8, "little")  # the ChunkIndex's uncompressed_size
    tib = tmp_path / "tib.mcap"
    tib.write_bytes(set_summary_crc(raw))
    t = 141 * 10**9 + 5
    liar = bytearray(cdr(T_SCAN, stamp=t, ranges=np.ones(8, np.float32)))
    count_at = liar.index(struct.pack("<I", 8) + np.ones(8, "<f4").tobytes())
    liar[count_at : count_at + 4] = (1 << 28).to_bytes(4, "little")
    lie = rewrite(k_log, tmp_path / "lie.mcap", extra=[("/scan", T_SCAN, t, bytes(liar))])
    for path, word in ((tib, r"declares 1099511627776 bytes \(1\.1e\+12 bytes\), more than the limit"),
                       (lie, r"/scan: message 401 declares 268435456 ranges \(1073741824 bytes\) but holds only 96 bytes")):
        tracemalloc.start()
        try:
            for read in (lambda: read_steps(path), lambda: inspect_log(path)):  # noqa: B023
                with pytest.raises(LogError, match=word):
                    read()
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 64 << 20, peak


# -- item 15: silent wrong results ---------------------------------------------------------------


def test_revtool_topic_of_another_type_is_an_error(cli, k_log, tmp_path):
    """/revtool/action written as Twist: before, the log was silently segmented from /cmd_vel."""

    def as_twist(topic, ty, t, data):
        return [(topic, T_TWIST, t, cdr(T_TWIST, v=0.1))] if topic == "/revtool/action" else None

    bad = rewrite(k_log, tmp_path / "twist_action.mcap", as_twist)
    for args in (["inspect", str(bad)], ["learn", str(bad), "-o", str(tmp_path / "m.rmodel")]):
        line = one_error_line(*cli(*args)[::2])
        assert "/revtool/action is a geometry_msgs/msg/Twist, not a revtool_msgs/msg/ActionStep" in line, line
    assert not (tmp_path / "m.rmodel").exists()
    # Asked to segment it as a robot bag, it reads.
    assert len(read_steps(bad, TopicMap(cmd_vel_topic="/cmd_vel"))) > 0


def test_hazard_topic_of_another_type_is_a_warning(cli, robot_log, tmp_path):
    """/hazard_detection as a String: before, labels silently switched from the bumper to stalls."""

    def as_string(topic, ty, t, data):
        return [(topic, T_STRING, t, cdr(T_STRING, data="bump"))] if topic == "/hazard_detection" else None

    bad = rewrite(robot_log, tmp_path / "hazard_string.mcap", as_string)
    word = "/hazard_detection is a std_msgs/msg/String, not a irobot_create_msgs/msg/HazardDetectionVector: it is not used as the bumper"
    code, out, err = cli("inspect", str(bad))
    assert code == 0, err
    assert [w for w in warning_lines(out) if word in w], out
    code, out, err = cli("inspect", str(bad), "--json")
    doc = json.loads(out)["logs"][0]
    assert any(word in w for w in doc["warnings"]) and doc["steps"]["collision_source"] == "stall"
    code, _, err = cli("identify-pairs", str(bad), "-o", str(tmp_path / "pairs"), "-q")
    lines = warning_lines(err)
    assert len([w for w in lines if word in w]) == 1 and str(bad) in lines[0], err
    with pytest.warns(LogWarning, match="/hazard_detection is a std_msgs/msg/String"):
        read_steps(bad)
    assert not [w for w in warning_lines(cli("inspect", str(robot_log))[1])]  # the intact log: no warning


def test_scan_on_two_interleaved_channels_is_an_error(cli, robot_log, tmp_path):
    with robot_log.open("rb") as fh:
        scans = [(m.log_time, m.data) for _, c, m in make_reader(fh).iter_messages(topics=["/scan"])]
    other = [("/scan", T_SCAN, t + 1, cdr(T_SCAN, stamp=t + 1, ranges=np.full(8, 0.05, np.float32), range_max=0.1), "second")
             for t, _ in scans[::3]]  # fmt: skip
    bad = rewrite(robot_log, tmp_path / "two_scans.mcap", extra=other)
    word = r"/scan is on 2 connections \(channels\) whose messages interleave in time \(connection \d+: \d+ messages over"
    code, _, err = cli("learn", str(bad), "-o", str(tmp_path / "m.rmodel"))
    assert "which one to read is ambiguous" in one_error_line(code, err) and re.search(word, err), err
    with pytest.raises(TopicError, match=word):
        read_steps(bad)
    info = inspect_log(bad)  # inspect still describes the log, and says why it has no steps
    assert info["steps"] is None and "interleave in time" in info["steps_note"]
    # One channel after the other (a driver restarted): one stream, read in time order.
    half = len(scans) // 2

    def second_half_on_a_new_channel(topic, ty, t, data):
        return [] if topic == "/scan" and t >= scans[half][0] else None

    moved = rewrite(robot_log, tmp_path / "restarted.mcap", second_half_on_a_new_channel,
                    extra=[("/scan", T_SCAN, t, d, "restarted") for t, d in scans[half:]])
    assert len(read_steps(moved)) == len(read_steps(robot_log))


def test_scan_stamps_contradicting_log_times_are_a_warning(cli, tmp_path):
    """Three scans stamped 2 s away from their log times: beyond the 0.5 s tolerance."""
    bag = robot_bag(tmp_path / "stamps.mcap", PAIRS, stamp_offset=lambda k: 2 * 10**9 if k in (5, 6, 7) else 0)
    table = read_steps(bag, TopicMap(snap_actions="none"))
    assert table.meta["stamp_mismatch_scans"] == 3
    assert any("/scan: 3 of 49 scans have a header stamp more than 0.5 s away from their log time" in w
               for w in table.meta["log_warnings"])  # fmt: skip
    code, out, err = cli("inspect", str(bag))
    assert code == 0 and [w for w in warning_lines(out) if "3 of 49 scans have a header stamp" in w], out + err
    # A constant offset (the sensor's clock 0.6 s behind the recorder's) is no contradiction.
    ok = robot_bag(tmp_path / "offset.mcap", PAIRS, stamp_offset=lambda k: -600_000_000)
    assert read_steps(ok).meta["stamp_mismatch_scans"] == 0


@pytest.mark.parametrize("rmax", [0.0, math.nan], ids=["range_max-0", "range_max-nan"])
def test_unusable_range_max_with_inf_readings_is_an_error(cli, tmp_path, rmax):
    """range_max = 0 turned +inf into 0 m; NaN gave NaN states that learned and trained Q-tables."""
    bag = robot_bag(tmp_path / "rmax.mcap", PAIRS, range_max=rmax)
    word = rf"/scan: LaserScan message \d+ has range_max = {'0' if rmax == 0 else 'nan'}, not a positive distance"
    for args in (["learn", str(bag), "-o", str(tmp_path / "m.rmodel")], ["evaluate", str(bag), "--methods", "qlearning"]):
        code, _, err = cli(*args)
        assert re.search(word, one_error_line(code, err)) and "+inf" in err, err
    info = inspect_log(bag)
    assert info["steps"] is None and "cannot be replaced by it" in info["steps_note"]
    assert not info["verdict"]["learnable"]


def test_few_scans_for_many_steps_is_a_warning(cli, tmp_path):
    """48 steps, a scan only every 16th still period (4 scans): most steps share one scan."""
    bag = robot_bag(tmp_path / "few.mcap", PAIRS, scan_every=16)
    table = read_steps(bag)
    assert table.meta["same_scan_steps"] >= 40
    _code, _, err = cli("identify-pairs", str(bag), "-o", str(tmp_path / "p"), "-q")
    assert [w for w in warning_lines(err) if "steps have the same /scan message as their state before and after" in w], err
    assert re.search(r"\(4 scans for 4\d steps\)", err), err
    assert read_steps(robot_bag(tmp_path / "ok.mcap", PAIRS)).meta["same_scan_steps"] == 0


def test_an_action_is_not_its_own_reverse(cli, tmp_path):
    """Left turns only, in a room whose scan repeats every two turns: before, "reverse pairs:
    L42->L42" and "enough to learn: N reversals" (with 0 reversal candidates)."""
    beams = np.arange(16) * 2 * math.pi / 16

    def room(yaw: float) -> np.ndarray:  # period 2 x 0.73 rad in the heading
        return 1.5 + 0.8 * np.cos(beams + 2 * math.pi * yaw / 1.46)

    bag = robot_bag(tmp_path / "left.mcap", [(0.0, 0.73)] * 40 + [(0.0, 0.365)] * 20, scan_of=room)
    table = read_with_actions(bag)
    assert all(a != b for a, b in table.action_set.reverse.items())
    unpaired = table.meta["auto_actions"]["unpaired"]
    assert "its best restorer is L42 itself, but a motion is not its own reverse" in unpaired["L42"], unpaired
    _code, out, _err = cli("inspect", str(bag), "--json")
    v = json.loads(out)["logs"][0]["verdict"]
    assert not v["learnable"] and v["total"] == 0 and v["line"].startswith("too few to learn: 0 reversals"), v
    assert "cannot learn: 0 reversals" in one_error_line(*cli("learn", str(bag), "-o", str(tmp_path / "m.rmodel"))[::2])


def test_stall_labels_without_a_free_motion_mode_are_no_labels(cli, tmp_path):
    """Every step achieves a third of its command: no free-motion mode, so no stall labels
    (before: "0 collisions", scored as ground truth)."""
    bag = robot_bag(tmp_path / "stuck.mcap", PAIRS, odom_gain=0.3)
    tm = tmp_path / "t.toml"
    tm.write_text('collision_labels = "stall"\n')
    table = read_steps(bag, TopicMap.from_toml(tm))
    assert table.meta["collision_source"] == "none" and not table.collision_known.any()
    assert "no free-motion mode" in table.meta["collision_labels"]
    _, out, _ = cli("inspect", str(bag), "--topic-map", str(tm), "--json")
    steps = json.loads(out)["logs"][0]["steps"]
    assert steps["collisions"] is None and steps["collision_known"] is False
    assert any('collision_labels = "stall": no step is labelled' in w for w in json.loads(out)["logs"][0]["warnings"])
    _code, out, _ = cli("inspect", str(bag), "--topic-map", str(tm))
    assert "collisions: unknown" in out and "collisions: 0" not in out


# -- item 18: messages that say what is damaged --------------------------------------------------


def test_damaged_length_fields_name_the_record(k_log, tmp_path):
    """One length field of each record made huge: before, 'while opening (MemoryError)'."""
    raw = k_log.read_bytes()
    at, start = footer(raw)
    seen = []
    for pos, op, _ in records(raw, 8, at):
        bad = bytearray(raw)
        bad[pos + 1 + 6] ^= 0x40  # the length's 7th byte: 2^54 more bytes than there are
        path = tmp_path / "len.mcap"
        path.write_bytes(set_summary_crc(bad) if pos >= start else bytes(bad))
        try:
            inspect_log(path)
            continue  # a record rosbags never reads by its length (a message index): read as before
        except LogError as err:
            msg = str(err)
        assert "MemoryError" not in msg and "out of memory" not in msg, msg
        seen.append(msg)
        assert "damaged length field" in msg and f"at byte {pos}" in msg, (pos, op, msg)
    assert len(seen) > 20 and any("the Header record at byte 8 declares" in m for m in seen)
    assert any("the Schema record at byte" in m for m in seen) and any("the Channel record at byte" in m for m in seen)


def test_missing_qos_key_names_the_channel(k_log, tmp_path):
    """A channel's QoS YAML without 'nsec' (summary without CRC): before, the bare '(nsec)'."""
    raw = bytearray(k_log.read_bytes())
    _at, start = footer(raw)
    i = raw.index(b"nsec:", raw.index(b"/scan", start))
    raw[i : i + 4] = b"nsex"  # one key renamed: the record keeps its length
    path = tmp_path / "qos.mcap"
    path.write_bytes(set_summary_crc(raw, recompute=False))
    for read in (lambda: read_steps(path), lambda: inspect_log(path)):
        with pytest.raises(LogError) as info:
            read()
        msg = str(info.value)
        assert "(/scan, record at byte" in msg and "offered_qos_profiles (QoS YAML) lacks the field 'nsec'" in msg, msg
        assert not msg.endswith("(nsec)")


def test_summary_damage_is_reported_as_the_summary_crc(cli, k_log, tmp_path):
    """Flips in schema and channel texts: before, utf-8 and definition parse errors."""
    raw = k_log.read_bytes()
    at, start = footer(raw)
    for pos in (start + 50, start + 1300, (start + at) // 2, at - 100):
        bad = bytearray(raw)
        bad[pos] ^= 0x80
        path = tmp_path / "sum.mcap"
        path.write_bytes(bytes(bad))
        line = one_error_line(*cli("inspect", str(path))[::2])
        assert "the MCAP summary section fails its CRC" in line, (pos, line)
        with pytest.raises(InconsistentLogError, match="fails its CRC"):
            read_steps(path)


def test_damaged_message_index_counts_from_the_chunk(cli, k_log, tmp_path):
    """The /tf_static message index's entry count flipped: before, 33,554,433 messages in 146 KB."""
    with k_log.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    cid = next(c for c, ch in summary.channels.items() if ch.topic == "/tf_static")
    ci = next(ci for ci in summary.chunk_indexes if cid in ci.message_index_offsets)
    raw = bytearray(k_log.read_bytes())
    raw[ci.message_index_offsets[cid] + 14] ^= 0x20  # its records' byte count: + 2^29
    path = tmp_path / "mi.mcap"
    path.write_bytes(bytes(raw))
    code, out, err = cli("inspect", str(path), "--json")
    assert code == 0, err
    doc = json.loads(out)["logs"][0]
    assert {t["topic"]: t["count"] for t in doc["topics"]}["/tf_static"] == 1 and doc["messages"] < 4000
    assert any("/tf_static: the message index of the chunk at byte" in w and "declares 33554433 entries" in w
               and "counted from the chunk" in w for w in doc["warnings"]), doc["warnings"]  # fmt: skip
    assert len(read_steps(path)) == 400


def test_real_bags_pass_the_structure_check(real_data):
    from revtool.logs import precheck

    for name, fmt in (("ccny_laser_scan_matcher_demo_mcap", "rosbag2-mcap"), ("fuse_turtlebot3_gazebo.bag", "rosbag1"),
                      ("leg_tracker_positive_2.bag", "rosbag1"), ("obstacle_detector_scans_demo.bag", "rosbag1")):
        precheck.check_structure(real_data / name, fmt)


def test_ros1_damaged_length_field_names_the_record(real_data, tmp_path):
    raw = bytearray((real_data / "leg_tracker_positive_2.bag").read_bytes())
    hl = struct.unpack_from("<I", raw, 13)[0]
    first = 13 + 8 + hl + struct.unpack_from("<I", raw, 13 + 4 + hl)[0]  # the record after the bag header: a chunk
    raw[first + 3] ^= 0x40
    path = tmp_path / "len.bag"
    path.write_bytes(bytes(raw))
    with pytest.raises(LogError, match=rf"damaged length field: the record header at byte {first} declares \d+ bytes, past the end"):
        read_steps(path, TopicMap(scan_topic="/right_scan"))
    with pytest.raises(LogError, match="damaged length field"):
        inspect_log(path, TopicMap(scan_topic="/right_scan"))
