"""--executor dask with relative paths: a cluster whose workers run in another directory.

The paths are made absolute on the client before they are sent (revtool.core.parallel), the
results and errors name each file as it was given, and a file the workers do not see as the
client does is sent to them as bytes (one note on stderr says which happened). The cluster
is a real one on the loopback address: a `dask scheduler` and two `dask worker` processes,
the workers started in another working directory, all torn down at the end (bounded waits
throughout). The workers load a preload module that makes them blind to the client's files
while the test asks (the `blind` fixture): a cluster without a shared file system.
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


BLIND_PRELOAD = """
import os

import revtool.core.parallel as par

_sees = getattr(par, "_unpatched_worker_sees", par._worker_sees)  # dask may run this module twice
par._unpatched_worker_sees = _sees


def _blind_sees(path, stamp):
    \"\"\"Blind to every path holding the marker file's text, while the marker exists.\"\"\"
    try:
        with open(os.environ["REVTOOL_TEST_BLIND"]) as fh:
            text = fh.read()
    except OSError:
        return _sees(path, stamp)
    return text not in str(path) and _sees(path, stamp)


par._worker_sees = _blind_sees
"""


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``(address, worker_dir, marker)``: a scheduler on 127.0.0.1 and two workers whose
    working directory is an empty folder of their own (blind to what ``marker`` names)."""
    base = tmp_path_factory.mktemp("dask")
    elsewhere = base / "elsewhere"
    elsewhere.mkdir()
    (base / "blind_preload.py").write_text(BLIND_PRELOAD)
    marker = base / "blind"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p),  # the workers import this revtool
           "REVTOOL_TEST_BLIND": str(marker)}
    log = (base / "cluster.log").open("wb")
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                       "--port", str(port), *LOOPBACK_HTTP], cwd=base, env=env, stdout=log, stderr=log))
        for k in range(2):
            scratch = elsewhere / f"w{k}"
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--host", "127.0.0.1",
                                           "--nthreads", "1", "--no-nanny", *LOOPBACK_HTTP, "--local-directory", str(scratch),
                                           "--preload", str(base / "blind_preload.py")],
                                          cwd=elsewhere, env=env, stdout=log, stderr=log))
        deadline = time.monotonic() + START_TIMEOUT
        with distributed.Client(address, timeout=START_TIMEOUT) as client:
            client.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
            assert client.run(os.getcwd) == {w: str(elsewhere) for w in client.scheduler_info()["workers"]}
        yield address, elsewhere, marker
    except (OSError, TimeoutError) as err:
        log.flush()
        pytest.fail(f"the dask cluster did not start ({err}): {(base / 'cluster.log').read_text(errors='replace')[-2000:]}")
    finally:
        for proc in reversed(procs):
            _stop(proc)
        log.close()


@pytest.fixture
def blind(cluster):
    """``blind(text)``: the workers see no file whose path holds ``text`` (all: ``""``) until the test ends."""
    marker = cluster[2]

    def set_(text: str = "") -> None:
        marker.write_text(text)

    yield set_
    marker.unlink(missing_ok=True)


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
    address, elsewhere, _ = cluster
    assert not (elsewhere / LOGS[0]).exists()
    (c1, out1, _), (c2, out2, err2) = _both(cli, address, "inspect", *LOGS, "--json")
    assert (c1, c2) == (0, 0), err2
    assert json.loads(out2) == json.loads(out1)
    assert [s["path"] for s in json.loads(out2)["logs"]] == LOGS  # as typed
    (c1, out1, _), (c2, out2, _) = _both(cli, address, "inspect", LOGS[1], "-q")
    assert c1 == c2 == 0 and out2 == out1 and LOGS[1] in out2


def test_learn_relative_paths_same_as_local(cli, cluster, here):
    address, _, _ = cluster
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
    address, _, _ = cluster
    (c1, out1, _), (c2, out2, err2) = _both(cli, address, "evaluate", LOGS[0], "--train", LOGS[1],
                                             "--methods", "reversibility,qlearning", "-j", "1", "--json", "-q")
    assert (c1, c2) == (0, 0), err2
    j1, j2 = json.loads(out1), json.loads(out2)
    assert j2 == j1 and j2["logs"] == [LOGS[0]] and j2["train"] == [LOGS[1]]


def test_read_steps_on_the_cluster_names_sources_as_given(cluster, here):
    from revtool.logs import read_steps

    address, _, _ = cluster
    local = read_steps([Path(p) for p in LOGS])
    remote = read_steps([Path(p) for p in LOGS], executor="dask", scheduler=address)
    assert [s.path for s in remote.sources] == [s.path for s in local.sources] == LOGS
    assert [m["step_source"] for m in remote.meta["per_file"]] == [m["step_source"] for m in local.meta["per_file"]]
    np.testing.assert_array_equal(remote.state_before, local.state_before)
    assert remote.meta["collision_labels"] == local.meta["collision_labels"]


def test_a_missing_file_is_the_local_error(cli, cluster, here):
    address, _, _ = cluster
    (c1, _, err1), (c2, _, err2) = _both(cli, address, "inspect", LOGS[0], "local/runs/missing.mcap")
    assert c1 == c2 == 1
    assert err1 == "error: local/runs/missing.mcap: no such file or directory\n"
    assert err2 == SHARED + err1  # the file that is there: read from the shared file system
    (tmp := here / "local" / "runs" / "empty.mcap").write_bytes(b"")
    (c1, _, err1), (c2, _, err2) = _both(cli, address, "learn", "local/runs/empty.mcap", "-o", "m.rmodel", "-q")
    assert c1 == c2 == 1 and err2 == err1 and "local/runs/empty.mcap" in err2 and str(tmp) not in err2  # -q: no note


SHARED = "dask: the workers read the logs from the shared file system\n"


def test_inspect_says_the_workers_read_the_shared_files(cli, cluster, here):
    address, _, _ = cluster
    code, _, err = cli("inspect", *LOGS, "--executor", "dask", "--scheduler", address)
    assert code == 0 and err == SHARED
    code, _, err = cli("inspect", *LOGS, "-q", "--executor", "dask", "--scheduler", address)
    assert code == 0 and err == ""


def _sent_note(first: str, more: int, paths: list[str]) -> str:
    mib = sum(os.path.getsize(p) for p in paths) / (1 << 20)
    tail = f" (+{more} more)" if more else ""
    return f"dask: the workers cannot see {first}{tail}: the logs were sent to them ({mib:.2f} MiB)\n"


def test_logs_the_workers_cannot_see_are_sent(cli, cluster, here, blind):
    """Workers blind to the client's files (no shared file system): the logs go as bytes,
    every command gives what the local executor gives, and says so in one line."""
    address, elsewhere, _ = cluster
    blind(str(here))
    dask = ("--executor", "dask", "--scheduler", address)
    note = _sent_note(LOGS[0], 2, LOGS)
    (c1, out1, _), (c2, out2, err2) = _both(cli, address, "inspect", *LOGS, "--json")
    assert (c1, c2) == (0, 0) and json.loads(out2) == json.loads(out1) and err2 == note
    local = cli("learn", *LOGS, "-o", "local.rmodel", "--json", "-q")
    code, out, err = cli("learn", *LOGS, "-o", "remote.rmodel", "--json", *dask)
    assert local[0] == code == 0 and err.startswith(note), err
    j1, j2 = json.loads(local[1]), json.loads(out)
    assert (j1.pop("output"), j2.pop("output")) == ("local.rmodel", "remote.rmodel") and j2 == j1
    from revtool.reversibility import ReversibilityModel

    m1, m2 = ReversibilityModel.load(here / "local.rmodel"), ReversibilityModel.load(here / "remote.rmodel")
    assert [(s.path, s.sha256) for s in m2.sources] == [(s.path, s.sha256) for s in m1.sources]
    args = ("evaluate", LOGS[0], "--train", LOGS[1], "--methods", "reversibility", "-j", "1", "--json")
    (c1, out1, _), (c2, out2, err2) = _both(cli, address, *args, "-q")
    assert (c1, c2) == (0, 0) and json.loads(out2) == json.loads(out1)
    _, _, err2 = cli(*args, *dask)
    assert _sent_note(LOGS[0], 0, LOGS[:1]) in err2 and _sent_note(LOGS[1], 0, LOGS[1:2]) in err2
    assert not any(elsewhere.rglob("*.mcap"))  # the sent copies are gone from the workers' scratch folders


def test_some_logs_shared_some_sent(cli, cluster, here, blind):
    address, _, _ = cluster
    blind("l1.mcap")
    (c1, out1, _), (c2, out2, err2) = _both(cli, address, "inspect", *LOGS, "--json")
    assert (c1, c2) == (0, 0) and json.loads(out2) == json.loads(out1)
    mib = os.path.getsize(LOGS[1]) / (1 << 20)
    assert err2 == (f"dask: the workers read 2 log(s) from the shared file system; they cannot see {LOGS[1]}: "
                    f"those were sent to them ({mib:.2f} MiB)\n")


def test_identify_pairs_and_read_steps_send_unseen_logs(cli, cluster, here, blind):
    from revtool.logs import read_steps

    address, _, _ = cluster
    local = read_steps([Path(p) for p in LOGS])
    blind(str(here))
    notes: list[str] = []
    from revtool.core.parallel import notes_to

    with notes_to(notes.append):
        remote = read_steps([Path(p) for p in LOGS], executor="dask", scheduler=address)
    assert notes == [_sent_note(LOGS[0], 2, LOGS).rstrip("\n")]
    assert [(s.path, s.sha256) for s in remote.sources] == [(s.path, s.sha256) for s in local.sources]
    np.testing.assert_array_equal(remote.state_before, local.state_before)
    c1, out1, _ = cli("identify-pairs", *LOGS, "-o", "p1", "--json", "-q")
    c2, out2, err2 = cli("identify-pairs", *LOGS, "-o", "p2", "--json", "--executor", "dask", "--scheduler", address)
    assert c1 == c2 == 0 and err2.startswith(_sent_note(LOGS[0], 2, LOGS)), err2
    assert json.loads(out2.replace("p2", "p1")) == json.loads(out1)
    for name in ("pairs.csv", "reverse_pairs.json"):
        assert (here / "p2" / name).read_bytes() == (here / "p1" / name).read_bytes()


def test_a_bag_directory_is_sent_whole(cli, cluster, here, blind):
    """A ROS 2 bag is a folder (metadata.yaml and its storage files): all of it is sent."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    address, _, _ = cluster
    store = get_typestore(Stores.ROS2_HUMBLE)
    text = store.types["std_msgs/msg/String"]
    with Writer(here / "local" / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as bag:
        conn = bag.add_connection("/chatter", text.__msgtype__, typestore=store)
        for k in range(3):
            bag.write(conn, 1000 * k, store.serialize_cdr(text(data=f"hello {k}"), text.__msgtype__))
    blind(str(here))
    (c1, out1, _), (c2, out2, err2) = _both(cli, address, "inspect", "local/bag", "--json")
    assert c1 == c2 == 0 and json.loads(out2) == json.loads(out1)
    assert json.loads(out2)["logs"][0]["format"] == "rosbag2-mcap" and json.loads(out2)["logs"][0]["path"] == "local/bag"
    assert err2.startswith("dask: the workers cannot see local/bag: the logs were sent to them"), err2


def test_identify_pairs_relative_paths_same_as_local(cli, cluster, here):
    address, _, _ = cluster
    c1, out1, _ = cli("identify-pairs", *LOGS, "-o", "p1", "--json", "-q")
    c2, out2, err2 = cli("identify-pairs", *LOGS, "-o", "p2", "--json", "--executor", "dask", "--scheduler", address)
    assert c1 == c2 == 0 and err2.startswith(SHARED), err2
    assert json.loads(out2.replace("p2", "p1")) == json.loads(out1)


def test_collect_writes_relative_outputs_here(cli, cluster, here):
    """collect sends the scenario and the model, never a path: the logs land in -o as typed here."""
    address, elsewhere, _ = cluster
    args = ("collect", "--scenario", "khepera-triangle-v1", "--steps", "20", "--runs", "3", "--json", "-q")
    c1, _, _ = cli(*args, "-o", "local/c1")
    c2, out2, err2 = cli(*args, "-o", "local/c2", "--executor", "dask", "--scheduler", address)
    assert c1 == c2 == 0, err2
    names = sorted(p.name for p in (here / "local" / "c1").glob("*.mcap"))
    assert len(names) == 3 and names == sorted(p.name for p in (here / "local" / "c2").glob("*.mcap"))
    for name in names:
        assert (here / "local" / "c2" / name).read_bytes() == (here / "local" / "c1" / name).read_bytes()
    assert json.loads(out2)["files"] == [f"local/c2/{n}" for n in names]
    assert not (elsewhere / "local").exists()


def test_a_worker_that_joins_late_is_sent_the_log(cli, here, monkeypatch):
    """A worker that was not there when the client asked, and lacks a file: it is sent then.
    The worker runs in this process: the question finds every file seen, the read does not."""
    import revtool.core.parallel as par

    seen = par._worker_sees
    monkeypatch.setattr(par, "_probe", lambda files: [True for _ in files])
    monkeypatch.setattr(par, "_worker_sees", lambda p, stamp: "l1.mcap" not in str(p) and seen(p, stamp))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  worker_dashboard_address="127.0.0.1:0") as lc:  # in-process
        local = cli("inspect", *LOGS, "--json")
        code, out, err = cli("inspect", *LOGS, "--json", "--executor", "dask", "--scheduler", lc.scheduler_address)
        assert code == 0 and json.loads(out) == json.loads(local[1])
        mib = os.path.getsize(LOGS[1]) / (1 << 20)
        assert err == SHARED + f"dask: some workers (started since) cannot see {LOGS[1]}: it was sent to them ({mib:.2f} MiB)\n"


def _sim_logs(folder: Path, n: int) -> list[str]:
    import sim_logger

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for seed in range(n):
        p = folder / f"k{seed:03d}.mcap"
        if not p.exists():
            sim_logger.run("khepera-triangle-v1", "pairs", 20, seed, p)
        out.append(os.path.relpath(p))
    return out


def _same_model_bytes(cli, address, logs, tag=""):
    c1, _, e1 = cli("learn", *logs, "-o", f"m_local{tag}.rmodel", "-q")
    c2, _, e2 = cli("learn", *logs, "-o", f"m_dask{tag}.rmodel", "-q", "--executor", "dask", "--scheduler", address)
    assert c1 == c2 == 0, e1 + e2
    assert Path(f"m_dask{tag}.rmodel").read_bytes() == Path(f"m_local{tag}.rmodel").read_bytes()


def test_learn_many_small_logs_same_model_bytes(cli, cluster, here):
    """Many small logs go several to a task on the two workers: the same model file, byte for byte."""
    _same_model_bytes(cli, cluster[0], _sim_logs(here / "local" / "sim", 40))


def test_learn_memory_mapped_on_dask_same_model_bytes(cli, cluster, here, blind):
    """--memory-map with --executor dask (the workers' tables in batches, the states to the client's
    scratch folder beside the model), shared and sent: the local in-memory model's bytes, no scratch left."""
    logs = _sim_logs(here / "local" / "sim", 12)
    assert cli("learn", *logs, "-o", "mm_local.rmodel", "-q")[0] == 0
    for tag in ("", "_sent"):
        if tag:
            blind(str(here))
        code, _, err = cli("learn", *logs, "-o", f"mm_dask{tag}.rmodel", "-q", "--memory-map", "--executor", "dask",
                           "--scheduler", cluster[0])  # fmt: skip
        assert code == 0, err
        assert Path(f"mm_dask{tag}.rmodel").read_bytes() == Path("mm_local.rmodel").read_bytes()
    assert not [p for p in Path(".").iterdir() if p.name.startswith(".revtool-scratch")]


@pytest.mark.slow
def test_learn_200_small_logs_same_model_bytes(cli, cluster, here, blind):
    """Issue 31 item 3: 200 small logs on two workers, shared and sent: the local model's bytes."""
    logs = _sim_logs(here / "local" / "sim", 200)
    _same_model_bytes(cli, cluster[0], logs)
    blind(str(here))
    _same_model_bytes(cli, cluster[0], logs, "_sent")


def test_a_sent_log_is_written_inside_its_folder_only(tmp_path, monkeypatch):
    """A log given as '..' goes by its real name (the path is normalised), and a name or a bag
    member that would leave the worker's fresh folder is refused, nothing written outside it."""
    from revtool.core.parallel import _dask_paths, _pack, _Packed, _unpack

    bag = tmp_path / "bag"
    (bag / "sub").mkdir(parents=True)
    (bag / "metadata.yaml").write_text("m")
    monkeypatch.chdir(bag / "sub")
    item = _dask_paths([".."])[0]
    assert item.path == bag and item.given == ".."
    folder = tmp_path / "w" / "sent"
    folder.mkdir(parents=True)
    assert _unpack(_pack(item.path, item.given), folder) == folder / "bag" and (folder / "bag" / "metadata.yaml").exists()
    for bad in (_Packed("..", (("metadata.yaml", b"x"),)), _Packed("", (("", b"x"),)), _Packed("a/b", (("", b"x"),)),
                _Packed("bag2", (("../../escaped", b"x"),))):  # fmt: skip
        with pytest.raises(ValueError):
            _unpack(bad, folder)
    assert sorted(p.name for p in (tmp_path / "w").iterdir()) == ["sent"] and not (tmp_path / "escaped").exists()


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
