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
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from revtool.errors import OutputExistsError, RevtoolError
from revtool.interrupts import deferred, stop_workers

MARK = ".revtool-output.json"
MARK_FORMAT = "revtool-output"
MARK_MAX_BYTES = 8 << 20
LOCK_SUFFIX = ".revtool-lock"
STAGING_PREFIX = ".revtool-"
STAGING_SUFFIX = ".tmp"


class OutputPathError(RevtoolError):
    """An output path that may never be written (the working directory, an input, ...)."""


class OutputBusyError(RevtoolError):
    """Another process is writing the same output right now."""


def _show(path: Path | str) -> str:
    text = str(path)
    return repr(text) if text in ("", ".", "..") else text


def _resolve(path: Path) -> Path:
    return Path(os.path.realpath(os.path.abspath(path)))


def guard(path: Path | str, *, inputs: Iterable[Path | str | None] = (), cwd: Path | None = None) -> None:
    """Refuse an output path that is the working directory, an input, or holds or sits in one.

    Raises :class:`OutputPathError` naming the path and the reason; ``force`` plays no part.
    """
    raw = str(path)
    if raw.strip() == "":
        raise OutputPathError(f"{raw!r}: an empty output path")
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


@dataclass(frozen=True)
class Output:
    """One declared output: a file, or a folder (marked as revtool's own)."""

    path: Path
    kind: str  # "file" | "folder"


def _check_existing(o: Output, command: str, force: bool) -> None:
    p = o.path
    if o.kind == "folder":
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
    if p.is_dir() and not p.is_symlink():
        raise OutputExistsError(f"{p}: is a directory; name a file to write")
    if os.path.lexists(p) and not force:
        raise OutputExistsError(f"{p}: already exists (use --force to overwrite)")


class _Claim:
    """An exclusive ``flock`` on ``.NAME.revtool-lock`` beside an output, held while the command runs."""

    def __init__(self, path: Path) -> None:
        import fcntl

        self.lock = path.with_name(f".{path.name}{LOCK_SUFFIX}")
        while True:
            try:
                fd = os.open(self.lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as err:
                raise RevtoolError(f"{path}: cannot claim the output ({err.strerror or err})") from err
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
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
    from sim_logger.files import publish

    try:
        publish(staged, final, force=force)
    except FileExistsError:
        raise OutputExistsError(f"{final}: appeared while this command ran (another process?); left it as it is") from None


class Outputs:
    """The outputs of one command run; see the module docstring for the rules.

    Construction checks everything (paths, existing outputs, writable folders) and has no
    side effect. ``with outs:`` claims the outputs and creates the staging folders; inside,
    :meth:`file` / :meth:`folder` give the temporary paths to write, :meth:`part` a unique
    temporary name for a writer that puts its file in place itself (the simulator's).
    Leaving the block commits; an exception (or interrupt) removes every temporary.
    """

    def __init__(
        self,
        command: str,
        *,
        files: Sequence[Path | str | None] = (),
        folders: Sequence[Path | str | None] = (),
        inputs: Iterable[Path | str | None] = (),
        force: bool = False,
    ) -> None:
        self.command = command
        self.force = force
        self.outputs = tuple(Output(Path(p), "file") for p in files if p is not None) + tuple(
            Output(Path(p), "folder") for p in folders if p is not None
        )
        inputs = [p for p in inputs if p is not None]
        seen: dict[Path, Path] = {}
        for o in self.outputs:
            guard(o.path, inputs=inputs)
            key = _resolve(o.path)
            if key in seen:
                raise OutputPathError(f"{o.path}: given as two outputs of this command ({seen[key]})")
            seen[key] = o.path
        for a in self.outputs:
            for b in self.outputs:
                if a is not b and a.kind == "folder" and _resolve(b.path).is_relative_to(_resolve(a.path)):
                    raise OutputPathError(f"{b.path}: inside the output folder {a.path}, which is replaced as a whole")
        for o in self.outputs:
            _check_existing(o, command, force)
        for parent in sorted({o.path.parent for o in self.outputs}):
            probe_writable(parent, for_path=next(o.path for o in self.outputs if o.path.parent == parent))
        self._staging: dict[Path, Path] = {}
        self._claims: list[_Claim] = []
        self._made: list[Path] = []
        self._parts: set[Path] = set()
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
        return self._staging[o.path.parent] / o.path.name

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
        """
        staged = self.file(path)
        self._parts.add(Path(path))
        return staged

    # -- lifecycle -------------------------------------------------------------------

    def _make_parents(self) -> None:
        for parent in sorted({o.path.parent for o in self.outputs}):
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
                self._claims.append(_Claim(o.path))
            for o in self.outputs:  # recheck under the claims: another process may have finished meanwhile
                _check_existing(o, self.command, self.force)
            for parent in sorted({o.path.parent for o in self.outputs}):
                try:
                    self._staging[parent] = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, suffix=STAGING_SUFFIX,
                                                                   dir=os.path.abspath(parent)))
                except OSError as err:
                    raise RevtoolError(f"{parent}: cannot write there ({err.strerror or err})") from err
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
                self._cleanup()
            return
        with deferred():
            try:
                self._commit()
            finally:
                self._cleanup()

    def _commit(self) -> None:
        done: list[tuple[Output, Path | None]] = []  # (output, backup of what it replaced)
        try:
            for o in self.outputs:
                staged = self._staged(o)
                if o.path in self._parts or not os.path.lexists(staged):
                    continue  # not written (optional output, or a part already moved by its writer)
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
        for staging in self._staging.values():
            shutil.rmtree(staging, ignore_errors=True)
        self._staging.clear()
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
    "Output",
    "OutputBusyError",
    "OutputPathError",
    "Outputs",
    "check_replaceable_folder",
    "guard",
    "nearest_existing",
    "probe_writable",
    "publish_file",
    "read_mark",
    "write_mark",
]
