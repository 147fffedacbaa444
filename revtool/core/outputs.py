"""What a command writes: guarded, claimed, staged, and committed all together.

Every revtool command that writes declares its outputs and its inputs once, before any
work, and writes through one :class:`Outputs`::

    outs = Outputs("learn", files=[output], inputs=[*logs, pairs], force=force)  # checks
    with outs:                              # claims the names, creates the staging folder
        model = ...                         # the work
        model.save(outs.file(output))       # written under a temporary name
    # here every output is in place, or (error, Ctrl-C, SIGTERM) none is and no temporary is left

The rules (docs/reliability.md):

1. **Never the working directory or an input.** An output path may not be the working
   directory or one of its ancestors ('', '.', '..', '/'), an input (log, bag folder,
   model, pairs/rules/scenario/topic-map file), an ancestor of an input, or inside an input
   folder (a ROS 2 bag). Refused with or without ``--force``, before any work.
2. **``--force`` replaces only revtool's own output.** A file output replaces the named
   file. A folder output (identify-pairs, coverage, demo) is marked as revtool's own by a
   ``.revtool-output.json`` listing the command and every file it wrote; ``--force``
   replaces an existing folder only when it carries the mark of the same command and
   holds nothing but the files listed there (an empty folder is always fine). Anything else
   is refused, naming the first foreign file.
3. **Exclusive claim.** A claim file ``.NAME.revtool-lock`` beside each output is locked
   (``flock``) for the whole run: a second revtool process writing the same output stops
   at once with one ``error:`` line. Without ``--force`` the finished file is put in place
   with ``os.link``, which fails if the name appeared meanwhile, so nothing is clobbered.
4. **All together or not at all.** Outputs are written into a private staging folder
   ``.revtool-XXXX.tmp`` beside them (unique per process, so two processes never touch
   each other's temporaries) and moved into place at the end with signals held back; a
   failure while moving puts back what was already moved. On any error or interrupt the
   staging folder is removed, and folders created for the outputs are removed when empty.
5. **Unwritable places are one error line.** The nearest existing folder of every output
   is probed with a real temporary file before any work.
6. **Only regular files are replaced; devices and FIFOs are written through.** An existing
   character device or FIFO named as a file output (``-o /dev/null``, a named pipe, a
   terminal), also reached through a symbolic link, and an open descriptor's link
   (``/dev/stdout``, ``/dev/fd/N``, ``/proc/PID/fd/N``, whatever it refers to) is *written
   through*: at commit the staged bytes are copied into it, opened ``O_WRONLY | O_APPEND``
   without ``O_CREAT``; nothing is replaced, so no ``--force`` is needed. Its staging
   folder is in the temporary directory (``$TMPDIR``), it takes no claim, and it is
   written before the other outputs are moved (outside the held-signal section: a FIFO
   waits for its reader and Ctrl-C still stops the command); bytes written through cannot
   be taken back. A block device, a socket or any other non-regular file is refused with
   one line, with or without ``--force``; so is a directory, or a symbolic link to one,
   named as a file output. A symbolic link that dangles or points to a regular file is a
   name like a regular file: ``--force`` replaces the link itself, never its target.
7. **Files written into a folder are marked there too.** Some commands write files of
   their own naming into a folder that is not theirs as a whole (``evaluate --plots DIR``,
   ``collect -o DIR`` with several runs): :class:`Outputs` ``into=``. Such a folder may
   exist and hold anything (it may be the working directory: ``--plots .``); the folder
   is never replaced, only the named files in it. Its ``.revtool-output.json`` (marked
   ``"into": true``) lists every file revtool wrote there with its size and modification
   time; ``--force`` replaces an existing file of the same name only when the mark lists
   it unchanged — a foreign file (or one changed since) is refused, with ``--force`` too.
   The mark is updated under a lock after the files are in place (and, when a command is
   interrupted, for the files its writers already put in place). A folder carrying the
   mark of another command's folder output (replaced as a whole by that command) is
   refused, and so is an invalid mark.
8. **Never a system folder.** ``/`` and the top-level system folders (``/usr``, ``/etc``,
   ``/dev``, ...; also ``/usr/X``) are refused as folder outputs and as folders to write
   into, with one line.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from revtool.core.errors import OutputExistsError, RevtoolError
from revtool.core.interrupts import check_stop, deferred, pause_point, stop_workers

# revtool.core.publish (the one definition of "no clobber" and of what is written through, shared
# with the simulator's writer) is imported where it is used: importing the sim_logger package
# loads the simulator (pymunk), which no --help may load.

MARK = ".revtool-output.json"
MARK_FORMAT = "revtool-output"
MARK_MAX_BYTES = 8 << 20
LOCK_SUFFIX = ".revtool-lock"
STAGING_PREFIX = ".revtool-"
STAGING_SUFFIX = ".tmp"
#: Never an output folder nor a folder to write into (rule 8); ``/usr/X`` too.
SYSTEM_FOLDERS = frozenset({"/", "/bin", "/boot", "/dev", "/etc", "/lib", "/lib32", "/lib64", "/libx32", "/proc",
                            "/run", "/sbin", "/srv", "/sys", "/usr", "/var"})


class OutputPathError(RevtoolError):
    """An output path that may never be written (the working directory, an input, ...)."""


class OutputBusyError(RevtoolError):
    """Another process is writing the same output right now."""


def _show(path: Path | str) -> str:
    text = str(path)
    return repr(text) if text in ("", ".", "..") else text


def _resolve(path: Path) -> Path:
    return Path(os.path.realpath(os.path.abspath(path)))


def shortened(path: Path | str, keep: int = 60) -> str:
    """``path`` for a message: whole when short, else its start and end around ``...`` and its length."""
    text = str(path)
    return text if len(text) <= keep + 20 else f"{text[:keep]}...{text[-16:]} ({len(text)} characters)"


def check_name_length(path: Path | str) -> None:
    """Refuse, before any work, an output path the file system cannot hold: a name longer than
    its NAME_MAX (255 bytes on most; the claim file ``.NAME.revtool-lock`` beside the output
    needs room too) or a path longer than PATH_MAX. One :class:`OutputPathError` naming the limit."""
    text = os.fspath(path)
    where = nearest_existing(Path(text))
    try:
        name_max, path_max = os.pathconf(where, "PC_NAME_MAX"), os.pathconf(where, "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    parts = Path(text).parts
    for k, part in enumerate(parts):
        room = name_max - (len(LOCK_SUFFIX) + 1 if k == len(parts) - 1 else 0)
        if len(os.fsencode(part)) > room:
            which = "" if part == text else f" in {shortened(part, 24)!r}"
            raise OutputPathError(f"{shortened(text)}: file name too long ({len(os.fsencode(part))} bytes{which}; "
                                  f"at most {room} here)")
    if len(os.fsencode(os.path.abspath(text))) + len(LOCK_SUFFIX) + 1 > path_max:
        raise OutputPathError(f"{shortened(text)}: path too long (at most {path_max - len(LOCK_SUFFIX) - 1} bytes here)")


def guard(path: Path | str, *, inputs: Iterable[Path | str | None] = (), cwd: Path | None = None) -> None:
    """Refuse an output path that is the working directory, an input, or holds or sits in one.

    Raises :class:`OutputPathError` naming the path and the reason; ``force`` plays no part.
    """
    raw = str(path)
    if raw.strip() == "":
        raise OutputPathError(f"{raw!r}: an empty output path")
    check_name_length(path)
    here = _resolve(Path.cwd() if cwd is None else cwd)
    out = _resolve(Path(path))
    if out == here:
        raise OutputPathError(f"{_show(path)}: is the working directory; name a file or folder to write")
    if here.is_relative_to(out):
        raise OutputPathError(f"{_show(path)}: is an ancestor of the working directory ({here}); name a new file or folder")
    for given in inputs:
        if given is None:
            continue
        if not os.path.lexists(given):
            continue  # nothing there to destroy (a scenario id, a log that will be reported missing)
        inp = _resolve(Path(given))
        if out == inp:
            raise OutputPathError(f"{_show(path)}: is an input of this command; write the output elsewhere")
        if inp.is_relative_to(out):
            raise OutputPathError(f"{_show(path)}: holds the input {given}; write the output elsewhere")
        if inp.is_dir() and out.is_relative_to(inp):
            raise OutputPathError(f"{_show(path)}: is inside the input folder {given}; write the output elsewhere")


def nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (absolute)."""
    p = Path(os.path.abspath(path))
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def probe_writable(folder: Path | str, *, for_path: Path | str | None = None) -> None:
    """Raise a :class:`RevtoolError` unless a file can be created in ``folder`` (or the nearest
    existing folder above it)."""
    name = for_path if for_path is not None else folder
    anc = nearest_existing(Path(folder))
    if not anc.is_dir():
        raise RevtoolError(f"{name}: cannot write there: {anc} is not a directory")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".revtool-probe-", dir=anc)
    except OSError as err:
        raise RevtoolError(f"{name}: cannot write in {anc} ({err.strerror or err})") from err
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def read_mark(folder: Path) -> dict[str, Any] | None:
    """The ``.revtool-output.json`` of ``folder`` (``None`` when missing or unreadable)."""
    mark = folder / MARK
    try:
        if mark.is_symlink() or not mark.is_file() or mark.stat().st_size > MARK_MAX_BYTES:
            return None
        data = json.loads(mark.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or data.get("format") != MARK_FORMAT or not isinstance(data.get("command"), str):
        return None
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return data


def _listing(folder: Path) -> list[str]:
    """Every non-directory entry under ``folder`` (symlinks count as entries), relative, sorted."""
    out: list[str] = []
    for root, dirs, files in os.walk(folder, followlinks=False):
        rel = Path(root).relative_to(folder)
        for d in list(dirs):
            if os.path.islink(os.path.join(root, d)):
                dirs.remove(d)
                files.append(d)
        out += [(rel / f).as_posix() for f in files]
    return sorted(out)


def write_mark(folder: Path, command: str) -> None:
    """Mark ``folder`` as the output of ``revtool COMMAND``, listing every file in it."""
    from revtool import __version__

    files = [f for f in _listing(folder) if f != MARK] + [MARK]
    data = {"format": MARK_FORMAT, "command": command, "revtool_version": __version__, "files": files}
    (folder / MARK).write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")


def check_replaceable_folder(folder: Path, command: str) -> None:
    """Raise unless ``folder`` is empty or holds exactly a listed output of ``revtool COMMAND``."""
    present = _listing(folder)
    if not present:
        return
    mark = read_mark(folder)
    if mark is None:
        raise OutputExistsError(
            f"{folder / present[0]}: not written by revtool {command} ({folder} carries no valid {MARK}); "
            "--force replaces only revtool's own output — move it away or choose another output"
        )
    if mark.get("into"):
        raise OutputExistsError(f"{folder}: holds files revtool wrote into it (listed in {folder / MARK}), it is not the "
                                f"output folder of 'revtool {command}'; choose another output")
    if mark["command"] != command:
        raise OutputExistsError(f"{folder}: holds the output of 'revtool {mark['command']}', not of 'revtool {command}'; "
                                "choose another output")
    listed = set(mark["files"])
    for rel in present:
        if rel not in listed:
            raise OutputExistsError(
                f"{folder / rel}: not written by revtool {command} (not listed in {folder / MARK}); "
                "--force replaces only revtool's own files — move it away or choose another output"
            )


def check_not_system(folder: Path | str, what: str = "an output folder") -> None:
    """Refuse ``/`` and the system folders (:data:`SYSTEM_FOLDERS`, ``/usr/X``) as ``what``."""
    real = os.path.realpath(os.path.abspath(folder))
    if real in SYSTEM_FOLDERS or os.path.dirname(real) == "/usr":
        where = "" if real == os.path.abspath(folder) else f" ({real})"
        raise OutputPathError(f"{folder}: is a system folder{where}, never {what}; name a folder of your own")


def _stat_record(path: Path) -> list[int]:
    st = os.lstat(path)
    return [st.st_size, st.st_mtime_ns]


def _ident(path: Path) -> tuple[int, int, int, int] | None:
    """Who is at ``path`` now (device, inode, modification time, size), ``None`` when nothing is."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino, st.st_mtime_ns, st.st_size


def _listed_unchanged(mark: Mapping[str, Any], rel: str, path: Path) -> bool:
    """``mark`` (of a folder written into) lists ``rel`` and the file at ``path`` is still the one it recorded."""
    if rel not in mark["files"] or rel == MARK:
        return False
    rec = (mark.get("stat") or {}).get(rel) if isinstance(mark.get("stat"), dict) else None
    try:
        st = os.lstat(path)
    except OSError:
        return False
    if not stat.S_ISREG(st.st_mode):
        return False
    return not (isinstance(rec, list) and len(rec) == 2 and rec != [st.st_size, st.st_mtime_ns])


def check_into_folder(folder: Path, command: str) -> dict[str, Any] | None:
    """Raise unless revtool may write files of its own naming into ``folder`` (rule 7); its mark, if any."""
    check_not_system(folder, "a folder to write into")
    if not os.path.lexists(folder):
        return None
    if not folder.is_dir():
        raise OutputExistsError(f"{folder}: exists and is not a directory")
    if not os.path.lexists(folder / MARK):
        return None
    mark = read_mark(folder)
    if mark is None:
        raise OutputExistsError(f"{folder / MARK}: not a valid revtool mark (revtool lists there the files it wrote into "
                                f"{folder}); move it away or choose another folder")
    if not mark.get("into"):
        raise OutputExistsError(f"{folder}: is the output folder of 'revtool {mark['command']}' (replaced as a whole by "
                                f"it); write the files of revtool {command} into another folder")
    return mark


def update_into_mark(folder: Path, command: str, added: Iterable[str]) -> None:
    """List ``added`` (names relative to ``folder``, now in place) in ``folder``'s mark, under a lock.

    Entries whose file is gone or changed since it was recorded are dropped.
    """
    from revtool import __version__

    added = sorted(set(added))
    if not added:
        return
    lock = _Claim(folder / MARK, wait=True)
    try:
        current = check_into_folder(folder, command)
        entries: dict[str, list[int]] = {}
        if current is not None:
            for rel in current["files"]:
                if _listed_unchanged(current, rel, folder / rel):  # still there as recorded: kept (the same record)
                    entries[rel] = _stat_record(folder / rel)
        for rel in added:
            entries[rel] = _stat_record(folder / rel)
        files = sorted(entries)
        data = {"format": MARK_FORMAT, "command": command, "revtool_version": __version__, "into": True,
                "files": [*files, MARK], "stat": {rel: entries[rel] for rel in files}}
        fd, tmp = tempfile.mkstemp(prefix=STAGING_PREFIX, suffix=STAGING_SUFFIX, dir=folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(json.dumps(data, indent=1) + "\n")
            os.replace(tmp, folder / MARK)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    finally:
        lock.release()


@dataclass(frozen=True)
class Output:
    """One declared output: a file, or a folder (marked as revtool's own); ``into``: the
    folder a file of revtool's naming is written into (rule 7)."""

    path: Path
    kind: str  # "file" | "folder"
    into: Path | None = None


def _check_existing(o: Output, command: str, force: bool) -> None:
    p = o.path
    if o.kind == "folder":
        check_not_system(p)
        if p.is_symlink():
            raise OutputExistsError(f"{p}: is a symbolic link; name a folder to write")
        if not os.path.lexists(p):
            return
        if not p.is_dir():
            raise OutputExistsError(f"{p}: exists and is not a directory")
        if not force and _listing(p):
            raise OutputExistsError(f"{p}: already exists and is not empty (use --force to replace revtool's own output)")
        check_replaceable_folder(p, command)
        return
    from revtool.core.publish import refusal, target_kind

    kind = target_kind(p)
    why = refusal(p, kind)
    if why is not None:
        raise (OutputExistsError if kind in ("dir", "link-dir") else OutputPathError)(why)
    if kind != "file":
        return  # nothing there, or written through (rule 6): nothing is replaced
    if not force:
        raise OutputExistsError(f"{p}: already exists (use --force to overwrite)")
    if o.into is not None:
        mark = read_mark(o.into) if o.into.is_dir() else None
        rel = p.relative_to(o.into).as_posix()
        if mark is None or not mark.get("into") or not _listed_unchanged(mark, rel, p):
            if mark is None:
                why = f"{_show(o.into)} carries no {MARK} listing it"
            elif rel in mark["files"]:
                why = f"changed since revtool wrote it, says {o.into / MARK}"
            else:
                why = f"not listed in {o.into / MARK}"
            raise OutputExistsError(f"{p}: not written by revtool ({why}); --force replaces only revtool's own files "
                                    "— move it away or choose another folder")


class _Claim:
    """An exclusive ``flock`` on ``.NAME.revtool-lock`` beside an output, held while the command runs."""

    def __init__(self, path: Path, *, wait: bool = False) -> None:
        import fcntl

        self.lock = path.with_name(f".{path.name}{LOCK_SUFFIX}")
        while True:
            try:
                fd = os.open(self.lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as err:
                raise RevtoolError(f"{path}: cannot claim the output ({err.strerror or err})") from err
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))  # wait: a short update (a mark)
            except OSError as err:
                os.close(fd)
                if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OutputBusyError(f"{path}: another revtool process is writing it now (claim {self.lock})") from None
                raise RevtoolError(f"{path}: cannot claim the output ({err.strerror or err})") from err
            # The previous holder may have removed the claim file between our open and flock.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.lock))
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                os.write(fd, f"{os.getpid()}\n".encode())
                return
            os.close(fd)

    def release(self) -> None:
        with contextlib.suppress(OSError):
            os.unlink(self.lock)
        with contextlib.suppress(OSError):
            os.close(self.fd)


def publish_file(staged: Path, final: Path, *, force: bool) -> None:
    """Move the finished ``staged`` file onto ``final``: without ``force`` never over an existing name."""
    # The one no-clobber move, shared with the simulator's writer.
    from revtool.core.publish import NotWritableError, publish

    try:
        publish(staged, final, force=force, through=False)  # written-through outputs are not published
    except FileExistsError:
        raise OutputExistsError(f"{final}: appeared while this command ran (another process?); left it as it is") from None
    except NotWritableError as err:
        raise OutputPathError(err.strerror or str(err)) from None


class Outputs:
    """The outputs of one command run; see the module docstring for the rules.

    Construction checks everything (paths, existing outputs, writable folders) and has no
    side effect. ``with outs:`` claims the outputs and creates the staging folders; inside,
    :meth:`file` / :meth:`folder` give the temporary paths to write, :meth:`part` a unique
    temporary name for a writer that puts its file in place itself (the simulator's).
    Leaving the block commits; an exception (or interrupt) removes every temporary.

    ``into`` maps a folder to the files of revtool's naming written into it (rule 7:
    ``evaluate --plots DIR``, ``collect -o DIR``); they are file outputs (a path also given
    in ``files`` is the same output) and the folder's mark lists them.
    """

    def __init__(
        self,
        command: str,
        *,
        files: Sequence[Path | str | None] = (),
        folders: Sequence[Path | str | None] = (),
        into: Mapping[Path, Iterable[Path | str]] | None = None,
        inputs: Iterable[Path | str | None] = (),
        force: bool = False,
    ) -> None:
        from revtool.core.publish import THROUGH, target_kind

        self.command = command
        self.force = force
        members: list[Output] = []
        for folder, paths in (into or {}).items():
            base = Path(folder)
            for p in map(Path, paths):
                if not p.is_relative_to(base) or p == base:
                    raise RevtoolError(f"internal: {p} is not a file inside {base}")
                members.append(Output(p, "file", base))
        named = {o.path for o in members}
        self.outputs = (tuple(Output(Path(p), "file") for p in files if p is not None and Path(p) not in named)
                        + tuple(members) + tuple(Output(Path(p), "folder") for p in folders if p is not None))
        self._into = tuple(dict.fromkeys(o.into for o in members if o.into is not None))
        inputs = [p for p in inputs if p is not None]
        for o in self.outputs:
            guard(o.path, inputs=inputs)
        # Written through (rule 6): an existing character device, FIFO or descriptor; never replaced.
        self._through = {o.path for o in self.outputs if o.kind == "file" and target_kind(o.path) == THROUGH}
        seen: dict[Path, Path] = {}
        for o in self.outputs:
            # /dev/stdout and /dev/stderr may both be the terminal: written through, they are two outputs
            key = Path(os.path.abspath(o.path)) if o.path in self._through else _resolve(o.path)
            if key in seen:
                raise OutputPathError(f"{o.path}: given as two outputs of this command ({seen[key]})")
            seen[key] = o.path
        for a in self.outputs:
            for b in self.outputs:
                if a is not b and a.kind == "folder" and _resolve(b.path).is_relative_to(_resolve(a.path)):
                    raise OutputPathError(f"{b.path}: inside the output folder {a.path}, which is replaced as a whole")
        for folder in self._into:
            check_into_folder(folder, command)
        for o in self.outputs:
            _check_existing(o, command, force)
        placed = [o for o in self.outputs if o.path not in self._through]
        for parent in sorted({o.path.parent for o in placed}):
            probe_writable(parent, for_path=next(o.path for o in placed if o.path.parent == parent))
        if self._through:  # their staging folder
            probe_writable(tempfile.gettempdir(), for_path=next(o.path for o in self.outputs if o.path in self._through))
        self._staging: dict[Path, Path] = {}
        self._aside: Path | None = None  # the staging folder of the outputs written through
        self._claims: list[_Claim] = []
        self._made: list[Path] = []
        self._parts: set[Path] = set()
        self._before: dict[Path, tuple[int, int, int, int] | None] = {}
        self._entered = False

    # -- paths to write --------------------------------------------------------------

    def _declared(self, path: Path | str, kind: str | None = None) -> Output:
        p = Path(path)
        for o in self.outputs:
            if o.path == p and (kind is None or o.kind == kind):
                return o
        raise RevtoolError(f"internal: {p} is not a declared {kind or ''} output of {self.command}")

    def _staged(self, o: Output) -> Path:
        if not self._entered:
            raise RevtoolError(f"internal: {self.command}: outputs used outside 'with Outputs(...)'")
        if o.path in self._through:
            assert self._aside is not None
            return self._aside / str(self.outputs.index(o)) / o.path.name
        return self._staging[o.path.parent] / o.path.name

    def writes_through(self, path: Path | str) -> bool:
        """The declared file output ``path`` is an existing character device, FIFO or descriptor
        (``/dev/null``, a named pipe, ``/dev/stdout``): its bytes are copied into it at commit (rule 6)."""
        return Path(path) in self._through

    def file(self, path: Path | str) -> Path:
        """The temporary path to write the declared file output ``path`` to."""
        return self._staged(self._declared(path, "file"))

    def folder(self, path: Path | str) -> Path:
        """The temporary folder (created, empty) to fill for the declared folder output ``path``."""
        staged = self._staged(self._declared(path, "folder"))
        staged.mkdir(exist_ok=True)
        return staged

    def part(self, path: Path | str) -> Path:
        """A unique temporary name for a writer that moves it onto ``path`` itself.

        The writer claims the final name (the simulator links it, refusing an existing
        file); at commit such an output is left alone, on failure its temporary is removed.
        Not for an output written through (:meth:`writes_through`): write :meth:`file`.
        """
        if self.writes_through(path):
            raise RevtoolError(f"internal: {path} is written through at commit; write outs.file({str(path)!r})")
        staged = self.file(path)
        self._parts.add(Path(path))
        return staged

    # -- lifecycle -------------------------------------------------------------------

    def _make_parents(self) -> None:
        for parent in sorted({o.path.parent for o in self.outputs if o.path not in self._through}):
            missing: list[Path] = []
            p = Path(os.path.abspath(parent))
            while not os.path.lexists(p):
                missing.append(p)
                p = p.parent
            for d in reversed(missing):
                try:
                    d.mkdir()
                except FileExistsError:
                    continue
                except OSError as err:
                    raise RevtoolError(f"{d}: cannot create the output directory ({err.strerror or err})") from err
                self._made.append(d)
            if not parent.is_dir():
                raise RevtoolError(f"{parent}: cannot create the output directory (a file is in the way)")

    def __enter__(self) -> Outputs:
        try:
            self._make_parents()
            for o in self.outputs:
                if o.path not in self._through:
                    self._claims.append(_Claim(o.path))
            for o in self.outputs:  # recheck under the claims: another process may have finished meanwhile
                _check_existing(o, self.command, self.force)
            for parent in sorted({o.path.parent for o in self.outputs if o.path not in self._through}):
                try:
                    self._staging[parent] = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, suffix=STAGING_SUFFIX,
                                                                   dir=os.path.abspath(parent)))
                except OSError as err:
                    raise RevtoolError(f"{parent}: cannot write there ({err.strerror or err})") from err
            if self._through:
                try:
                    self._aside = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, suffix=STAGING_SUFFIX))
                    for k, o in enumerate(self.outputs):
                        if o.path in self._through:
                            (self._aside / str(k)).mkdir()
                except OSError as err:
                    raise RevtoolError(f"{tempfile.gettempdir()}: cannot write there ({err.strerror or err})") from err
            self._before = {o.path: _ident(o.path) for o in self.outputs if o.into is not None}
        except BaseException:
            self._cleanup()
            raise
        self._entered = True
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if exc_type is not None:
            if issubclass(exc_type, KeyboardInterrupt):
                stop_workers()  # no worker may write into the staging folder after it is gone
            with deferred():
                self._fail()
            return
        try:
            check_stop()  # a stop signal swallowed on the way (in a C callback): nothing is committed
            self._write_through()  # not with signals held: a FIFO waits for its reader, Ctrl-C must stop that
        except BaseException:
            with deferred():
                self._fail()
            raise
        with deferred():
            try:
                pause_point("commit")
                self._commit()
            finally:
                self._cleanup()
        pause_point("committed")

    def _fail(self) -> None:
        """Remove every temporary; the files a writer already put in place (:meth:`part`) are marked."""
        for folder in self._into:
            with contextlib.suppress(RevtoolError, OSError):
                update_into_mark(folder, self.command, self._parts_in_place(folder))
        self._cleanup()

    def _parts_in_place(self, folder: Path) -> list[str]:
        """The :meth:`part` outputs in ``folder`` that their writer put in place during this run."""
        out = []
        for o in self.outputs:
            if o.into == folder and o.path in self._parts:
                now = _ident(o.path)
                if now is not None and now != self._before.get(o.path) and o.path.is_file() and not o.path.is_symlink():
                    out.append(o.path.relative_to(folder).as_posix())
        return out

    def _write_through(self) -> None:
        from revtool.core.publish import write_through

        for o in self.outputs:
            if o.path in self._through and os.path.lexists(staged := self._staged(o)):
                try:
                    write_through(staged, o.path)
                except OSError as err:
                    raise RevtoolError(f"{o.path}: cannot write into it ({err.strerror or err})") from err

    def _commit(self) -> None:
        done: list[tuple[Output, Path | None]] = []  # (output, backup of what it replaced)
        try:
            for o in self.outputs:
                staged = self._staged(o)
                if o.path in self._through or o.path in self._parts or not os.path.lexists(staged):
                    continue  # written through already, not written (optional output), or a part moved by its writer
                backup = staged.with_name(f".{o.path.name}.replaced")
                if o.kind == "folder":
                    write_mark(staged, self.command)
                    replaced = None
                    if os.path.lexists(o.path):
                        check_replaceable_folder(o.path, self.command)
                        os.rename(o.path, backup)
                        replaced = backup
                    try:
                        os.rename(staged, o.path)
                    except OSError as err:
                        if replaced is not None:
                            os.rename(replaced, o.path)
                        if err.errno in (errno.EEXIST, errno.ENOTEMPTY, errno.ENOTDIR):
                            raise OutputExistsError(f"{o.path}: appeared while this command ran (another process?); "
                                                    "left it as it is") from None
                        raise
                    done.append((o, replaced))
                else:
                    replaced = None
                    if self.force and os.path.lexists(o.path):
                        os.link(o.path, backup, follow_symlinks=False)
                        replaced = backup
                    publish_file(staged, o.path, force=self.force)
                    done.append((o, replaced))
            for folder in self._into:  # after the files are in place: a mark never lists a file that is not ours
                placed = [o.path.relative_to(folder).as_posix() for o, _ in done if o.into == folder]
                update_into_mark(folder, self.command, placed + self._parts_in_place(folder))
        except BaseException as err:
            for o, replaced in reversed(done):
                with contextlib.suppress(OSError):
                    if o.kind == "folder":
                        staged = self._staged(o)
                        os.rename(o.path, staged)
                    else:
                        os.unlink(o.path)
                    if replaced is not None:
                        os.rename(replaced, o.path)
            if isinstance(err, OSError):
                raise RevtoolError(f"{err.filename or self.command}: cannot write the output ({err.strerror or err})") from err
            raise

    def _cleanup(self) -> None:
        for staging in [*self._staging.values(), *([self._aside] if self._aside is not None else [])]:
            shutil.rmtree(staging, ignore_errors=True)
        self._staging.clear()
        self._aside = None
        for claim in self._claims:
            claim.release()
        self._claims.clear()
        for d in reversed(self._made):
            if d.exists() and not any(d.iterdir()):
                with contextlib.suppress(OSError):
                    d.rmdir()
        self._made.clear()
        self._entered = False


__all__ = [
    "MARK",
    "SYSTEM_FOLDERS",
    "Output",
    "OutputBusyError",
    "OutputPathError",
    "Outputs",
    "check_into_folder",
    "check_not_system",
    "check_replaceable_folder",
    "guard",
    "nearest_existing",
    "probe_writable",
    "publish_file",
    "read_mark",
    "update_into_mark",
    "write_mark",
]
