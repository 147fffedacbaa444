"""revtool.logs on revtool logs written in tmp_path: steps, states, treatment of ranges, errors."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from logfactory import write_log

from revtool.core.errors import LogError, RevtoolError, StepTableError, TopicError, UsageError
from revtool.logs import TopicMap, parse_channels, read_steps
from sim_logger.mcap_log import RunLogWriter

ASET = {"F": (0.016, 0.0), "B": (-0.016, 0.0), "L": (0.0, math.radians(30)), "R": (0.0, -math.radians(30))}


def _log(tmp_path, n=40, d=8, seed=0, name="k.mcap", **kw):
    rng = np.random.default_rng(seed)
    states = rng.integers(0, 1000, (n + 1, d)).astype(float)
    acts = rng.choice(list(ASET), n).tolist()
    coll = rng.random(n) < 0.25
    path = write_log(tmp_path / name, states, acts, collisions=coll, action_set=ASET, scale=1.0, **kw)
    return path, states, acts, coll


def test_revtool_log_becomes_the_step_table(tmp_path):
    path, states, acts, coll = _log(tmp_path)
    t = read_steps(path)
    assert len(t) == 40 and t.n_channels == 8
    np.testing.assert_array_equal(t.state_before, states[:-1])
    np.testing.assert_array_equal(t.state_after, states[1:])
    assert list(t.action_names()) == acts
    np.testing.assert_array_equal(t.collision, coll)
    assert t.collision_known.all() and t.has_ground_truth
    assert t.action_set.names == ("F", "B", "L", "R") and t.action_set.reverse["L"] == "R"
    np.testing.assert_allclose(t.action_vec, [ASET[a] for a in acts])
    assert t.channels == tuple(f"s{i}" for i in range(8))
    assert np.all(np.diff(t.t) > 0) and (t.episode == 0).all()
    assert t.sources[0].sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert t.sources[0].format == "mcap"


def test_scale_from_run_info(tmp_path):
    rng = np.random.default_rng(2)
    states = rng.uniform(10, 100, (6, 4))
    path = write_log(tmp_path / "s.mcap", states, ["F"] * 5, action_set=ASET, scale=1000.0)
    t = read_steps(path)
    assert t.scale == 1000.0
    np.testing.assert_allclose(t.state_before, states[:-1], rtol=1e-6)


def test_episodes_and_several_files(tmp_path):
    a, *_ = _log(tmp_path, n=10, name="a.mcap")
    rng = np.random.default_rng(5)
    two = [rng.integers(0, 9, (4, 8)).astype(float), rng.integers(0, 9, (6, 8)).astype(float)]
    b = write_log(tmp_path / "b.mcap", two, ["F", "B", "L", "R", "F", "B", "L", "R"], action_set=ASET)
    tb = read_steps(b)
    assert tb.episode.tolist() == [0, 0, 0, 1, 1, 1, 1, 1]
    both = read_steps([a, b])
    assert len(both) == 18 and both.episode.tolist() == [0] * 10 + [1, 1, 1, 2, 2, 2, 2, 2]
    assert [s.path for s in both.sources] == [str(a), str(b)]


def test_channels_by_index_range_and_angle(tmp_path):
    path, states, *_ = _log(tmp_path, d=8)
    t = read_steps(path, TopicMap(channels="0,2,4"))
    np.testing.assert_array_equal(t.state_before, states[:-1][:, [0, 2, 4]])
    assert t.channels == ("s0", "s2", "s4")
    assert read_steps(path, TopicMap(channels="1:8:3")).n_channels == 3
    # 8 beams from -180 deg every 45 deg: -90 deg is beam 2, 0 deg is beam 4.
    t = read_steps(path, TopicMap(channels="deg:-90,0"))
    np.testing.assert_array_equal(t.state_after, states[1:][:, [2, 4]])
    with pytest.raises(UsageError, match="outside"):
        read_steps(path, TopicMap(channels="0,8"))
    with pytest.raises(UsageError, match="cannot parse"):
        TopicMap(channels="a,b")


def test_rep117_inf_replaced_and_nan_steps_dropped(tmp_path):
    states = np.full((7, 4), 2.0)
    states[1, 0] = np.inf  # boundary 1: after of step 0, before of step 1
    states[2, 1] = -np.inf
    states[4, 3] = np.nan  # boundary 4: steps 3 and 4 are dropped
    path = write_log(tmp_path / "n.mcap", states, ["F"] * 6, action_set=ASET, range_min=0.05, range_max=5.0)
    t = read_steps(path)
    assert len(t) == 4 and t.meta["dropped_nan_steps"] == 2 and t.meta["steps_read"] == 6
    assert t.meta["replaced_pos_inf"] == 1 and t.meta["replaced_neg_inf"] == 1
    assert t.state_after[0, 0] == pytest.approx(5.0) and t.state_before[1, 0] == pytest.approx(5.0)
    assert t.state_before[2, 1] == pytest.approx(0.05)
    assert np.isfinite(t.state_before).all() and np.isfinite(t.state_after).all()
    # steps 2 and 5 were not consecutive: the gap starts a new episode
    assert t.episode.tolist() == [0, 0, 0, 1]


def test_no_reversal_across_dropped_nan_steps(tmp_path):
    from revtool.reversibility import ReversibilityParams, online_assess

    aset = {"F": (0.1, 0.0), "B": (-0.1, 0.0)}
    states = np.full((5, 3), 2.0)
    states[2, 0] = np.nan  # steps 1 and 2 go: F then B meet across the gap
    path = write_log(tmp_path / "gap.mcap", states, ["F", "F", "B", "B"], action_set=aset, reverse={"F": "B", "B": "F"})
    t = read_steps(path)
    assert t.action_names().tolist() == ["F", "B"] and t.episode.tolist() == [0, 1]
    with pytest.raises(RevtoolError, match="revers"):
        online_assess(t, ReversibilityParams(eps_orig=1.0, eps_rev=1.0))


def test_beam_count_change_names_the_message(tmp_path):
    path = tmp_path / "beams.mcap"
    with RunLogWriter(path, {"actions": [{"name": "F", "vec": [0.1, 0.0]}], "state": {"topic": "/scan", "scale": 1.0}}) as log:
        for i in range(8):
            log.scan(i * 10, np.ones(9 if i >= 5 else 8), -1.0, 0.1, 0.0, 4.0)
            if i:
                log.action((i - 1) * 10, i * 10, step=i - 1, action="F", action_id=0)
    with pytest.raises(StepTableError, match=r"/scan: message 5 has 9 beams, the topic's first message 8"):
        read_steps(path)


def test_missing_scan_for_a_step_is_an_error(tmp_path):
    path = tmp_path / "gap.mcap"
    with RunLogWriter(path, {"actions": [{"name": "F", "vec": [0.1, 0.0]}]}) as log:
        log.scan(0, np.ones(4), -1.0, 0.1, 0.0, 4.0)
        log.action(0, 10, step=0, action="F", action_id=0)
    with pytest.raises(StepTableError, match=r"step 0 .*no /scan message at its end time"):
        read_steps(path)


def test_action_id_outside_action_set(tmp_path):
    path = tmp_path / "aid.mcap"
    with RunLogWriter(path, {"actions": [{"name": "F", "vec": [0.1, 0.0]}]}) as log:
        log.scan(0, np.ones(4), -1.0, 0.1, 0.0, 4.0)
        log.scan(10, np.ones(4), -1.0, 0.1, 0.0, 4.0)
        log.action(0, 10, step=0, action="Q", action_id=3)
    with pytest.raises(StepTableError, match="action_id 3 is outside"):
        read_steps(path)


@pytest.mark.parametrize("make, match", [
    (lambda p: p / "nope.mcap", "no such file"),
    (lambda p: (p / "empty").mkdir() or p / "empty", "empty directory"),
    (lambda p: (p / "t.mcap").write_text("hello, I am text\n") and p / "t.mcap", "not a log: text file"),
    (lambda p: (p / "z.mcap").write_bytes(b"") or p / "z.mcap", "empty file"),
    (lambda p: (p / "d").mkdir() or ((p / "d" / "x.txt").write_text("x") and p / "d"), "no metadata.yaml"),
], ids=["missing", "empty-dir", "text-named-mcap", "empty-file", "dir-without-metadata"])  # fmt: skip
def test_bad_paths(tmp_path, make, match):
    with pytest.raises(LogError, match=match):
        read_steps(make(tmp_path))


def test_truncated_mcap_at_several_offsets(tmp_path):
    path, *_ = _log(tmp_path, n=30)
    data = path.read_bytes()
    for frac in (0.02, 0.1, 0.33, 0.5, 0.8, 0.97, 0.999):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        with pytest.raises(LogError, match=str(cut)):
            read_steps(cut)


def test_no_laser_scan_topic(tmp_path):
    path = tmp_path / "odom_only.mcap"
    with RunLogWriter(path, {"actions": []}) as log:
        log.odom(0, 0, 0, 0)
    with pytest.raises(TopicError, match=r"no sensor_msgs/LaserScan topic.*topics: /odom \(nav_msgs/msg/Odometry\)"):
        read_steps(path)


def test_topic_map_toml(tmp_path):
    f = tmp_path / "map.toml"
    f.write_text('scan_topic = "front_scan"\nchannels = "0:10"\nscale = 1000\n[segmentation]\nmax_step_s = 2.5\n'
                 '[snap]\nactions = [{name = "F", vec = [0.1, 0.0]}, {name = "B", vec = [-0.1, 0.0]}]\nreverse = {F = "B", B = "F"}\n')  # fmt: skip
    tm = TopicMap.from_toml(f)
    assert tm.scan_topic == "front_scan" and tm.scale == 1000.0 and tm.max_step_s == 2.5
    assert tm.snap_actions.names == ("F", "B") and tm.snap_actions.reverse["F"] == "B"
    assert tm.merged(scan_topic="/rear_scan", odom_topic=None).scan_topic == "/rear_scan"
    f.write_text('scan_topik = "x"\n')
    with pytest.raises(LogError, match="scan_topik: unknown key"):
        TopicMap.from_toml(f)
    f.write_text("scale = 'big'\n")
    with pytest.raises(LogError, match="scale: expected a number"):
        TopicMap.from_toml(f)
    f.write_text("scale = [\n")
    with pytest.raises(LogError, match="invalid TOML"):
        TopicMap.from_toml(f)
    with pytest.raises(UsageError, match="ros-distro"):
        TopicMap(ros_distro="hydro")


def test_parse_channels_names():
    idx, names = parse_channels("deg:-90,90", 181, math.radians(-90), math.radians(1))
    assert idx.tolist() == [0, 180] and names == ("-90deg", "90deg")


@pytest.mark.parametrize("batch", [1, 3, 7])
def test_small_batches_give_the_same_table(tmp_path, monkeypatch, batch):
    """The hot loop decodes in batches; batch boundaries must not lose or reorder anything."""
    import revtool.logs.messages as messages

    states = np.arange(26 * 5, dtype=float).reshape(26, 5)
    states[7, 1], states[11, 2], states[13, 0] = np.inf, -np.inf, np.nan
    path = write_log(tmp_path / "b.mcap", states, ["F", "B"] * 12 + ["F"], action_set=ASET, range_max=500.0)
    ref = read_steps(path)
    monkeypatch.setattr(messages, "BATCH", batch)
    small = read_steps(path)
    for name in ("state_before", "state_after", "action_id", "t", "collision"):
        np.testing.assert_array_equal(getattr(small, name), getattr(ref, name))
    assert len(ref) == 23 and ref.meta["dropped_nan_steps"] == 2
    assert small.meta["replaced_pos_inf"] == ref.meta["replaced_pos_inf"] == 1


@pytest.mark.parametrize("mapped_bytes", [1, 1 << 62])
def test_large_state_array_is_writable_float64(monkeypatch, mapped_bytes):
    import mmap

    from revtool.logs import messages

    monkeypatch.setattr(messages, "MAPPED_BYTES", mapped_bytes)  # its own mapping, or np.empty
    st = messages.StateArray(5000, 421)
    a = st.array
    for first in range(0, 5000, 700):  # as the reader writes it: batch by batch, each prepared first
        st.prepare(first, 700)
        a[first : first + 700] = 2.5
    assert a.shape == (5000, 421) and a.dtype == np.float64 and float(a.sum()) == 2.5 * 5000 * 421
    mapped = a.base is not None and isinstance(a.base.base, memoryview) and isinstance(a.base.base.obj, mmap.mmap)
    assert mapped == (mapped_bytes == 1)
    b = messages.alloc_states(3, 2)
    b[...] = 1.0
    assert float(b.sum()) == 6.0 and float(a[1:].copy().sum()) == 2.5 * 4999 * 421


def test_scans_without_ranges(tmp_path):
    path = tmp_path / "empty_scans.mcap"
    with RunLogWriter(path, {"actions": [{"name": "F", "vec": [0.1, 0.0]}]}) as log:
        log.scan(0, [], -1.0, 0.1, 0.0, 4.0)
        log.scan(10, [], -1.0, 0.1, 0.0, 4.0)
        log.action(0, 10, step=0, action="F", action_id=0)
    with pytest.raises(StepTableError, match="has no ranges"):
        read_steps(path)


def test_source_sha256_is_computed_on_first_use_and_refuses_a_changed_log(tmp_path):
    from revtool.core.steptable import FileDigest

    a, *_ = _log(tmp_path, n=10, name="a.mcap")
    b, *_ = _log(tmp_path, n=12, name="b.mcap")
    both = read_steps([a, b])
    # Logs of different sizes cannot be the same log: reading did not hash them.
    assert all(isinstance(s.digest, FileDigest) for s in both.sources)
    assert both.sources[0].sha256 == hashlib.sha256(a.read_bytes()).hexdigest()
    assert isinstance(both.sources[0].digest, str)  # computed once, then kept
    with b.open("ab") as fh:  # the log changes after it was read
        fh.write(b"\0")
    with pytest.raises(LogError, match="changed since it was read"):
        _ = both.sources[1].sha256


def test_a_model_keeps_its_sources_sha256_after_the_log_is_gone(tmp_path):
    from revtool.reversibility import ReversibilityModel

    log, *_ = _log(tmp_path, n=40, name="gone.mcap")
    want = hashlib.sha256(log.read_bytes()).hexdigest()
    model = ReversibilityModel.fit(read_steps(log))  # taken at fit time, while the log exists
    log.unlink()
    model.save(tmp_path / "m.rmodel")
    assert ReversibilityModel.load(tmp_path / "m.rmodel").sources[0].sha256 == want
