"""Derived collision labels, odometry treatments, segmentation messages and the learnability verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest

from revtool.core.errors import StepTableError
from revtool.core.steptable import ActionSet, StepTable
from revtool.logs import TopicMap, read_steps
from revtool.logs.labels import completion, derive, from_bumper, stall_threshold
from revtool.logs.segment import from_cmd_vel, from_odometry
from revtool.logs.verdict import MIN_REVERSALS, verdict
from sim_logger.mcap_log import T_ODOM, RunLogWriter, typestore

S = 1_000_000_000


def _odometry(n_moves: int = 4):
    """Odometry at 10 Hz: still 1 s, then forward 0.3 s and still 1 s, n_moves times."""
    t, x = [], []
    pos, now = 0.0, 0
    for _ in range(n_moves):
        for _ in range(10):
            t.append(now), x.append(pos)
            now += S // 10
        for _ in range(3):
            pos += 0.05
            t.append(now), x.append(pos)
            now += S // 10
    for _ in range(10):
        t.append(now), x.append(pos)
        now += S // 10
    t = np.array(t, np.int64)
    return t, np.array(x), np.zeros(len(t)), np.zeros(len(t))


def test_bad_odometry_samples_are_dropped_and_counted():
    t, x, y, yaw = _odometry()
    kw = {"still_speed": 0.01, "still_turn_rate": 0.02}
    base = from_odometry(t, x, y, yaw, **kw)
    assert len(base) == 4 and not base.treatments
    np.testing.assert_allclose(base.action[:, 0], 0.15, atol=1e-9)
    # NaN odometry: dropped (never a NaN action that snaps to an arbitrary action).
    xn = x.copy()
    xn[12] = np.nan
    seg = from_odometry(t, xn, y, yaw, **kw)
    assert seg.treatments == {"dropped_nan_odometry": 1} and np.isfinite(seg.action).all() and len(seg) == 4
    # A zero quaternion: its yaw would read 0; dropped. Every quaternion zero: an error.
    q = np.ones(len(t))
    q[25] = 0.0
    seg = from_odometry(t, x, y, yaw, qnorm=q, **kw)
    assert seg.treatments == {"dropped_zero_quaternion": 1} and len(seg) == 4
    with pytest.raises(StepTableError, match="every orientation is a zero quaternion"):
        from_odometry(t, x, y, yaw, qnorm=np.zeros(len(t)), source="bag: /odom", **kw)
    # Header stamps going backwards (the log time still increases): dropped, counted.
    stamp = t.copy()
    stamp[30] = stamp[20]
    seg = from_odometry(t, x, y, yaw, stamp=stamp, **kw)
    assert seg.treatments == {"dropped_backwards_odometry": 1} and len(seg) == 4


def test_bad_odometry_in_a_log_is_counted(cli, tmp_path):
    """End to end (issue 12 item 17): odometry messages whose orientation is (0, 0, 0, 0), one
    whose header stamp goes backwards and one NaN position, in an MCAP: each dropped, counted
    in the table's meta and shown by inspect."""
    T = typestore().types
    path = tmp_path / "zq.mcap"
    t, x, _, _ = _odometry(3)
    with RunLogWriter(path, {}, run_topic=False) as log:
        for i, (ti, xi) in enumerate(zip(t, x, strict=True)):
            zero = i % 7 == 3
            q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=0.0 if zero else 1.0)
            stamp = int(ti) + S - (S if i == 20 else 0)  # sample 20 (still): its stamp 1 s back
            xi = math.nan if i == 30 else xi  # sample 30 (still): NaN position
            msg = T[T_ODOM](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=stamp // S, nanosec=stamp % S), frame_id="odom"),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=float(xi), y=0.0, z=0.0), orientation=q), covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                    linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0), angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                    covariance=np.zeros(36)),
            )  # fmt: skip
            log.write("/odom", T_ODOM, int(ti), bytes(typestore().serialize_cdr(msg, T_ODOM, little_endian=True)))
            log.scan(int(ti), np.full(8, 1.0 + 0.01 * i), -math.pi, math.pi / 4, 0.0, 5.0)
    table = read_steps(path, TopicMap(snap_actions="none"))
    zero = sum(i % 7 == 3 for i in range(len(t)))
    assert table.meta["dropped_zero_quaternion"] == zero
    assert table.meta["dropped_backwards_odometry"] == 1 and table.meta["dropped_nan_odometry"] == 1
    assert len(table) == 3 and np.isfinite(table.action_vec).all()
    tm = tmp_path / "t.toml"
    tm.write_text('[snap]\nactions = "none"\n')
    code, out, err = cli("inspect", str(path), "--topic-map", str(tm))
    assert code == 0, err
    text = " ".join(out.split())
    for key, n in (("dropped_nan_odometry", 1), ("dropped_zero_quaternion", zero), ("dropped_backwards_odometry", 1)):
        assert f"{key} {n}" in text, text


def test_cmd_vel_message_names_the_missing_stationary_period():
    """Issue 12 item 20: the real cause, not a max_step_s suggestion when it is set."""
    t = np.arange(0, 30) * S // 10
    v = np.full(30, 0.2)
    v[20:] = 0.0  # moving from the first command on, then still
    for max_step_s in (0.0, 5.0):  # not splitting, and set (longer than the 2 s motion)
        seg = from_cmd_vel(t, v, np.zeros(30), still_speed=0.01, still_turn_rate=0.02, max_step_s=max_step_s)
        assert len(seg) == 0 and seg.dropped_partial == 1
        assert "first cmd_vel sample already moves (no stationary period before the motion)" in seg.reason
        assert "max_step_s" not in seg.reason
    # Split into pieces, only the piece touching the log's start is lost.
    seg = from_cmd_vel(t, v, np.zeros(30), still_speed=0.01, still_turn_rate=0.02, max_step_s=0.5)
    assert len(seg) == 3 and seg.dropped_partial == 1


def test_bumper_window_and_stall_threshold():
    start = np.array([0, 10, 20, 30]) * S
    end = start + S
    bumps = np.array([5 * S // 10, 21 * S + S // 20])  # inside step 0; 50 ms after step 2's end
    np.testing.assert_array_equal(from_bumper(bumps, start, end, S // 20), [True, False, True, False])
    rng = np.random.default_rng(0)
    free = rng.normal(1.0, 0.02, 300)
    stalled = rng.uniform(0.0, 0.6, 40)
    c = np.concatenate([free, stalled])
    cut, info = stall_threshold(c)
    assert 0.8 < cut < 0.95 and info["below"] >= 40
    assert stall_threshold(rng.uniform(0, 0.4, 50))[0] is None  # no free-motion mode: no labels
    # completion: projection of achieved on commanded, per-component units
    cmd = np.array([[0.15, 0.0], [0.0, 0.7], [0.15, 0.0]])
    ach = np.array([[0.15, 0.0], [0.0, 0.35], [0.0, 0.0]])
    np.testing.assert_allclose(completion(cmd, ach), [1.0, 0.5, 0.0])
    lab = derive(start, end, commanded=np.tile(cmd[:1], (4, 1)), achieved=np.tile(ach[:1], (4, 1)),
                 motion_topics=("/cmd_vel", "/odom"))  # fmt: skip
    # 4 steps: too few for a noise floor, so no labels (not "0 collisions"; issue 26 item 15)
    assert lab.source == "none" and "commanded /cmd_vel vs achieved /odom" in lab.description and not lab.known.any()
    start12 = np.arange(12) * 10 * S
    lab = derive(start12, start12 + S, commanded=np.tile(cmd[:1], (12, 1)), achieved=np.tile(ach[:1], (12, 1)),
                 motion_topics=("/cmd_vel", "/odom"))  # fmt: skip
    assert lab.source == "stall" and "commanded /cmd_vel vs achieved /odom" in lab.description and lab.known.all()
    assert derive(start, end).source == "none" and not derive(start, end).known.any()


def _table(names: list[str]) -> StepTable:
    aset = ActionSet.from_dict({"actions": [{"name": "F", "vec": [0.1, 0]}, {"name": "B", "vec": [-0.1, 0]},
                                            {"name": "L", "vec": [0, 0.5]}], "reverse": {"F": "B", "B": "F"}})  # fmt: skip
    ids = np.array([aset.names.index(n) for n in names])
    n = len(ids)
    return StepTable(np.zeros((n, 2)), np.zeros((n, 2)), ids, aset.vectors()[ids], np.zeros(n, bool), np.ones(n, bool),
                     np.arange(n), np.zeros(n, np.int64), ("a", "b"), action_set=aset)  # fmt: skip


def test_verdict_counts_reversals_per_pair():
    few = verdict(_table(["F", "B", "L", "F", "L", "B"]))
    assert few["reversals"] == {"F->B": 1} and few["total"] == 1 and not few["learnable"]
    assert f"1 reversals in 6 steps (F->B 1), need {MIN_REVERSALS}; record the pairs pattern" in few["line"]
    many = verdict(_table(["F", "B", "L"] * 12 + ["B", "F", "L"] * 10))
    assert many["learnable"] and many["reversals"] == {"B->F": 10, "F->B": 12} and many["total"] == 22
    assert many["line"] == "enough to learn: 22 reversals in 66 steps (B->F 10, F->B 12)"
    none = verdict(_table(["F", "L", "F", "L"]))
    assert "0 reversals in 4 steps (no step is followed by its reverse; pairs F->B, B->F)" in none["line"]
