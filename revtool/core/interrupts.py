"""Interrupts: SIGTERM behaves like Ctrl-C, worker processes die with the command.

Every revtool command is stopped the same way (docs/reliability.md): SIGINT (Ctrl-C) and
SIGTERM both raise :class:`KeyboardInterrupt` in the main thread, so ``finally`` blocks and
:class:`revtool.core.outputs.Outputs` remove temporaries, and the CLI prints
``error: interrupted`` and exits 130. joblib's process pool (loky) keeps idle workers for
reuse; :func:`stop_workers` kills them so no child outlives an interrupted command, and
:func:`shield_worker_starts` starts them deaf to Ctrl-C, which only the command handles.

This module imports only small standard-library modules: ``revtool.cli`` installs
:func:`exit_while_importing` as its very first statement, before the heavy imports.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

TYPE_CHECKING = False  # not typing's: importing typing costs tens of ms before the handler is in
if TYPE_CHECKING:
    from collections.abc import Callable, Iterator
    from types import FrameType
    from typing import Any

    Handlers = dict[int, Any]  # signal number -> previous handler

#: The exit code of an interrupted command (SIGINT or SIGTERM), as a shell reports Ctrl-C.
EXIT_INTERRUPTED = 130
SIGNALS = (signal.SIGINT, signal.SIGTERM)

_previous_thread_hook = threading.excepthook
_stop_requested = [False]  # a stop signal arrived during this command run
_in_command = [False]  # inside handled(): a command run by the CLI


def _quiet_thread_errors(args: Any) -> None:
    """While a command is being stopped, helper threads (loky's queue manager) that die with
    their killed workers stay silent: the one ``error: interrupted`` line says it all."""


def stopping() -> None:
    """Mark the process as being stopped: errors of dying helper threads are not printed."""
    _stop_requested[0] = True
    threading.excepthook = _quiet_thread_errors


def stop_requested() -> bool:
    """A stop signal arrived during this command run: whatever fails after it (a thread joined
    while it started, a killed worker's error) is a consequence of the interrupt, not a bug."""
    return _stop_requested[0]


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    stopping()
    raise KeyboardInterrupt


def _exit_interrupted(signum: int, frame: FrameType | None) -> None:
    os.write(2, b"error: interrupted\n")
    os._exit(EXIT_INTERRUPTED)


def _exit_quietly(signum: int, frame: FrameType | None) -> None:
    os._exit(EXIT_INTERRUPTED)


def check_stop() -> None:
    """Raise KeyboardInterrupt (in the main thread) if a stop signal arrived during this command run.

    The handler raises KeyboardInterrupt where the main thread is; when that is inside a
    callback from C (pymunk's contact callback, through cffi) the exception is swallowed
    there, but the flag :func:`stopping` set stays: progress ticks and the output commit
    call this, so a swallowed interrupt still stops the command, and nothing is committed.
    Only inside :func:`handled` (a command run): library callers keep Python's semantics.
    """
    if _in_command[0] and _stop_requested[0] and threading.current_thread() is threading.main_thread():
        raise KeyboardInterrupt


def exit_on_signal(*, message: bool) -> None:
    """For the rest of the process, once a command has ended (its exit code known, the
    interpreter exiting): SIGINT/SIGTERM exit 130 at once, writing ``error: interrupted``
    when ``message`` (no error line was written yet) — never a death by the signal without a word."""
    _install(_exit_interrupted if message else _exit_quietly)


PAUSE_AT = "REVTOOL_PAUSE_AT"
"""Environment hook for the interrupt tests: ``REVTOOL_PAUSE_AT=NAME`` with ``REVTOOL_PAUSE_DIR=DIR``
makes :func:`pause_point` ``NAME`` create ``DIR/NAME`` and wait there up to 30 s for a signal."""


def pause_point(name: str) -> None:
    """A named point of a command run where the interrupt tests send their signal (see :data:`PAUSE_AT`).

    With ``REVTOOL_PAUSE_SWALLOW=1`` an interrupt raised while waiting is swallowed, as a C
    callback swallows it. Costs one environment lookup when the hook is not set.
    """
    if os.environ.get(PAUSE_AT) != name:
        return
    import time

    folder = os.environ.get("REVTOOL_PAUSE_DIR", ".")
    with open(os.path.join(folder, name), "w", encoding="utf-8") as f:
        f.write(f"{os.getpid()}\n")
    try:
        end = time.monotonic() + 30.0
        while time.monotonic() < end and not _stop_requested[0]:  # a held signal ends the wait too
            time.sleep(0.01)
    except KeyboardInterrupt:
        if os.environ.get("REVTOOL_PAUSE_SWALLOW") != "1":
            raise


def _install(handler: Any) -> Handlers:
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.signal(sig, handler) for sig in SIGNALS}


def restore(previous: Handlers) -> None:
    """Put back the handlers returned by :func:`exit_while_importing` or :func:`install_handlers`."""
    for sig, handler in previous.items():
        signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


def exit_while_importing() -> Handlers:
    """While the CLI's modules load (nothing written yet): a signal exits 130 at once, no traceback.

    Returns the previous handlers for :func:`restore`.
    """
    return _install(_exit_interrupted)


def install_handlers() -> Handlers:
    """SIGINT and SIGTERM raise KeyboardInterrupt (a no-op outside the main thread); returns
    the previous handlers."""
    return _install(_raise_interrupt)


@contextmanager
def handled(*, then_exit: Callable[[], bool] | None = None) -> Iterator[None]:
    """:func:`install_handlers` for the duration of a block (one command run).

    ``then_exit``: the process ends after the block (the console script): instead of the
    previous handlers, :func:`exit_on_signal` is put in place, with ``message=then_exit()``,
    so no signal in between finds Python's default handlers (a death by SIGINT, no line).
    """
    previous = install_handlers()
    _stop_requested[0] = False
    _in_command[0] = True
    try:
        yield
    finally:
        _in_command[0] = False
        if then_exit is not None:
            exit_on_signal(message=then_exit())
        else:
            restore(previous)
        threading.excepthook = _previous_thread_hook
        _stop_requested[0] = False


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT/SIGTERM back for a short critical section (renaming finished outputs).

    A signal that arrives meanwhile is remembered and raised as KeyboardInterrupt when the
    block ends (also when the block failed: the interrupt replaces its error), so a set of outputs is either all in
    place or all removed, never half-renamed. Python runs signal handlers in the main
    thread whichever thread the signal hits, so swapping the handlers is enough.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        stopping()  # known at once (check_stop after the block, a pause point), raised at the end
        pending.append(signum)

    old = {sig: signal.signal(sig, hold) for sig in SIGNALS}
    try:
        yield
    except Exception as err:
        if pending:  # the interrupt that arrived meanwhile wins over the failure: never lost
            stopping()
            raise KeyboardInterrupt from err
        raise
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if pending:
        stopping()
        raise KeyboardInterrupt


_LOKY_FORK_EXEC = "joblib.externals.loky.backend.fork_exec"


def _spawn_without_sigint(fork_exec: Any) -> Any:
    def spawn(*args: Any, **kwargs: Any) -> Any:
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            return fork_exec(*args, **kwargs)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)

    spawn.revtool_shielded = True  # type: ignore[attr-defined]
    return spawn


def shield_worker_starts() -> None:
    """Start joblib's loky workers with SIGINT blocked (idempotent; call before a pool starts).

    Ctrl-C in a terminal reaches the whole process group. A worker whose interpreter is
    still starting when it arrives dies in its start-up with a "Fatal Python error" and a
    traceback on the command's stderr. loky spawns each worker with fork and exec from
    whichever thread needs one; the calling thread now blocks SIGINT around that call, the
    worker inherits the mask through exec, and nothing in a worker unblocks it. So only the
    command sees Ctrl-C: it stops and kills the workers (:func:`stop_workers`). SIGTERM keeps
    its default action in the workers. A loky without this function is left as it is.
    """
    import importlib

    try:
        mod = importlib.import_module(_LOKY_FORK_EXEC)
    except ImportError:
        return
    fork_exec = getattr(mod, "fork_exec", None)
    if fork_exec is not None and not getattr(fork_exec, "revtool_shielded", False):
        mod.fork_exec = _spawn_without_sigint(fork_exec)  # type: ignore[attr-defined]


def stop_workers() -> None:
    """Kill joblib's reusable loky workers (if any were started); they hold no results we keep."""
    mod = sys.modules.get("joblib.externals.loky.reusable_executor")
    executor = getattr(mod, "_executor", None) if mod is not None else None
    if executor is None:
        return
    try:
        if hasattr(executor, "terminate"):  # joblib's memmapping executor: also removes its /dev/shm folders
            executor.terminate(kill_workers=True)
        else:
            executor.shutdown(wait=True, kill_workers=True)
    except Exception:  # already stopping; the workers are killed either way
        pass


__all__ = ["EXIT_INTERRUPTED", "PAUSE_AT", "check_stop", "deferred", "exit_on_signal", "exit_while_importing", "handled",
           "install_handlers", "pause_point", "restore", "shield_worker_starts", "stop_requested", "stop_workers", "stopping"]
