"""Work on many files at once: local worker processes (joblib) or a Dask cluster.

``parallel_map(fn, paths, *args, workers=N)`` calls ``fn(path, *args)`` for every path, in N
local worker processes (joblib's loky backend) or, with ``executor="dask"``, on the workers
of a Dask cluster at ``scheduler`` (``tcp://host:8786``). The Dask workers open the files by
the paths given, so they must see the same filesystem at the same paths (a shared disk, or
a cluster on this machine).

Results come back in input order, whatever order the workers finish in (large ones through
shared memory, :mod:`revtool.shared_results`); when files fail,
the error raised is the first failing file's in input order (as a one-by-one run would
raise it). ``read_steps(paths, workers=N)`` and ``revtool inspect -j N`` use this;
:func:`check_workers` and :func:`dask_client` are the flag checks and the cluster
connection of every command with ``--workers/--executor/--scheduler``.

>>> from revtool.parallel import parallel_map
>>> parallel_map(str, ["a.mcap", "b.mcap"], workers=1)
['a.mcap', 'b.mcap']
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Generator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from revtool.errors import RevtoolError, UsageError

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
    Ctrl-C (:func:`revtool.interrupts.shield_worker_starts`): every revtool pool is made here."""
    from joblib import Parallel

    from revtool.interrupts import shield_worker_starts

    shield_worker_starts()
    return Parallel(n_jobs=n_jobs, return_as=return_as)


def _guarded(fn: Callable[..., T], path: Any, *args: Any, folder: str | None = None) -> tuple[bool, Any]:
    """Run in a worker: a revtool error comes back as a value, so the parent can raise the
    first one in input order (a raised error would abort the pool at whichever came first).
    A large result waits in ``folder`` (:mod:`revtool.shared_results`)."""
    from revtool.shared_results import ship

    try:
        return True, ship(fn(path, *args), folder)
    except RevtoolError as err:
        return False, err


def _local(fn: Callable[..., T], paths: Sequence[Any], args: tuple[Any, ...], workers: int) -> Generator[tuple[bool, Any], None, None]:
    from joblib import delayed

    from revtool.shared_results import receive, results_folder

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


def _dask(fn: Callable[..., T], paths: Sequence[Any], args: tuple[Any, ...], scheduler: str) -> Generator[tuple[bool, Any], None, None]:
    with dask_client(scheduler) as client:
        futures = [client.submit(_guarded, fn, p, *args, pure=False) for p in paths]
        for fut in futures:  # in input order
            yield fut.result()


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
