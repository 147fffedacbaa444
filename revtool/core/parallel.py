"""Work on many files at once: local worker processes (joblib) or a Dask cluster.

``parallel_map(fn, paths, *args, workers=N)`` calls ``fn(path, *args)`` for every path, in N
local worker processes (joblib's loky backend) or, with ``executor="dask"``, on the workers
of a Dask cluster at ``scheduler`` (``tcp://host:8786``). The Dask workers open the files by
their paths, so they must see the same filesystem at the same paths (a shared disk, or a
cluster on this machine). A relative path is made absolute here first (the workers' working
directory is their own), and the results and errors name each file as it was given, as the
local executor's do. A worker that cannot see a file says so in one error naming the file
and the worker (a :class:`~revtool.core.errors.LogError`), before ``fn`` runs.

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
import dataclasses
import os
from collections.abc import Callable, Generator, Sequence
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


def _worker_sees(path: Path) -> bool:
    """Whether this process sees ``path`` (False also where it may not look: no permission)."""
    return os.path.exists(path)


def _guarded_remote(fn: Callable[..., T], path: Path, given: str, *args: Any) -> tuple[bool, Any]:
    """:func:`_guarded` on a Dask worker, for ``path`` (absolute) given as ``given``: first
    whether this worker sees the file at all; errors and results name it as given."""
    if not _worker_sees(path):
        return False, _Unseen(str(path), _worker_name())
    ok, value = _guarded(fn, path, *args)
    if not ok:
        value.args = tuple(_relabel(a, str(path), given) for a in value.args)
        return ok, value
    return ok, _relabel(value, str(path), given)


@dataclasses.dataclass(frozen=True)
class _Unseen:
    """A worker's answer that it has no file at ``path``; the client words the error."""

    path: str
    worker: str


def _dask_paths(paths: Sequence[Any]) -> list[tuple[Any, str]]:
    """Each path as the workers open it (absolute, from this process's working directory) and
    as the user gave it (for messages and results). Anything else passes as it is."""
    out = []
    for p in paths:
        if isinstance(p, str | PurePath):
            given = os.fspath(Path(p))
            out.append((Path(p).absolute(), given))
        else:
            out.append((p, ""))
    return out


def _dask(fn: Callable[..., T], paths: Sequence[Any], args: tuple[Any, ...], scheduler: str) -> Generator[tuple[bool, Any], None, None]:
    resolved = _dask_paths(paths)
    with dask_client(scheduler) as client:
        futures = [client.submit(_guarded_remote, fn, p, given, *args, pure=False) if given
                   else client.submit(_guarded, fn, p, *args, pure=False) for p, given in resolved]
        for fut, (_, given) in zip(futures, resolved, strict=True):  # in input order
            ok, value = fut.result()
            if isinstance(value, _Unseen):
                value = _unseen_error(given, value)
            yield ok, value


def _unseen_error(given: str, unseen: _Unseen) -> LogError:
    """A file a worker has no such path for: missing everywhere (the error a local read
    gives), or here but not there (the workers do not share this filesystem)."""
    if not os.path.lexists(unseen.path):
        return LogError(f"{given}: no such file or directory")
    return LogError(f"{given}: {unseen.worker} cannot see this file (no {unseen.path} there): "
                    "--executor dask needs the logs on a filesystem the workers share, at the same path")


def parallel_map(fn: Callable[..., T], paths: Sequence[Path | str], *args: Any, workers: int = 1, executor: str = "local",
             scheduler: str | None = None, on_done: Callable[[int, int], None] | None = None) -> list[T]:
    """``[fn(p, *args) for p in paths]``, the files read in parallel (see the module docstring).

    ``workers`` local processes (1: in this process, one file after the other); ``executor``
    ``"dask"`` sends the calls to the cluster at ``scheduler`` instead. ``on_done(k, n)`` is
    called as the k-th result (in input order) arrives.
    """
    check_workers(workers, executor, scheduler)
    if executor == "local" and (workers == 1 or len(paths) <= 1):
        out = []
        for k, p in enumerate(paths):
            out.append(fn(p, *args))
            if on_done is not None:
                on_done(k + 1, len(paths))
        return out
    results = _dask(fn, paths, args, scheduler or "") if executor == "dask" else _local(fn, paths, args, workers)
    out = []
    with contextlib.closing(results):
        for k, (ok, value) in enumerate(results):
            if not ok:
                raise value
            out.append(value)
            if on_done is not None:
                on_done(k + 1, len(paths))
    return out


__all__ = ["EXECUTORS", "check_workers", "dask_client", "parallel_map", "process_pool"]
