"""Reliability of what revtool writes (issue 12, items 1-8, 11, 12, 20, 22, 24).

Categories: output paths (the working directory, inputs, their ancestors; hypothesis over
relative paths), ``--force`` onto foreign folders, concurrent runs, all-or-nothing output
sets, signals (real ``revtool`` subprocesses: SIGTERM/SIGINT, workers, temporaries,
``/dev/shm``), unwritable places, and CLI misuse of the entry point. The damaged-input
categories are in tests/test_hostile_inputs.py.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from logfactory import write_log

from revtool.core.errors import RevtoolError
from revtool.core.outputs import MARK, Outputs, guard, read_mark
from revtool.files import modelfile
from revtool.reversibility.synthetic import KHEPERA_ACTIONS, REVERSE, khepera_like

K = "khepera-triangle-v1"
REVTOOL = str(Path(sys.executable).with_name("revtool"))


def one_error(code: int, err: str, expect: int = 1) -> str:
    assert code == expect, err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def snapshot(root: Path) -> dict[str, str]:
    """Every entry under ``root`` (dotfiles included): relative path -> content digest or 'dir'."""
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = "dir" if p.is_dir() and not p.is_symlink() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _klog(path: Path, n: int = 300, seed: int = 0) -> Path:
    tab = khepera_like(n, seed=seed)
    return write_log(path, (tab.state_before, tab.state_after), list(tab.action_names()), collisions=tab.collision,
                     action_set=KHEPERA_ACTIONS, reverse=REVERSE, episodes=tab.episode, scale=1000.0)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """A small log and a model learned from it (both read-only material for the cases)."""
    from conftest import run_cli

    d = tmp_path_factory.mktemp("inputs")
    log = _klog(d / "k.mcap")
    code, _, err = run_cli("learn", str(log), "-o", str(d / "m.rmodel"), "-q")
    assert code == 0, err
    return {"log": log, "model": d / "m.rmodel"}


@pytest.fixture
def workdir(tmp_path, inputs, monkeypatch) -> Path:
    """cwd = x/y holding k.mcap, m.rmodel, sub/k2.mcap, a folder input bag/ and a foreign file."""
    y = tmp_path / "x" / "y"
    (y / "sub").mkdir(parents=True)
    (y / "bag").mkdir()
    (y / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    for src, dst in ((inputs["log"], y / "k.mcap"), (inputs["model"], y / "m.rmodel"), (inputs["log"], y / "sub" / "k2.mcap")):
        dst.write_bytes(src.read_bytes())
    (tmp_path / "x" / "notes.txt").write_text("mine")
    monkeypatch.chdir(y)
    return tmp_path


# -- 1/3. never the working directory, an input, or their ancestors -----------------------

# Every command that writes: its arguments around the output {o} and a usual output name.
WRITERS = {
    "learn": (["learn", "{log}", "-o", "{o}"], "m.rmodel"),
    "identify-pairs": (["identify-pairs", "{log}", "-o", "{o}"], "pairs"),
    "export": (["export", "{model}", "-o", "{o}"], "m.json"),
    "evaluate --predictions": (["evaluate", "{log}", "--predictions", "{o}"], "p.csv"),
    "cycles": (["cycles", "--max-depth", "2", "-o", "{o}"], "t.rvt"),
    "coverage": (["coverage", "-g", "no-safety", "--runs", "1", "-o", "{o}"], "cov"),
    "demo": (["demo", "-o", "{o}"], "report"),
    "collect": (["collect", "--scenario", K, "--steps", "5", "-o", "{o}"], "k.mcap"),
}
CWD_CASES = [name for name in WRITERS if name != "collect"]  # collect -o . writes run files into '.': fine


def _args(case: str, out: str, log: Path | str = "k.mcap", model: Path | str = "m.rmodel") -> list[str]:
    return [a.format(o=out, log=log, model=model) for a in WRITERS[case][0]]


@pytest.mark.slow
@pytest.mark.parametrize("out", [".", "", ".."], ids=["dot", "empty", "dotdot"])
@pytest.mark.parametrize("case", CWD_CASES, ids=CWD_CASES)
def test_the_working_directory_is_never_an_output(cli, workdir, case, out):
    before = snapshot(workdir)
    err = one_error(*cli(*_args(case, out), "--force", "-q")[::2])
    assert "working directory" in err
    assert snapshot(workdir) == before


INPUT_CASES = {
    "learn onto its log": ["learn", "k.mcap", "-o", "k.mcap"],
    "learn onto the folder of its log": ["learn", "sub/k2.mcap", "-o", "sub"],
    "learn into a bag folder": ["learn", "bag", "-o", "bag/m.rmodel"],
    "identify-pairs onto its log": ["identify-pairs", "k.mcap", "-o", "k.mcap"],
    "identify-pairs onto the folder of its log": ["identify-pairs", "sub/k2.mcap", "-o", "sub"],
    "export onto its model": ["export", "m.rmodel", "-o", "m.rmodel"],
    "evaluate --predictions onto its log": ["evaluate", "k.mcap", "--predictions", "k.mcap"],
    "evaluate --predictions onto its model": ["evaluate", "k.mcap", "--model", "m.rmodel", "--predictions", "m.rmodel"],
    "evaluate --plots onto a log's folder": ["evaluate", "sub/k2.mcap", "--plots", "sub/k2.mcap"],
    "cycles onto its log": ["cycles", "--log", "k.mcap", "-o", "k.mcap"],
    "coverage onto its model": ["coverage", "-g", "model-free", "--model", "m.rmodel", "--runs", "1", "-o", "m.rmodel"],
    "collect into its model": ["collect", "--scenario", K, "--pattern", "model-pairs", "--model", "m.rmodel",
                               "--steps", "5", "-o", "m.rmodel"],
}


@pytest.mark.parametrize("case", list(INPUT_CASES), ids=list(INPUT_CASES))
def test_an_input_is_never_an_output(cli, workdir, case):
    before = snapshot(workdir)
    code, _, err = cli(*INPUT_CASES[case], "--force", "-q")
    one_error(code, err)
    assert "input" in err or "not a directory" in err or "in the way" in err, err
    assert snapshot(workdir) == before


def test_guard_names_the_path_and_the_reason(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bag").mkdir()
    (tmp_path / "k.mcap").write_bytes(b"x")
    for path, reason in ((".", "working directory"), ("..", "ancestor of the working directory"),
                         ("/", "ancestor of the working directory"), ("k.mcap", "is an input"),
                         ("bag/out.rmodel", "inside the input folder"), (str(tmp_path), "working directory")):
        with pytest.raises(RevtoolError, match=reason):
            guard(path, inputs=["k.mcap", "bag"])
    (tmp_path / "link.mcap").symlink_to(tmp_path / "k.mcap")
    with pytest.raises(RevtoolError, match="is an input"):
        guard("link.mcap", inputs=["k.mcap"])
    guard("new/out.rmodel", inputs=["k.mcap", "bag", "no-such-scenario-id"])


COMPONENTS = [".", "..", "", "k.mcap", "bag", "f", "m", "o.txt", "new", "notes.txt", "r.txt", "b", "a", "meta.yaml"]


def _tree(root: Path) -> Path:
    """cwd four levels below ``root``, so four '..' cannot leave it."""
    root = root / "p" / "q"
    cwd = root / "a" / "b"
    (cwd / "f").mkdir(parents=True)
    (cwd / "f" / "notes.txt").write_text("foreign")
    (cwd / "k.mcap").write_text("input log")
    (cwd / "o.txt").write_text("someone's file")
    (root / "a" / "bag").mkdir()
    (root / "a" / "bag" / "meta.yaml").write_text("bag")
    m = cwd / "m"
    m.mkdir()
    (m / "r.txt").write_text("old result")
    (m / MARK).write_text(json.dumps({"format": "revtool-output", "command": "test", "files": ["r.txt", MARK]}))
    return cwd


@pytest.mark.slow
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(parts=st.lists(st.sampled_from(COMPONENTS), min_size=1, max_size=4), kind=st.sampled_from(["file", "folder"]),
       force=st.booleans())
def test_any_output_path_changes_nothing_but_itself(parts, kind, force):
    """Property: writing an output never changes a file outside it; it never is the working
    directory or an input (or holds them); a refusal changes nothing at all."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp).resolve()
        cwd = _tree(root)
        path = "/".join(parts).lstrip("/")  # always relative: the sandbox is four levels deep
        before = snapshot(root)
        with contextlib.chdir(cwd):
            try:
                decl = {"files": [path]} if kind == "file" else {"folders": [path]}
                with Outputs("test", **decl, inputs=["k.mcap", "../bag"], force=force) as outs:
                    staged = outs.file(path) if kind == "file" else outs.folder(path) / "new.txt"
                    staged.write_text("new")
                committed = True
            except RevtoolError:
                committed = False
        after = snapshot(root)
        if not committed:
            assert after == before
            return
        target = Path(os.path.realpath(cwd / path))
        assert target != cwd and not cwd.is_relative_to(target)
        assert target != cwd / "k.mcap" and not (cwd / "k.mcap").is_relative_to(target)
        assert not target.is_relative_to(cwd.parent / "bag")
        rel = target.relative_to(root).as_posix()
        for entry, digest in before.items():
            inside = entry == rel or entry.startswith(rel + "/")
            if not inside:
                assert after.get(entry) == digest, entry  # nothing outside the output changed
            elif digest != after.get(entry):
                # only a file it was told to replace, or revtool's own marked folder
                assert force and ((kind == "file" and entry == rel) or (kind == "folder" and rel == "p/q/a/b/m")), entry
        assert not [e for e in after if ".revtool-" in e and not e.endswith(MARK)]  # no staging or claim left


# -- 2. --force replaces only revtool's own folder ------------------------------------------

def test_force_refuses_foreign_folders_names_the_file_and_keeps_it(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "thesis.tex").write_text("months of work")
    with pytest.raises(RevtoolError, match=r"thesis\.tex"):
        Outputs("identify-pairs", folders=[out], force=True)
    # a marked folder: replaced as a whole when it holds only what its mark lists
    (out / "thesis.tex").unlink()
    with Outputs("identify-pairs", folders=[out]) as outs:
        (outs.folder(out) / "a.txt").write_text("1")
    assert read_mark(out)["files"] == ["a.txt", MARK]
    with Outputs("identify-pairs", folders=[out], force=True) as outs:
        (outs.folder(out) / "b.txt").write_text("2")
    assert sorted(p.name for p in out.iterdir()) == [MARK, "b.txt"]
    # a file added later is foreign; another command's folder is not ours to replace
    (out / "notes.md").write_text("mine")
    with pytest.raises(RevtoolError, match=r"notes\.md"):
        Outputs("identify-pairs", folders=[out], force=True)
    (out / "notes.md").unlink()
    with pytest.raises(RevtoolError, match="revtool identify-pairs"):
        Outputs("coverage", folders=[out], force=True)


def test_demo_force_onto_a_foreign_folder_is_refused(cli, tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "data.csv").write_text("mine")
    err = one_error(*cli("demo", "-o", str(tmp_path / "d"), "--force", "-q")[::2])
    assert "data.csv" in err and (tmp_path / "d" / "data.csv").read_text() == "mine"


def test_coverage_force_onto_a_foreign_folder_is_refused(cli, tmp_path):
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "keep.txt").write_text("mine")
    err = one_error(*cli("coverage", "-g", "no-safety", "--runs", "1", "-o", str(tmp_path / "c"), "--force", "-q")[::2])
    assert "keep.txt" in err and (tmp_path / "c" / "keep.txt").read_text() == "mine"


# -- 4. concurrent runs ------------------------------------------------------------------------

def _spawn(*args: str, cwd: Path, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    return subprocess.Popen([REVTOOL, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, **kw)


@pytest.mark.slow
def test_two_collects_onto_one_file_one_wins_intact(tmp_path):
    procs = [_spawn("collect", "--scenario", K, "--steps", "100", "--seed", str(seed), "-o", "same.mcap", "--json", "-q",
                    cwd=tmp_path) for seed in (1, 2)]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    winners = [json.loads(out) for code, out, _ in results if code == 0]
    losers = [err for code, _, err in results if code != 0]
    assert len(winners) == 1 and len(losers) == 1, results
    one_error(1, losers[0])
    assert "another revtool process" in losers[0] or "already exists" in losers[0]
    digest = hashlib.sha256((tmp_path / "same.mcap").read_bytes()).hexdigest()
    assert digest == winners[0]["per_run"][0]["sha256"]  # the winner's bytes, complete
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same.mcap"]  # no temporary, no claim left


@pytest.mark.slow
def test_collect_force_while_another_process_holds_the_claim_is_refused(tmp_path):
    """--force may replace a finished file, never one another process is writing now (deterministic:
    the claim is held here; two racing processes may also run one after the other, both rightly exiting 0)."""
    from revtool.core.outputs import _Claim

    target = tmp_path / "same.mcap"
    target.write_bytes(b"the other process' bytes")
    claim = _Claim(target)
    try:
        p = _spawn("collect", "--scenario", K, "--steps", "20", "-o", "same.mcap", "--force", "-q", cwd=tmp_path)
        code, _, err = p.wait(timeout=300), *p.communicate()
        assert "another revtool process" in one_error(code, err)
        assert target.read_bytes() == b"the other process' bytes"
        assert sorted(x.name for x in tmp_path.iterdir()) == [claim.lock.name, "same.mcap"]
    finally:
        claim.release()
    p = _spawn("collect", "--scenario", K, "--steps", "20", "-o", "same.mcap", "--force", "-q", cwd=tmp_path)
    assert p.wait(timeout=300) == 0, p.communicate()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["same.mcap"]


def test_the_simulator_never_touches_another_process_temporary(tmp_path):
    from revtool.core.publish import publish
    from sim_logger import run

    (tmp_path / "k.mcap.part").write_text("another process's run")
    run(K, "pairs", 5, 1, tmp_path / "k.mcap")
    assert (tmp_path / "k.mcap.part").read_text() == "another process's run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.mcap", "k.mcap.part"]
    # the final name is claimed with a link: a file that appeared meanwhile is never replaced
    (tmp_path / "mine.part").write_text("new")
    with pytest.raises(FileExistsError):
        publish(tmp_path / "mine.part", tmp_path / "k.mcap.part")
    assert (tmp_path / "k.mcap.part").read_text() == "another process's run"


def test_a_claimed_output_stops_a_second_writer_at_once(tmp_path):
    out = tmp_path / "m.rmodel"
    with Outputs("learn", files=[out]) as first:
        with pytest.raises(RevtoolError, match="another revtool process"):
            Outputs("learn", files=[out], force=True).__enter__()
        first.file(out).write_text("first")
    assert out.read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.rmodel"]


# -- 5. all together or not at all ------------------------------------------------------------

def test_a_failure_while_writing_leaves_no_output_at_all(tmp_path):
    a, b = tmp_path / "p.csv", tmp_path / "plots" / "rates.png"
    with pytest.raises(RuntimeError), Outputs("evaluate", files=[a, b]) as outs:
        outs.file(a).write_text("predictions")
        raise RuntimeError("the plot failed")
    assert list(tmp_path.iterdir()) == []  # no p.csv, no plots/ folder, no temporaries


def test_a_failure_while_committing_puts_back_what_was_moved(tmp_path):
    a, b = tmp_path / "p.csv", tmp_path / "q.rq"
    with pytest.raises(RevtoolError, match="appeared while"), Outputs("evaluate", files=[a, b]) as outs:
        outs.file(a).write_text("predictions")
        outs.file(b).write_text("table")
        b.write_text("written by someone else meanwhile")
    assert not a.exists() and b.read_text() == "written by someone else meanwhile"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.rq"]


def _tiny_demo(monkeypatch, fail: bool) -> None:
    import revtool.cli.demo as demo_cli
    from revtool.app.demo import Stage, collect_stage, learn_stage

    k, missing, model = Path("logs/k.mcap"), Path("logs/missing.mcap"), Path("models/k.rmodel")
    stages = [Stage("collect-khepera", "collect", ("collect", "--scenario", K, "--steps", "5", "-o", str(k)),
                    lambda: collect_stage(k, scenario=K, pattern="pairs", steps=5, seed=0))]
    if fail:
        stages.append(Stage("learn", "learn", ("learn", str(missing), "-o", str(model)),
                            lambda: learn_stage([missing], model)))
    monkeypatch.setattr(demo_cli, "plan", lambda out, sizes, workers=2: stages)


def test_a_failed_demo_leaves_no_folder(cli, tmp_path, monkeypatch):
    _tiny_demo(monkeypatch, fail=True)
    one_error(*cli("demo", "-o", str(tmp_path / "d"), "-q")[::2])
    assert list(tmp_path.iterdir()) == []
    _tiny_demo(monkeypatch, fail=False)
    code, _, err = cli("demo", "-o", str(tmp_path / "d"), "-q")
    assert code == 0, err
    assert (tmp_path / "d" / "report.html").is_file() and (tmp_path / "d" / "logs" / "k.mcap").is_file()
    assert read_mark(tmp_path / "d")["command"] == "demo"
    assert cli("demo", "-o", str(tmp_path / "d"), "-q", "--force")[0] == 0  # its own earlier report
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


# -- the summaries name the final outputs, not the staging folder (item 24: coverage's
# summary.json is checked in tests/test_coverage_cli.py) ------------------------------------

def test_export_json_names_the_final_file(cli, inputs, tmp_path):
    out = tmp_path / "m.json"
    code, stdout, err = cli("export", str(inputs["model"]), "-o", str(out), "--json")
    assert code == 0, err
    assert json.loads(stdout)["output"] == str(out)
    assert modelfile.sha256_file(out)


# -- 6/7. signals: every command stops the same way ------------------------------------------

def _session(sid: int) -> list[int]:
    """Processes of session ``sid`` (a child started with start_new_session=True and its descendants)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            if int(stat[stat.rindex(")") + 2:].split()[3]) == sid:
                out.append(int(d))
    return out


def _signal_set(status: str, field: str) -> int:
    """The bit set ``field`` (``SigCgt``, ``SigBlk``, ...) of a /proc/PID/status text."""
    return int(next(line.split()[1] for line in status.splitlines() if line.startswith(f"{field}:")), 16)


def _catches_sigterm(pid: int) -> bool:
    """revtool's own handler is installed (the interpreter itself never catches SIGTERM)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return bool(_signal_set(status, "SigCgt") & (1 << (signal.SIGTERM - 1)))


def _wait(cond, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "timed out waiting for the command to get going"
        time.sleep(0.02)


def _stop(proc: subprocess.Popen, sig: int = signal.SIGTERM, group: bool = False) -> tuple[int, str]:
    if group:  # Ctrl-C in a terminal reaches the whole process group, workers included
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


def _assert_clean_stop(proc: subprocess.Popen, code: int, err: str, folder: Path) -> None:
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "error: interrupted" and "Traceback" not in err, err
    end = time.monotonic() + 30
    while _session(proc.pid) and time.monotonic() < end:  # loky's resource tracker exits on its own
        time.sleep(0.1)
    assert _session(proc.pid) == [], "a child process outlived the command"
    # joblib names its /dev/shm entries after the creating process: joblib_memmapping_folder_PID_..., sem.loky-PID-...
    mine = re.compile(rf"(?:^|[_.-]){proc.pid}(?:[_-]|$)")
    end = time.monotonic() + 10  # the tracker unlinks what it tracks as it exits: give it that moment
    while (left := [n for n in os.listdir("/dev/shm") if mine.search(n)]) and time.monotonic() < end:
        time.sleep(0.1)
    assert not left, f"joblib left shared memory behind: {left}"
    assert not [p for p in folder.rglob("*") if ".revtool-" in p.name or p.name.endswith(".part")], "temporaries left"


@pytest.mark.slow
def test_sigint_while_the_cli_imports_prints_no_traceback(tmp_path, inputs):
    """Items 6/7: from the moment revtool's handler is in (the interpreter's own start-up comes
    first), Ctrl-C or SIGTERM during the imports or the work gives the one error line."""
    for delay, sig in ((0.0, signal.SIGINT), (0.15, signal.SIGTERM), (0.4, signal.SIGINT)):
        proc = _spawn("learn", str(inputs["log"]), "-o", "m.rmodel", "-q", cwd=tmp_path, start_new_session=True)
        _wait(lambda p=proc: _catches_sigterm(p.pid), proc)
        time.sleep(delay)
        code, err = _stop(proc, sig)
        if code == 0:  # it got through the imports and the work: a complete model, nothing else
            assert sorted(p.name for p in tmp_path.iterdir()) == ["m.rmodel"]
            (tmp_path / "m.rmodel").unlink()
            continue
        _assert_clean_stop(proc, code, err, tmp_path)
        assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("case", ["cycles SIGTERM", "collect SIGTERM", "collect Ctrl-C"])
def test_a_signal_stops_the_workers_and_removes_temporaries(tmp_path, case):
    """Item 6: `cycles --workers 2` and `collect --workers 2` (SIGTERM, or SIGINT to the whole
    process group, as Ctrl-C in a terminal sends it) stopped while their joblib workers run:
    error: interrupted, exit 130, no child alive, nothing left in the folder or /dev/shm."""
    args = (["cycles", "--workers", "2", "-o", "out/t.rvt", "-q"] if case.startswith("cycles") else
            ["collect", "--scenario", K, "--steps", "4000", "--runs", "2", "--workers", "2", "-o", "out", "-q"])
    proc = _spawn(*args, cwd=tmp_path, start_new_session=True)
    _wait(lambda: len(_session(proc.pid)) >= 3, proc)  # revtool, loky's resource tracker, a worker
    code, err = _stop(proc, signal.SIGTERM) if case.endswith("SIGTERM") else _stop(proc, signal.SIGINT, group=True)
    _assert_clean_stop(proc, code, err, tmp_path)
    assert not (tmp_path / "out").exists()  # the folder it created for the outputs is gone too


@pytest.mark.slow
def test_ctrl_c_while_the_workers_start_prints_only_the_error_line(tmp_path):
    """Item 6: Ctrl-C to the whole group the moment loky has started the workers, while their
    interpreters may still be starting (without the blocked SIGINT, a worker could print its
    "Fatal Python error" and traceback): each round, error: interrupted and nothing else."""
    for k, delay in enumerate((0.0, 0.005, 0.01, 0.02)):
        folder = tmp_path / str(k)
        folder.mkdir()
        proc = _spawn("collect", "--scenario", K, "--steps", "4000", "--runs", "2", "--workers", "2", "-o", "out", "-q",
                      cwd=folder, start_new_session=True)
        _wait(lambda p=proc, n=3 + k % 2: len(_session(p.pid)) >= n, proc)  # the tracker, then one or two workers
        time.sleep(delay)
        code, err = _stop(proc, signal.SIGINT, group=True)
        assert "Fatal Python error" not in err, err
        _assert_clean_stop(proc, code, err, folder)


def _signal_mask(name: str) -> tuple[str, int, int]:
    """In a pool worker: its pid and its blocked-signal mask (/proc SigBlk)."""
    return name, os.getpid(), _signal_set(Path("/proc/self/status").read_text(), "SigBlk")


@pytest.mark.slow
def test_pool_workers_start_with_sigint_blocked():
    """Item 6: Ctrl-C reaches the whole process group; a worker still starting its interpreter
    when it arrives printed "Fatal Python error: init_sys_streams" and a traceback (CI, stop 23).
    Every revtool pool starts its workers with SIGINT blocked, so only the command handles it."""
    from revtool.core.interrupts import stop_workers
    from revtool.core.parallel import parallel_map

    stop_workers()  # workers an earlier test started in this process are not this pool's
    try:
        rows = parallel_map(_signal_mask, ["a", "b", "c", "d"], workers=2)
    finally:
        stop_workers()
    assert [r[0] for r in rows] == ["a", "b", "c", "d"] and all(pid != os.getpid() for _, pid, _ in rows)
    assert all(mask & 1 << (signal.SIGINT - 1) for _, _, mask in rows), rows
    assert not any(mask & 1 << (signal.SIGTERM - 1) for _, _, mask in rows), rows
    assert not signal.pthread_sigmask(signal.SIG_BLOCK, set()) & {signal.SIGINT}  # the command's own mask is as it was


@pytest.mark.slow
def test_sigterm_during_evaluate_leaves_all_outputs_or_none(tmp_path, inputs):
    """Items 5/6: stopped at any moment once it writes, evaluate leaves its whole output set or nothing."""
    outs = ["p.csv", "plots/success_rate.png", "plots/confusion.png", "plots/roc_pr.png"]
    interrupted = 0
    for delay in (0.0, 0.3):
        proc = _spawn("evaluate", str(inputs["log"]), "--predictions", "p.csv", "--plots", "plots", "-q",
                      cwd=tmp_path, start_new_session=True)
        _wait(lambda: any(tmp_path.glob(".revtool-*.tmp/*")), proc)  # writing has begun
        time.sleep(delay)
        code, err = _stop(proc)
        present = [o for o in outs if (tmp_path / o).exists()]
        if code == 0:
            assert present == outs
        else:
            interrupted += 1
            _assert_clean_stop(proc, code, err, tmp_path)
            assert present == [] and not (tmp_path / "plots").exists()
        for o in present:
            (tmp_path / o).unlink()
        with contextlib.suppress(FileNotFoundError):
            (tmp_path / "plots").rmdir()
    assert interrupted >= 1


@pytest.mark.slow
def test_sigterm_during_the_demo_leaves_no_folder(tmp_path):
    proc = _spawn("demo", "-o", "report", "-q", cwd=tmp_path, start_new_session=True)
    _wait(lambda: any(tmp_path.glob(".revtool-*.tmp/report/logs")), proc)  # the first stage runs
    code, err = _stop(proc)
    _assert_clean_stop(proc, code, err, tmp_path)
    assert list(tmp_path.iterdir()) == []


# -- 8. an unwritable place is one error line ------------------------------------------------

@pytest.mark.parametrize("where", ["procfs", "procfs, new folder", "read-only folder"])
@pytest.mark.parametrize("case", list(WRITERS), ids=list(WRITERS))
def test_an_unwritable_output_folder_is_one_error_line(cli, inputs, tmp_path, case, where):
    if where.startswith("procfs"):
        d = "/proc/self" if where == "procfs" else "/proc/self/revtool-out"
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into a 0o500 folder anyway; the procfs case covers root")
        (tmp_path / "ro").mkdir(mode=0o500)
        d = str(tmp_path / "ro" / "sub")
    err = one_error(*cli(*_args(case, f"{d}/{WRITERS[case][1]}", inputs["log"], inputs["model"]), "-q")[::2])
    assert ("/proc/self" if where.startswith("procfs") else str(tmp_path / "ro")) in err and "internal error" not in err


# -- 11/12/20. the command line itself ----------------------------------------------------------

def test_debug_is_accepted_after_the_subcommand(cli, tmp_path):
    code, _, err = cli("learn", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "m.rmodel"))
    assert "missing.mcap" in one_error(code, err)
    with pytest.raises(RevtoolError, match=r"missing\.mcap"):  # --debug anywhere: the traceback, not NoSuchOption
        cli("learn", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "m.rmodel"), "--debug")
    with pytest.raises(RevtoolError):
        cli("--debug", "learn", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "m.rmodel"))


def test_no_arguments_prints_the_help_with_exit_2(cli):
    code, out, err = cli()
    assert code == 2
    assert "error:" not in err
    assert "Usage" in out + err and "collect" in out + err


def test_a_file_name_with_a_newline_gives_one_line(cli, tmp_path):
    bad = tmp_path / "a\nb.mcap"
    code, _, err = cli("learn", str(bad), "-o", str(tmp_path / "m.rmodel"))
    assert "a\\nb.mcap" in one_error(code, err)
    bad.write_bytes(b"not a log")
    code, _, err = cli("inspect", str(bad))
    one_error(code, err)


def test_a_huge_collect_is_estimated_and_needs_yes(cli, tmp_path):
    code, _, err = cli("collect", "--scenario", K, "--steps", "1000000000", "-o", str(tmp_path / "k.mcap"))
    assert "GB" in one_error(code, err) and not list(tmp_path.iterdir())
    code, _, err = cli("collect", "--scenario", K, "--steps", "8000000", "-o", str(tmp_path / "k.mcap"))
    assert "--yes" in one_error(code, err, expect=2) and not list(tmp_path.iterdir())


def test_the_size_estimate_is_close_to_the_real_size(tmp_path):
    from sim_logger import run
    from sim_logger.run import estimated_bytes

    for scenario, steps in ((K, 60), ("scitos-room-v1", 30)):
        s = run(scenario, "pairs", steps, 1, tmp_path / f"{scenario}.mcap")
        real = Path(s.path).stat().st_size
        assert real <= estimated_bytes(scenario, steps) <= 2 * real + 50_000


# -- 22. dask: workers get contents, not paths ---------------------------------------------------

@pytest.mark.slow
def test_dask_workers_get_file_contents_and_the_worker_count_is_reported(cli, inputs, tmp_path, monkeypatch):
    distributed = pytest.importorskip("dask.distributed")
    from sim_logger.scenario import _builtin_dir

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        here = tmp_path / "client"  # the workers' working directory is not this one
        here.mkdir()
        (here / "room.toml").write_text(_builtin_dir().joinpath(f"{K}.toml").read_text())
        (here / "m.rmodel").write_bytes(inputs["model"].read_bytes())
        monkeypatch.chdir(here)
        code, stdout, err = cli("collect", "--scenario", "room.toml", "--pattern", "model-pairs", "--model", "m.rmodel",
                                "--steps", "12", "--runs", "2", "--executor", "dask", "--scheduler", lc.scheduler_address,
                                "-o", "runs", "-q", "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["workers"] == 2 and summary["runs"] == 2
    names = sorted(Path(f).name for f in summary["files"])
    # the runs and the Foxglove layout collect writes beside them, listed in the mark
    assert sorted(p.name for p in (here / "runs").iterdir()) == sorted([*names, "foxglove-layout.json", MARK])
    assert sorted(read_mark(here / "runs")["files"]) == sorted([*names, "foxglove-layout.json", MARK])
