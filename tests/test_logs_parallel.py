"""Reading many logs in parallel (revtool.core.parallel): same tables, same order, same errors."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
from logfactory import write_log
from test_logs_fast import assert_same

from revtool.core.errors import LogError, UsageError
from revtool.core.parallel import check_workers, parallel_map
from revtool.logs import read_steps

ASET = {"F": (0.15, 0.0), "B": (-0.15, 0.0), "L": (0.0, 0.73), "R": (0.0, -0.73)}


@pytest.fixture
def logs(tmp_path):
    out = []
    for k in range(3):
        rng = np.random.default_rng(k)
        n = 30 + 10 * k
        states = rng.uniform(0.05, 2.0, (n + 1, 8))
        acts = rng.choice(list(ASET), n).tolist()
        out.append(write_log(tmp_path / f"l{k}.mcap", states, acts, action_set=ASET, collisions=rng.random(n) < 0.3))
    return out


@pytest.mark.slow
def test_two_workers_same_table_in_order(logs):
    serial = read_steps(logs)
    both = read_steps(logs, workers=2)
    assert_same(both, serial)
    assert [s.path for s in both.sources] == [str(p) for p in logs]
    reversed_ = read_steps(logs[::-1], workers=2)
    assert [s.path for s in reversed_.sources] == [str(p) for p in logs[::-1]]


def test_first_failing_file_in_input_order(logs, tmp_path):
    (tmp_path / "empty.mcap").write_bytes(b"")
    bad = [logs[0], tmp_path / "missing.mcap", tmp_path / "empty.mcap"]
    with pytest.raises(LogError) as serial:
        read_steps(bad)
    with pytest.raises(LogError) as parallel:
        read_steps(bad, workers=2)
    assert str(parallel.value) == str(serial.value) and "missing.mcap" in str(serial.value)


def test_table_pickles_as_it_was(logs):
    table = read_steps(logs[0])
    back = pickle.loads(pickle.dumps(table))
    assert_same(back, table)
    assert not back.state_before.flags.writeable and type(back.meta) is type(table.meta)


@pytest.mark.slow
def test_dask_cluster_same_table(logs):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as lc:
        table = read_steps(logs, executor="dask", scheduler=lc.scheduler_address)
    # The cluster's workers may see paths this process cannot: the SHA-256 comes back computed.
    assert all(isinstance(s.digest, str) for s in table.sources)
    assert_same(table, read_steps(logs))


def test_check_workers():
    check_workers(3)
    check_workers(1, "dask", "tcp://h:8786")
    for args, msg in [((0,), "--workers"), ((2, "threads"), "--executor"), ((1, "dask"), "--scheduler"),
                      ((1, "local", "tcp://h:1"), "only used with")]:  # fmt: skip
        with pytest.raises(UsageError, match=msg):
            check_workers(*args)
    assert parallel_map(str, ["a", "b"], workers=2) == ["a", "b"]


@pytest.mark.slow
def test_cli_j2_same_as_j1(cli, logs, tmp_path):
    paths = [str(p) for p in logs]
    code1, out1, _ = cli("inspect", *paths, "--json")
    code2, out2, _ = cli("inspect", *paths, "-j", "2", "--json")
    assert code1 == code2 == 0 and json.loads(out1) == json.loads(out2)
    m1, m2 = tmp_path / "a.rmodel", tmp_path / "b.rmodel"
    code1, out1, _ = cli("learn", *paths, "-o", str(m1), "--json", "-q")
    code2, out2, _ = cli("learn", *paths, "-j", "2", "-o", str(m2), "--json", "-q")
    assert code1 == code2 == 0
    j1, j2 = json.loads(out1), json.loads(out2)
    j1.pop("output"), j2.pop("output")
    assert j1 == j2


@pytest.mark.parametrize("cmd", ["inspect", "learn", "identify-pairs", "evaluate"])
def test_cli_executor_usage_errors(cli, logs, tmp_path, cmd):
    out = [] if cmd in ("inspect", "evaluate") else ["-o", str(tmp_path / "o")]
    code, _, err = cli(cmd, str(logs[0]), *out, "--executor", "dask")
    assert code == 2 and "--scheduler" in err
    code, _, err = cli(cmd, str(logs[0]), *out, "--scheduler", "tcp://h:1")
    assert code == 2 and "only used with --executor dask" in err
