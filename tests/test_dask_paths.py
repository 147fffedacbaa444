"""--executor dask with relative paths: a cluster whose worker runs in another directory.

The paths are made absolute on the client before they are sent (revtool.core.parallel), the
results and errors name each file as it was given, and a file the workers cannot see is
one error naming the file and the worker. The cluster is a real one on the loopback
address: `dask scheduler` and `dask worker` processes, the worker started in another
working directory, both torn down at the end (bounded waits throughout).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from logfactory import write_log

distributed = pytest.importorskip("distributed")

ASET = {"F": (0.15, 0.0), "B": (-0.15, 0.0), "L": (0.0, 0.73), "R": (0.0, -0.73)}
START_TIMEOUT = 60  # seconds for the scheduler and the worker to come up
LOOPBACK_HTTP = ("--no-dashboard", "--dashboard-address", "127.0.0.1:0")  # their HTTP servers (health, metrics) too


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``(address, worker_dir)``: a scheduler on 127.0.0.1 and one worker whose working
    directory is an empty folder of its own."""
    base = tmp_path_factory.mktemp("dask")
    elsewhere = base / "elsewhere"
    elsewhere.mkdir()
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}  # the worker imports this revtool
    log = (base / "cluster.log").open("wb")
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                       "--port", str(port), *LOOPBACK_HTTP], cwd=base, env=env, stdout=log, stderr=log))
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--host", "127.0.0.1",
                                       "--nthreads", "2", "--no-nanny", *LOOPBACK_HTTP, "--local-directory", str(elsewhere)],
                                      cwd=elsewhere, env=env, stdout=log, stderr=log))
        deadline = time.monotonic() + START_TIMEOUT
        with distributed.Client(address, timeout=START_TIMEOUT) as client:
            client.wait_for_workers(1, timeout=max(1.0, deadline - time.monotonic()))
            assert client.run(os.getcwd) == {w: str(elsewhere) for w in client.scheduler_info()["workers"]}
        yield address, elsewhere
    except (OSError, TimeoutError) as err:
        log.flush()
        pytest.fail(f"the dask cluster did not start ({err}): {(base / 'cluster.log').read_text(errors='replace')[-2000:]}")
    finally:
        for proc in reversed(procs):
            _stop(proc)
        log.close()


@pytest.fixture
def here(tmp_path, monkeypatch):
    """The client's working directory, with three logs at local/runs/l{0,1,2}.mcap."""
    home = tmp_path / "here"
    runs = home / "local" / "runs"
    runs.mkdir(parents=True)
    for k in range(3):
        rng = np.random.default_rng(k)
        n = 40 + 10 * k
        states = rng.uniform(0.05, 2.0, (n + 1, 8))
        acts = rng.choice(list(ASET), n).tolist()
        write_log(runs / f"l{k}.mcap", states, acts, action_set=ASET, collisions=rng.random(n) < 0.3)
    monkeypatch.chdir(home)
    return home


LOGS = ["local/runs/l0.mcap", "local/runs/l1.mcap", "local/runs/l2.mcap"]


def _both(cli, address, *args):
    """``revtool ARGS`` with the local executor, then on the cluster: both results."""
    local = cli(*args)
    remote = cli(*args, "--executor", "dask", "--scheduler", address)
    return local, remote


def test_inspect_relative_paths_same_as_local(cli, cluster, here):
    address, elsewhere = cluster
    assert not (elsewhere / LOGS[0]).exists()
    (c1, out1, _), (c2, out2, err2) = _both(cli, address, "inspect", *LOGS, "--json")
    assert (c1, c2) == (0, 0), err2
    assert json.loads(out2) == json.loads(out1)
    assert [s["path"] for s in json.loads(out2)["logs"]] == LOGS  # as typed
    (c1, out1, _), (c2, out2, _) = _both(cli, address, "inspect", LOGS[1], "-q")
    assert c1 == c2 == 0 and out2 == out1 and LOGS[1] in out2


def test_learn_relative_paths_same_as_local(cli, cluster, here):
    address, _ = cluster
    local = cli("learn", *LOGS, "-o", "local.rmodel", "--json", "-q")
    remote = cli("learn", *LOGS, "-o", "remote.rmodel", "--json", "-q", "--executor", "dask", "--scheduler", address)
    assert local[0] == remote[0] == 0, remote[2]
    j1, j2 = json.loads(local[1]), json.loads(remote[1])
    assert (j1.pop("output"), j2.pop("output")) == ("local.rmodel", "remote.rmodel")
    assert j2 == j1
    from revtool.reversibility import ReversibilityModel

    m1, m2 = ReversibilityModel.load(here / "local.rmodel"), ReversibilityModel.load(here / "remote.rmodel")
    assert [s.path for s in m2.sources] == [s.path for s in m1.sources] == LOGS
    assert [s.sha256 for s in m2.sources] == [s.sha256 for s in m1.sources]


def test_evaluate_relative_paths_same_as_local(cli, cluster, here):
    address, _ = cluster
    (c1, out1, _), (c2, out2, err2) = _both(cli, address, "evaluate", LOGS[0], "--train", LOGS[1],
                                             "--methods", "reversibility,qlearning", "-j", "1", "--json", "-q")
    assert (c1, c2) == (0, 0), err2
    j1, j2 = json.loads(out1), json.loads(out2)
    assert j2 == j1 and j2["logs"] == [LOGS[0]] and j2["train"] == [LOGS[1]]


def test_read_steps_on_the_cluster_names_sources_as_given(cluster, here):
    from revtool.logs import read_steps

    address, _ = cluster
    local = read_steps([Path(p) for p in LOGS])
    remote = read_steps([Path(p) for p in LOGS], executor="dask", scheduler=address)
    assert [s.path for s in remote.sources] == [s.path for s in local.sources] == LOGS
    assert [m["step_source"] for m in remote.meta["per_file"]] == [m["step_source"] for m in local.meta["per_file"]]
    np.testing.assert_array_equal(remote.state_before, local.state_before)
    assert remote.meta["collision_labels"] == local.meta["collision_labels"]


def test_a_missing_file_is_the_local_error(cli, cluster, here):
    address, _ = cluster
    (c1, _, err1), (c2, _, err2) = _both(cli, address, "inspect", LOGS[0], "local/runs/missing.mcap")
    assert c1 == c2 == 1
    assert err2 == err1 == "error: local/runs/missing.mcap: no such file or directory\n"
    (tmp := here / "local" / "runs" / "empty.mcap").write_bytes(b"")
    (c1, _, err1), (c2, _, err2) = _both(cli, address, "learn", "local/runs/empty.mcap", "-o", "m.rmodel", "-q")
    assert c1 == c2 == 1 and err2 == err1 and "local/runs/empty.mcap" in err2 and str(tmp) not in err2


def test_a_file_the_workers_cannot_see_is_one_error_naming_it_and_the_worker(cli, here, monkeypatch):
    """A worker that lacks a path the client has (no shared filesystem): said as such. The
    worker here runs in this process, and is told it sees no file under local/runs/l1."""
    import revtool.core.parallel as par

    seen = par._worker_sees
    monkeypatch.setattr(par, "_worker_sees", lambda p: "l1.mcap" not in str(p) and seen(p))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  worker_dashboard_address="127.0.0.1:0") as lc:  # in-process
        worker = next(iter(lc.scheduler_info["workers"]))
        for cmd in (["inspect", *LOGS], ["learn", *LOGS, "-o", "m.rmodel", "-q"], ["evaluate", *LOGS, "-q"]):
            code, out, err = cli(*cmd, "--executor", "dask", "--scheduler", lc.scheduler_address)
            assert code == 1 and out == ""
            assert err.count("\n") == 1 and err.startswith("error: local/runs/l1.mcap: "), err
            assert f"Dask worker {worker} cannot see this file" in err and str(here / LOGS[1]) in err
            assert "no such file or directory" not in err
    assert not (here / "m.rmodel").exists()


def test_relabel_names_paths_as_given():
    from revtool.core.parallel import _relabel
    from revtool.core.steptable import SourceFile

    abs_, given = "/data/me/local/runs/a.mcap", "local/runs/a.mcap"
    value = {"path": abs_, "warnings": (f"{abs_}: summary missing",), "n": 3, "where": Path(abs_),
             "sources": [SourceFile(abs_, "0" * 64, "mcap")], "other": "/data/me/b.mcap"}
    out = _relabel(value, abs_, given)
    assert out == {"path": given, "warnings": (f"{given}: summary missing",), "n": 3, "where": Path(given),
                   "sources": [SourceFile(given, "0" * 64, "mcap")], "other": "/data/me/b.mcap"}
    untouched = {"a": ("x", [1, 2]), "arr": np.zeros(3)}
    assert _relabel(untouched, abs_, given) is untouched
