"""Data loss through ``--force`` (issue 26, items 6, 7, 8 and 16).

6. a character device or FIFO named as an output is written through, never replaced; a
   block device or socket is refused (revtool/core/outputs.py rule 6, revtool/core/publish.py);
7. files written into a folder (``evaluate --plots DIR``, ``collect -o DIR``) never replace a
   foreign file of the same name: the folder's ``.revtool-output.json`` lists revtool's own
   (rule 7);
8. a symbolic link to a folder named as a file output is refused, never replaced;
16. ``/`` and the system folders are never output folders (rule 8).

Device nodes and FIFOs are made in tmp_path (never the real /dev).
"""

from __future__ import annotations

import json
import os
import socket
import stat
import threading
from pathlib import Path

import pytest
from logfactory import write_log

from revtool.core.errors import RevtoolError
from revtool.core.outputs import MARK, Outputs, read_mark
from revtool.reversibility.synthetic import KHEPERA_ACTIONS, REVERSE, khepera_like

K = "khepera-triangle-v1"
MCAP_MAGIC = b"\x89MCAP0\r\n"


def one_error(code: int, err: str, expect: int = 1) -> str:
    assert code == expect, err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """A small Khepera log and a model learned from it."""
    from conftest import run_cli

    d = tmp_path_factory.mktemp("inputs")
    tab = khepera_like(300, seed=0)
    log = write_log(d / "k.mcap", (tab.state_before, tab.state_after), list(tab.action_names()), collisions=tab.collision,
                    action_set=KHEPERA_ACTIONS, reverse=REVERSE, episodes=tab.episode, scale=1000.0)
    code, _, err = run_cli("learn", str(log), "-o", str(d / "m.rmodel"), "-q")
    assert code == 0, err
    return {"log": log, "model": d / "m.rmodel"}


def _node(path: Path, kind: int, major: int, minor: int) -> Path:
    try:
        os.mknod(path, 0o666 | kind, os.makedev(major, minor))
    except PermissionError:
        pytest.skip("making device nodes needs root")
    return path


def null_device(tmp_path: Path, name: str = "null") -> Path:
    """A character device 1:3 (what /dev/null is) in tmp_path; skipped where device files do not work."""
    p = _node(tmp_path / name, stat.S_IFCHR, 1, 3)
    try:
        os.close(os.open(p, os.O_WRONLY))
    except OSError:
        pytest.skip("device files cannot be opened on this filesystem (nodev)")
    return p


def _same_node(p: Path, before: os.stat_result) -> None:
    st = os.lstat(p)
    assert stat.S_IFMT(st.st_mode) == stat.S_IFMT(before.st_mode) and st.st_ino == before.st_ino, p
    if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode):
        assert st.st_rdev == before.st_rdev


def _no_leftovers(folder: Path) -> None:
    assert not [p.name for p in folder.iterdir() if ".revtool-" in p.name and p.name != MARK], sorted(os.listdir(folder))


class Reader(threading.Thread):
    """Reads a FIFO to its end (the other side of ``revtool ... -o FIFO``)."""

    def __init__(self, fifo: Path) -> None:
        super().__init__(daemon=True)
        self.fifo, self.data = fifo, b""
        self.start()

    def run(self) -> None:
        with open(self.fifo, "rb") as fh:
            self.data = fh.read()

    def result(self) -> bytes:
        self.join(timeout=60)
        assert not self.is_alive(), "nothing was written into the FIFO"
        return self.data


# -- 6. character devices and FIFOs are written through, never replaced -----------------------

WRITERS = {
    "learn": ["learn", "{log}", "-o", "{o}"],
    "export": ["export", "{model}", "--format", "json", "-o", "{o}"],
    "evaluate --predictions": ["evaluate", "{log}", "--methods", "trivial", "--predictions", "{o}"],
    "collect": ["collect", "--scenario", K, "--steps", "5", "-o", "{o}"],
}


def _args(case: str, out: Path, inputs: dict[str, Path]) -> list[str]:
    return [a.format(o=out, log=inputs["log"], model=inputs["model"]) for a in WRITERS[case]]


@pytest.mark.parametrize("force", [False, True], ids=["plain", "force"])
@pytest.mark.parametrize("case", list(WRITERS))
def test_a_character_device_is_written_through_never_replaced(cli, inputs, tmp_path, case, force):
    """Old behaviour: with --force the device was renamed over (``wrote /dev/null``, and /dev/null
    became a regular file); without it, 'already exists'."""
    dev = null_device(tmp_path, "null.mcap" if case == "collect" else "null")
    before = os.lstat(dev)
    code, _, err = cli(*_args(case, dev, inputs), *(["--force"] if force else []), "-q")
    assert code == 0, err
    _same_node(dev, before)
    assert sorted(p.name for p in tmp_path.iterdir()) == [dev.name]  # no staging folder, no claim beside it


def test_collect_onto_a_device_without_mcap_suffix_is_one_run_written_through(cli, tmp_path):
    dev = null_device(tmp_path)
    before = os.lstat(dev)
    code, out, err = cli("collect", "--scenario", K, "--steps", "5", "-o", str(dev), "--json", "-q")
    assert code == 0, err
    assert json.loads(out)["files"] == [str(dev)]
    _same_node(dev, before)


@pytest.mark.parametrize("case", ["export", "collect"])
def test_a_fifo_gets_the_bytes_and_stays_a_fifo(cli, inputs, tmp_path, case):
    fifo = tmp_path / ("run.mcap" if case == "collect" else "model.json")
    os.mkfifo(fifo)
    before = os.lstat(fifo)
    reader = Reader(fifo)
    code, _, err = cli(*_args(case, fifo, inputs), "--force", "-q")
    assert code == 0, err
    data = reader.result()
    _same_node(fifo, before)
    if case == "collect":
        assert data.startswith(MCAP_MAGIC) and data.endswith(MCAP_MAGIC)
    else:
        regular = tmp_path / "regular.json"
        assert cli(*_args(case, regular, inputs), "-q")[0] == 0
        assert data == regular.read_bytes()
    _no_leftovers(tmp_path)


def test_a_link_to_a_device_and_a_descriptor_link_are_written_through(cli, inputs, tmp_path):
    dev = null_device(tmp_path)
    link = tmp_path / "discard"
    link.symlink_to(dev)
    assert cli("export", str(inputs["model"]), "-o", str(link), "--force", "-q")[0] == 0
    assert link.is_symlink() and os.readlink(link) == str(dev)
    # /dev/stdout, /dev/fd/N: a descriptor, whatever it refers to (here a regular file: appended to)
    sink = tmp_path / "sink.json"
    fd = os.open(sink, os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        code, _, err = cli("export", str(inputs["model"]), "--format", "json", "-o", f"/proc/self/fd/{fd}", "-q")
    finally:
        os.close(fd)
    assert code == 0, err
    assert json.loads(sink.read_text())["format"] == "revtool-export"


def test_block_devices_and_sockets_are_refused_with_or_without_force(cli, inputs, tmp_path):
    blk = _node(tmp_path / "blk", stat.S_IFBLK, 7, 0)
    sock_path = tmp_path / "s.sock"
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(sock_path))
        for target, word in ((blk, "block device"), (sock_path, "socket")):
            before = os.lstat(target)
            for force in ([], ["--force"]):
                err = one_error(*cli("export", str(inputs["model"]), "-o", str(target), *force, "-q")[::2])
                assert word in err and str(target) in err
                _same_node(target, before)
        (tmp_path / "b.mcap").symlink_to(blk)  # reached through a link: the same
        err = one_error(*cli("collect", "--scenario", K, "--steps", "5", "-o", str(tmp_path / "b.mcap"), "--force",
                             "-q")[::2])
        assert "block device" in err and (tmp_path / "b.mcap").is_symlink()
    finally:
        sock.close()
    _no_leftovers(tmp_path)


def test_the_simulator_writer_obeys_the_same_rule(tmp_path):
    """sim_logger.run (and its publish) write through a device without force, never replace
    it (the old code raised 'already exists', and with force renamed over it)."""
    from revtool.core.publish import NotWritableError, publish
    from sim_logger import SimError, run

    dev = null_device(tmp_path)
    before = os.lstat(dev)
    run(K, "pairs", 5, 1, dev)
    run(K, "pairs", 5, 1, dev, force=True)
    _same_node(dev, before)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]  # its temporary was not beside the device
    blk = _node(tmp_path / "blk", stat.S_IFBLK, 7, 0)
    with pytest.raises(SimError, match="block device"):
        run(K, "pairs", 5, 1, blk, force=True)
    part = tmp_path / "part"
    part.write_bytes(b"x")
    for target in (blk, dev):  # through=False (revtool's commit): a device is never published onto
        with pytest.raises(NotWritableError):
            publish(part, target, force=True, through=False)
    publish(part, dev, force=True)  # through: the bytes go into it, the temporary is removed
    assert not part.exists()
    _same_node(dev, before)


# -- 7. files written into a folder never replace a foreign file --------------------------------

@pytest.mark.slow
def test_evaluate_plots_force_keeps_a_foreign_file_of_the_same_name(cli, inputs, tmp_path):
    """Old behaviour: ``--plots notes --force`` overwrote the user's notes/roc_pr.png."""
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "roc_pr.png").write_text("mine")
    err = one_error(*cli("evaluate", str(inputs["log"]), "--methods", "trivial", "--plots", str(notes), "--force",
                         "-q")[::2])
    assert "roc_pr.png" in err and "not written by revtool" in err
    assert sorted(os.listdir(notes)) == ["roc_pr.png"] and (notes / "roc_pr.png").read_text() == "mine"
    # moved away: the plots go in, with the mark listing them; --force then replaces revtool's own
    (notes / "roc_pr.png").rename(tmp_path / "kept.png")
    (notes / "todo.txt").write_text("mine too")
    assert cli("evaluate", str(inputs["log"]), "--methods", "trivial", "--plots", str(notes), "-q")[0] == 0
    mark = read_mark(notes)
    assert mark is not None and mark["into"] and mark["files"] == ["confusion.png", "roc_pr.png", "success_rate.png", MARK]
    assert cli("evaluate", str(inputs["log"]), "--methods", "trivial", "--plots", str(notes), "--force", "-q")[0] == 0
    assert (notes / "todo.txt").read_text() == "mine too"
    # a listed file the user changed since is theirs now
    (notes / "confusion.png").write_text("edited")
    err = one_error(*cli("evaluate", str(inputs["log"]), "--methods", "trivial", "--plots", str(notes), "--force",
                         "-q")[::2])
    assert "confusion.png" in err and "changed since" in err and (notes / "confusion.png").read_text() == "edited"
    _no_leftovers(notes)


@pytest.mark.slow
def test_plots_into_the_working_directory(cli, inputs, tmp_path, monkeypatch):
    """``--plots .``: the working directory is never replaced, files go into it (no foreign one clobbered)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "success_rate.png").write_text("mine")
    err = one_error(*cli("evaluate", str(inputs["log"]), "--methods", "trivial", "--plots", ".", "--force", "-q")[::2])
    assert "success_rate.png" in err and (tmp_path / "success_rate.png").read_text() == "mine"
    os.unlink("success_rate.png")
    assert cli("evaluate", str(inputs["log"]), "--methods", "trivial", "--plots", ".", "-q")[0] == 0
    assert cli("evaluate", str(inputs["log"]), "--methods", "trivial", "--plots", ".", "--force", "-q")[0] == 0
    assert sorted(os.listdir(".")) == [MARK, "confusion.png", "roc_pr.png", "success_rate.png"]


@pytest.mark.parametrize("where", [".", "notes"])
def test_collect_into_a_folder_force_keeps_a_foreign_file(cli, tmp_path, monkeypatch, where):
    """Old behaviour: ``collect ... -o . --force`` (or ``-o notes``) replaced the user's file of a run's name."""
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / where
    folder.mkdir(exist_ok=True)
    name = f"{K}-pairs-s0.mcap"
    (folder / name).write_text("mine")
    args = ["collect", "--scenario", K, "--steps", "5", "--runs", "2", "-o", where, "-q"]
    err = one_error(*cli(*args, "--force")[::2])
    assert name in err and (folder / name).read_text() == "mine"
    assert not (folder / f"{K}-pairs-s1.mcap").exists()  # checked before any run
    (folder / name).unlink()
    assert cli(*args)[0] == 0
    assert read_mark(folder)["files"] == ["foxglove-layout.json", name, f"{K}-pairs-s1.mcap", MARK]  # + the layout (issue 30)
    assert cli(*args, "--force")[0] == 0  # its own runs, listed
    _no_leftovers(folder)


def test_folder_marks_do_not_mix(cli, inputs, tmp_path):
    """A folder written into is no command's folder output, and a folder output is not written into."""
    plots = tmp_path / "plots"
    assert cli("evaluate", str(inputs["log"]), "--methods", "trivial", "--plots", str(plots), "-q")[0] == 0
    with pytest.raises(RevtoolError, match="holds files revtool wrote into it"):
        Outputs("identify-pairs", folders=[plots], force=True)
    pairs = tmp_path / "pairs"
    with Outputs("identify-pairs", folders=[pairs]) as outs:
        (outs.folder(pairs) / "summary.json").write_text("{}")
    with pytest.raises(RevtoolError, match="output folder of 'revtool identify-pairs'"):
        Outputs("evaluate", into={pairs: [pairs / "roc_pr.png"]}, force=True)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / MARK).write_text("not a mark")
    with pytest.raises(RevtoolError, match="not a valid revtool mark"):
        Outputs("evaluate", into={tmp_path / "bad": [tmp_path / "bad" / "roc_pr.png"]})


def test_files_a_writer_put_in_place_before_a_failure_are_listed(tmp_path):
    """Ctrl-C keeps a collection's completed runs; the mark lists them, so --force may replace them later."""
    from revtool.core.publish import publish

    folder = tmp_path / "runs"
    a, b = folder / "a.mcap", folder / "b.mcap"
    with pytest.raises(KeyboardInterrupt), Outputs("collect", into={folder: [a, b]}) as outs:
        part = outs.part(a)
        part.write_bytes(b"run a")
        publish(part, a)
        outs.part(b).write_bytes(b"half of run b")
        raise KeyboardInterrupt
    assert sorted(os.listdir(folder)) == [MARK, "a.mcap"]
    assert read_mark(folder)["files"] == ["a.mcap", MARK]
    Outputs("collect", into={folder: [a, b]}, force=True)  # a is revtool's own: no refusal


# -- 8. a symbolic link to a folder is never replaced by a file -----------------------------------

@pytest.mark.parametrize("case", ["learn", "export", "evaluate --predictions"])
def test_a_link_to_a_folder_is_refused_with_force(cli, inputs, tmp_path, case):
    """Old behaviour: ``-o LINK --force`` replaced the link with a file."""
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "keep.txt").write_text("mine")
    link = tmp_path / "link"
    link.symlink_to("d")
    err = one_error(*cli(*_args(case, link, inputs), "--force", "-q")[::2])
    assert "symbolic link to a directory" in err
    assert link.is_symlink() and os.readlink(link) == "d" and sorted(os.listdir(tmp_path / "d")) == ["keep.txt"]
    _no_leftovers(tmp_path)


def test_a_link_to_a_regular_file_is_replaced_not_its_target(cli, inputs, tmp_path):
    """Kept behaviour: --force replaces the link (a name) with the new file; the target is untouched."""
    (tmp_path / "target.json").write_text("mine")
    link = tmp_path / "m.json"
    link.symlink_to("target.json")
    assert cli("export", str(inputs["model"]), "--format", "json", "-o", str(link), "-q")[0] == 1  # exists
    assert cli("export", str(inputs["model"]), "--format", "json", "-o", str(link), "--force", "-q")[0] == 0
    assert not link.is_symlink() and json.loads(link.read_text())["format"] == "revtool-export"
    assert (tmp_path / "target.json").read_text() == "mine"


# -- 16. never / or a system folder ----------------------------------------------------------------

def test_collect_into_the_root_is_refused(cli, tmp_path):
    """Old behaviour: ``collect -o /`` wrote /khepera-triangle-v1-pairs-s0.mcap."""
    before = sorted(os.listdir("/"))
    try:
        for force in ([], ["--force"]):
            err = one_error(*cli("collect", "--scenario", K, "--steps", "5", "-o", "/", *force, "-q")[::2])
            assert "system folder" in err
        assert sorted(os.listdir("/")) == before
    finally:  # a regression must not leave its run in /
        for name in set(os.listdir("/")) - set(before):
            if name.startswith(f"{K}-pairs-s") and name.endswith(".mcap"):
                os.unlink(f"/{name}")


@pytest.mark.parametrize("folder", ["/", "/usr", "/etc", "/usr/lib", "/var"])
def test_system_folders_are_never_outputs(folder):
    for decl in ({"into": {Path(folder): [Path(folder) / "x.png"]}}, {"folders": [folder]}):
        with pytest.raises(RevtoolError, match=r"system folder|ancestor of the working directory"):
            Outputs("test", **decl, force=True)  # construction has no side effect
