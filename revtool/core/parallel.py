"""Work on many files at once: local worker processes (joblib) or a Dask cluster.

``parallel_map(fn, paths, *args, workers=N)`` calls ``fn(path, *args)`` for every path, in N
local worker processes (joblib's loky backend) or, with ``executor="dask"``, on the workers
of a Dask cluster at ``scheduler`` (``tcp://host:8786``). The Dask workers open the files by
their paths where they see them (a shared disk, or a cluster on this machine) and get their
bytes where they do not. A relative path is made absolute here first (the workers' working
directory is their own), and the results and errors name each file as it was given, as the
local executor's do.

The paths go to the Dask workers only where they see the same files there: each worker is
asked first, for every file, whether it has it at that path with the size and modification
time this process sees (a bag directory: each of its files). A file that some worker lacks
(no shared file system, or another copy) is read here and sent to the workers as bytes,
which write it to a scratch folder of their own, read it there by its own name, and delete
it; results and errors still name it as given. Which happened is one note
(``on_note``/:func:`notes_to`): ``dask: the workers read the logs from the shared file
system``, or ``dask: the workers cannot see PATH (+N more): the logs were sent to them (X
MiB)``. A file missing here and there is the local executor's error. Small logs go several
to a Dask task (:data:`BATCH_FILES`, :data:`BATCH_BYTES`: a task costs a few ms), and at
most :data:`SEND_WINDOW` bytes are sent and not yet read back at a time.

Results come back in input order, whatever order the workers finish in (large ones through
shared memory, :mod:`revtool.core.shared_results`); when files fail,
the error raised is the first failing file's in input order (as a one-by-one run would
raise it). ``read_steps(paths, workers=N)`` and ``revtool inspect -j N`` use this;
:func:`check_workers` and :func:`dask_client` are the flag checks and the cluster
connection of every command with ``--workers/--executor/--scheduler``.

>>> from revtool.core.parallel import parallel_map
>>> parallel_map(str, ["a.mcap", "b.mcap"], workers=1)
['a.mcap', 'b.mcap']
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import os
import stat
from collections.abc import Callable, Generator, Iterator, Sequence
from pathlib import Path, PurePath
from types import MappingProxyType
from typing import Any, TypeVar

from revtool.core.errors import LogError, RevtoolError, UsageError

T = TypeVar("T")
EXECUTORS = ("local", "dask")


def check_workers(workers: int, executor: str = "local", scheduler: str | None = None) -> None:
    """UsageError for an impossible combination (named as the CLI flags)."""
    if executor not in EXECUTORS:
        raise UsageError(f"--executor: must be 'local' or 'dask', got {executor!r}")
    if executor == "dask" and not scheduler:
        raise UsageError("--executor dask needs --scheduler ADDRESS")
    if scheduler and executor != "dask":
        raise UsageError("--scheduler is only used with --executor dask")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UsageError(f"--workers: must be an integer >= 1, got {workers!r}")


def process_pool(n_jobs: int, return_as: str = "generator") -> Any:
    """``joblib.Parallel(n_jobs, return_as=...)`` on loky worker processes that start deaf to
    Ctrl-C (:func:`revtool.core.interrupts.shield_worker_starts`): every revtool pool is made here."""
    from joblib import Parallel

    from revtool.core.interrupts import shield_worker_starts

    shield_worker_starts()
    return Parallel(n_jobs=n_jobs, return_as=return_as)


def _guarded(fn: Callable[..., T], path: Any, *args: Any, folder: str | None = None) -> tuple[bool, Any]:
    """Run in a worker: a revtool error comes back as a value, so the parent can raise the
    first one in input order (a raised error would abort the pool at whichever came first).
    A large result waits in ``folder`` (:mod:`revtool.core.shared_results`)."""
    from revtool.core.shared_results import ship

    try:
        return True, ship(fn(path, *args), folder)
    except RevtoolError as err:
        return False, err


def _local(fn: Callable[..., T], paths: Sequence[Any], args: tuple[Any, ...], workers: int) -> Generator[tuple[bool, Any], None, None]:
    from joblib import delayed

    from revtool.core.shared_results import receive, results_folder

    with results_folder() as folder:
        results = process_pool(min(workers, len(paths)))(delayed(_guarded)(fn, p, *args, folder=folder) for p in paths)
        try:
            for ok, value in results:
                yield ok, receive(value) if ok else value
        finally:
            results.close()  # stopped early (an error, Ctrl-C): joblib stops the workers before the folder goes


def dask_client(scheduler: str) -> Any:
    """A ``dask.distributed.Client`` connected to ``scheduler`` (use it as a context manager);
    a UsageError without dask installed, a RevtoolError when nothing answers there."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise UsageError("--executor dask needs dask.distributed (pip install 'revtool[dask]')") from None
    try:
        return Client(scheduler, timeout=10)  # type: ignore[no-untyped-call]  # dask.distributed is unannotated
    except (OSError, TimeoutError, ValueError) as err:
        raise RevtoolError(f"--scheduler {scheduler}: cannot connect ({err})") from err


def _relabel(value: Any, old: str, new: str) -> Any:
    """``value`` with the path ``old`` written as ``new`` in every string and path inside it
    (dicts, lists, tuples, dataclasses such as a StepTable and its sources); what holds no
    ``old`` comes back as it was, the same object.

    >>> _relabel({"path": "/home/me/runs/a.mcap", "n": 3}, "/home/me/runs/a.mcap", "runs/a.mcap")
    {'path': 'runs/a.mcap', 'n': 3}
    """
    if isinstance(value, str):
        return value.replace(old, new) if old in value else value
    if isinstance(value, PurePath):
        text = str(value)
        return type(value)(text.replace(old, new)) if old in text else value
    if isinstance(value, dict | MappingProxyType):
        pairs = [(_relabel(k, old, new), _relabel(v, old, new)) for k, v in value.items()]
        if all(k2 is k and v2 is v for (k2, v2), (k, v) in zip(pairs, value.items(), strict=True)):
            return value
        return MappingProxyType(dict(pairs)) if isinstance(value, MappingProxyType) else dict(pairs)
    if isinstance(value, list | tuple):
        seq = [_relabel(v, old, new) for v in value]
        if all(a is b for a, b in zip(seq, value, strict=True)):
            return value
        if isinstance(value, list):
            return seq
        return type(value)(*seq) if hasattr(value, "_fields") else type(value)(seq)  # a namedtuple, or a tuple
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changed = {}
        for f in dataclasses.fields(value):
            if f.init:
                old_value = getattr(value, f.name)
                new_value = _relabel(old_value, old, new)
                if new_value is not old_value:
                    changed[f.name] = new_value
        return dataclasses.replace(value, **changed) if changed else value
    return value


def _worker_name() -> str:
    try:
        from dask.distributed import get_worker

        return f"Dask worker {get_worker().address}"
    except (ImportError, ValueError):
        return "the Dask worker"


Stamp = tuple[tuple[str, int, int], ...]
"""What a process sees at a path: each file's name (``""`` for the path itself, relative
names in a bag directory), size and modification time (ns)."""


def _stamp(path: Path) -> Stamp | None:
    """The :data:`Stamp` of ``path`` in this process; None where it sees nothing there (or
    may not look: no permission)."""
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            files = sorted(p for p in path.rglob("*") if p.is_file())
            return tuple((f.relative_to(path).as_posix(), (st := f.stat()).st_size, st.st_mtime_ns) for f in files)
    except OSError:
        return None
    return (("", st.st_size, st.st_mtime_ns),)


def _worker_sees(path: Path, stamp: Stamp | None) -> bool:
    """Whether this worker sees ``path`` as the client does (the same files, sizes and
    modification times). ``stamp`` None: the client sees nothing there; the worker may."""
    return os.path.exists(path) if stamp is None else _stamp(path) == stamp


def _probe(files: Sequence[tuple[Path, Stamp | None]]) -> list[bool]:
    """Run on every worker (``client.run``): which of ``files`` it sees as the client does."""
    return [_worker_sees(p, stamp) for p, stamp in files]


@dataclasses.dataclass(frozen=True)
class _Packed:
    """A log's bytes, sent to a worker that cannot see it: ``name`` (the file's or bag
    directory's), and each file as (its name in the directory, ``""`` for the log itself; bytes)."""

    name: str
    files: tuple[tuple[str, bytes], ...]

    @property
    def nbytes(self) -> int:
        return sum(len(b) for _, b in self.files)


def _pack(path: Path, given: str) -> _Packed:
    """The bytes of the log at ``path`` (a file, or a bag directory), read here to be sent."""
    try:
        if path.is_dir():
            files = tuple((f.relative_to(path).as_posix(), f.read_bytes()) for f in sorted(path.rglob("*")) if f.is_file())
        else:
            files = (("", path.read_bytes()),)
    except OSError as err:
        raise LogError(f"{given}: cannot read to send it to the Dask workers ({err.strerror or err})") from err
    return _Packed(path.name, files)


def _unpack(packed: _Packed, folder: Path) -> Path:
    """Write ``packed`` under ``folder``, by its own name (a log's format goes by its name).
    Nothing is written outside ``folder``: a name or a bag member that would leave it is refused."""
    if packed.name in ("", ".", "..") or "/" in packed.name or "\\" in packed.name:
        raise ValueError(f"a sent log's name {packed.name!r} is not a file name")
    where = folder / packed.name
    root = folder.resolve()
    for rel, data in packed.files:
        f = where / rel if rel else where
        if not f.resolve().is_relative_to(root) or any(part == ".." for part in Path(rel).parts):
            raise ValueError(f"a sent log's member {rel!r} would leave its folder")
        f.parent.mkdir(parents=True, exist_ok=True)
        with open(f, "xb") as fh:  # a fresh folder: never an existing file
            fh.write(data)
    return where


@dataclasses.dataclass(frozen=True)
class _Item:
    """One call of a batch: ``fn(path, *args)`` on the worker, for ``path`` (absolute; or
    ``packed``, its bytes) given as ``given``; ``given`` empty: ``path`` is not a path."""

    path: Any
    given: str = ""
    stamp: Stamp | None = None
    packed: _Packed | None = None

    @property
    def nbytes(self) -> int:
        """The log's size as the client sees it (0 where it sees nothing)."""
        return sum(size for _, size, _ in self.stamp or ())


def _scratch() -> str | None:
    """The worker's own scratch folder (None: the system's temporary folder)."""
    try:
        from dask.distributed import get_worker

        return str(get_worker().local_directory)
    except (ImportError, ValueError, AttributeError):
        return None


def _guarded_remote(fn: Callable[..., T], item: _Item, *args: Any) -> tuple[bool, Any]:
    """:func:`_guarded` on a Dask worker for ``item``: first whether this worker sees the file
    as the client does (a :class:`_Unseen` if not), or the file written from its bytes to a
    scratch folder; errors and results name it as given."""
    import shutil
    import tempfile

    if not item.given:
        return _guarded(fn, item.path, *args)
    folder = None
    try:
        if item.packed is not None:
            try:
                folder = tempfile.mkdtemp(prefix="revtool-sent-", dir=_scratch())
                path = _unpack(item.packed, Path(folder))
            except (OSError, ValueError) as err:
                reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
                return False, LogError(f"{item.given}: {_worker_name()} cannot write the log sent to it ({reason})")
        elif _worker_sees(item.path, item.stamp):
            path = item.path
        else:
            return False, _Unseen(str(item.path), _worker_name())
        ok, value = _guarded(fn, path, *args)
    finally:
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
    if not ok:
        value.args = tuple(_relabel(a, str(path), item.given) for a in value.args)
        return ok, value
    return ok, _relabel(value, str(path), item.given)


def _batch_remote(fn: Callable[..., T], items: Sequence[_Item], *args: Any) -> list[tuple[bool, Any]]:
    """:func:`_guarded_remote` for each of ``items``, one after the other (one Dask task)."""
    return [_guarded_remote(fn, item, *args) for item in items]


@dataclasses.dataclass(frozen=True)
class _Unseen:
    """A worker's answer that it has no file at ``path`` (or not the client's); the client
    sends the bytes, or words the error."""

    path: str
    worker: str


def _dask_paths(paths: Sequence[Any]) -> list[_Item]:
    """Each path as the workers open it (absolute, from this process's working directory),
    as the user gave it (for messages and results) and as this process sees it. Anything
    else passes as it is."""
    out = []
    for p in paths:
        if isinstance(p, str | PurePath):
            path = Path(os.path.abspath(p))  # normalised: no '.' or '..' left (a sent log goes by its last part)
            out.append(_Item(path, os.fspath(Path(p)), _stamp(path)))
        else:
            out.append(_Item(p))
    return out


BATCH_FILES = 16
"""At most this many logs in one Dask task (small logs: the cost of a task, a few ms,
shared by several reads)."""
BATCH_BYTES = 8 << 20
"""A Dask task takes logs until they hold this many bytes (a large log is a task of its own)."""
SEND_WINDOW = 256 << 20
"""At most this many bytes of logs sent to the workers and not yet read back, at a time."""


def _batches(items: Sequence[_Item], n_workers: int) -> list[list[int]]:
    """``items``' indices cut into consecutive batches: about 16 tasks per worker, each at
    most :data:`BATCH_FILES` logs and (unless one log alone) :data:`BATCH_BYTES`."""
    per = max(1, min(BATCH_FILES, -(-len(items) // (16 * max(n_workers, 1)))))
    out: list[list[int]] = []
    size = 0
    for k, item in enumerate(items):
        if not out or len(out[-1]) >= per or (size and size + item.nbytes > BATCH_BYTES):
            out.append([])
            size = 0
        out[-1].append(k)
        size += item.nbytes
    return out


def _mib(n: int) -> str:
    return f"{n / (1 << 20):.2f} MiB"


def _send_note(sent: Sequence[_Item], n_files: int, worker: str = "the workers") -> str:
    """The note for logs sent as bytes (``n_files``: the logs of this call)."""
    more = f" (+{len(sent) - 1} more)" if len(sent) > 1 else ""
    size = _mib(sum(i.nbytes for i in sent))
    if len(sent) == n_files:
        return f"dask: {worker} cannot see {sent[0].given}{more}: the logs were sent to them ({size})"
    return (f"dask: {worker} read {n_files - len(sent)} log(s) from the shared file system; they cannot see "
            f"{sent[0].given}{more}: those were sent to them ({size})")


def _dask(fn: Callable[..., T], paths: Sequence[Any], args: tuple[Any, ...], scheduler: str,
          note: Callable[[str], None]) -> Generator[tuple[bool, Any], None, None]:
    """The calls on the cluster: which logs the workers see is asked first (every worker,
    :func:`_probe`); those some worker does not see as this process does are sent as bytes
    (at most :data:`SEND_WINDOW` at a time), the others go by their absolute paths. A worker
    that joins later and lacks a file answers :class:`_Unseen`, and that file is sent then."""
    items = _dask_paths(paths)
    files = [k for k, item in enumerate(items) if item.given]
    with dask_client(scheduler) as client:
        # A worker that fails to answer is left out: if it gets a log it lacks, it says so then.
        seen = client.run(_probe, [(items[k].path, items[k].stamp) for k in files], on_error="ignore")
        unseen = {k for k, *sees in zip(files, *seen.values(), strict=True) if not all(sees)} if seen else set()
        send = {k for k in unseen if items[k].stamp is not None}  # missing here too: the worker says so
        if files and not seen:
            note("dask: no worker answered whether it sees the logs: they are sent to a worker that says it cannot")
        elif files:
            sent = [items[k] for k in sorted(send)]
            note(_send_note(sent, len(files)) if sent else "dask: the workers read the logs from the shared file system")

        def submit(batch: Sequence[int]) -> tuple[Any, int]:
            """The task for ``batch`` and the bytes it sends."""
            todo = [dataclasses.replace(items[k], packed=_pack(items[k].path, items[k].given)) if k in send
                    else items[k] for k in batch]
            size = sum(i.packed.nbytes for i in todo if i.packed is not None)
            data = client.scatter([todo], hash=False)[0] if size else todo  # the bytes straight to a worker
            return client.submit(_batch_remote, fn, data, *args, pure=False), size

        batches = _batches(items, len(seen))
        tasks: dict[int, tuple[Any, int]] = {b: submit(batch) for b, batch in enumerate(batches)
                                             if not any(k in send for k in batch)}
        queue = [b for b in range(len(batches)) if b not in tasks]  # those that send bytes, in order
        in_flight = 0
        late: list[_Item] = []
        for b, batch in enumerate(batches):  # in input order
            while queue and (queue[0] == b or in_flight < SEND_WINDOW):
                tasks[queue[0]] = submit(batches[queue[0]])
                in_flight += tasks[queue.pop(0)][1]
            future, size = tasks.pop(b)
            results = future.result()
            in_flight -= size
            for k, (ok, value) in zip(batch, results, strict=True):
                if isinstance(value, _Unseen) and items[k].stamp is not None:  # a worker that joined since
                    item = dataclasses.replace(items[k], packed=_pack(items[k].path, items[k].given))
                    ok, value = client.submit(_guarded_remote, fn, client.scatter([item], hash=False)[0], *args,
                                              pure=False).result()
                    late.append(items[k])
                if isinstance(value, _Unseen):  # missing here too: the error a local read gives
                    value = LogError(f"{items[k].given}: no such file or directory")
                yield ok, value
        if late:
            note(f"dask: some workers (started since) cannot see {late[0].given}"
                 f"{f' (+{len(late) - 1} more)' if len(late) > 1 else ''}: it was sent to them ({_mib(sum(i.nbytes for i in late))})")


_notes: contextvars.ContextVar[Callable[[str], None] | None] = contextvars.ContextVar("revtool_parallel_notes", default=None)


@contextlib.contextmanager
def notes_to(sink: Callable[[str], None]) -> Iterator[None]:
    """Within the block, each note of :func:`parallel_map` (how a Dask cluster's workers got
    the logs: from the shared file system, or sent) goes to ``sink`` (one line each)."""
    token = _notes.set(sink)
    try:
        yield
    finally:
        _notes.reset(token)


def parallel_map(fn: Callable[..., T], paths: Sequence[Path | str], *args: Any, workers: int = 1, executor: str = "local",
             scheduler: str | None = None, on_done: Callable[[int, int], None] | None = None,
             on_note: Callable[[str], None] | None = None, each: Callable[[Any], Any] | None = None) -> list[Any]:
    """``[fn(p, *args) for p in paths]``, the files read in parallel (see the module docstring).

    ``workers`` local processes (1: in this process, one file after the other); ``executor``
    ``"dask"`` sends the calls to the cluster at ``scheduler`` instead. ``on_done(k, n)`` is
    called as the k-th result (in input order) arrives; ``on_note(line)`` with how the Dask
    workers got the logs (default: the sink of :func:`notes_to`, if any); ``each(result)``
    replaces each result as it arrives, before the next is taken (e.g. its arrays moved to disk).
    """
    keep = each or (lambda value: value)
    check_workers(workers, executor, scheduler)
    if executor == "local" and (workers == 1 or len(paths) <= 1):
        out = []
        for k, p in enumerate(paths):
            out.append(keep(fn(p, *args)))
            if on_done is not None:
                on_done(k + 1, len(paths))
        return out
    note = on_note or _notes.get() or (lambda line: None)
    results = _dask(fn, paths, args, scheduler or "", note) if executor == "dask" else _local(fn, paths, args, workers)
    out = []
    with contextlib.closing(results):
        for k, (ok, value) in enumerate(results):
            if not ok:
                raise value
            out.append(keep(value))
            if on_done is not None:
                on_done(k + 1, len(paths))
    return out


__all__ = ["BATCH_BYTES", "BATCH_FILES", "EXECUTORS", "SEND_WINDOW", "check_workers", "dask_client", "notes_to", "parallel_map",
           "process_pool"]
