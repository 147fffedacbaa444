"""Collecting simulator logs: the runs to make (jobs, recipes) and making them.

:func:`plan_jobs` turns a scenario/pattern/steps/seed/runs request or a dataset recipe
(``datasets/recipes/*.toml``) into :class:`Job` records, one per output file;
:func:`collect` runs them serially, in local worker processes (joblib) or on a Dask cluster,
and returns a :class:`CollectResult` whose :meth:`~CollectResult.summary` is the
``revtool collect --json`` summary. ``revtool collect`` is a thin skin over these two calls.

>>> from pathlib import Path
>>> jobs = plan_jobs(Path("runs"), scenario="khepera-triangle-v1", pattern="pairs", steps=10,
...                  seed=1, runs=2, recipe=None, model=None)
>>> [j.path.name for j in jobs]
['khepera-triangle-v1-pairs-s1.mcap', 'khepera-triangle-v1-pairs-s2.mcap']
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from revtool.core.errors import RevtoolError, UsageError

ProgressCallback = Callable[[int, int], None]
RunProgress = Callable[[int, "Job"], AbstractContextManager[ProgressCallback]]
"""``run_progress(k, job)`` opens the progress display of serial run ``k`` (a context manager
yielding an ``on_progress(done, total)`` callback)."""

CHECKOUT_RECIPES = Path(__file__).resolve().parents[1] / "datasets" / "recipes"


@dataclass(frozen=True)
class Job:
    """One run: what to simulate and where its file goes."""

    scenario: str
    pattern: str
    steps: int
    seed: int
    path: Path
    noise: dict[str, float] = field(default_factory=dict)
    model: str | None = None
    style: str = "revtool"
    bumper: bool = True
    state_type: str = "laserscan"  # the state's message (sim_logger.mcap_log.STATE_TYPES)


def recipe_dirs() -> list[Path]:
    """Where ``--recipe NAME`` is looked up: ./datasets/recipes, the checkout's, the installed copy."""
    dirs = [Path.cwd() / "datasets" / "recipes", CHECKOUT_RECIPES, Path(sys.prefix) / "share" / "revtool" / "recipes"]
    out: list[Path] = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in [o.resolve() for o in out]:
            out.append(d)
    return out


def available_recipes() -> list[str]:
    return sorted({p.stem for d in recipe_dirs() for p in d.glob("*.toml")})


def resolve_recipe(name: str) -> Path:
    """A recipe file from a name (``fig4.4-khepera-pairs``) or a path."""
    p = Path(name)
    if name.endswith(".toml") or p.exists():
        if not p.is_file():
            raise RevtoolError(f"{p}: no such recipe file")
        return p
    for d in recipe_dirs():
        cand = d / f"{name}.toml"
        if cand.is_file():
            return cand
    avail = available_recipes()
    where = ", ".join(str(d) for d in recipe_dirs()) or "no datasets/recipes folder found"
    raise RevtoolError(
        f"unknown recipe {name!r} (available: {', '.join(avail) if avail else 'none'}; searched {where}; "
        "or give a path to a recipe .toml)"
    )


def _written_through(path: Path) -> bool:
    """An existing character device, FIFO or descriptor (``-o /dev/null``, ``-o /dev/stdout``):
    one run's file, written through (revtool/core/outputs.py rule 6)."""
    from revtool.core.publish import THROUGH, target_kind

    try:
        return target_kind(path) == THROUGH
    except OSError:
        return False


def plan_jobs(
    output: Path,
    *,
    scenario: str | None,
    pattern: str,
    steps: int | None,
    seed: int | None,
    runs: int | None,
    recipe: str | None,
    model: Path | None,
    style: str = "revtool",
    bumper: bool | None = None,
    size_limit: int | None = None,
    state_type: str = "laserscan",
) -> list[Job]:
    """The runs to make and their output paths (see the command's help for the naming).

    The expected size is checked from the numbers (runs x steps per scenario) before any
    job is made, as :func:`check_size` does (``size_limit``: ``None`` checks the free space
    only): a request for 10^8 runs is refused at once, not after building its job list.
    """
    from sim_logger import load_scenario
    from sim_logger.patterns import PATTERNS
    from sim_logger.recipes import load_recipe
    from sim_logger.robot_style import STYLE_PATTERNS
    from sim_logger.run import STYLES, estimated_bytes

    if style not in STYLES:
        raise UsageError(f"--style: choose {' or '.join(STYLES)}, got {style!r}")
    if bumper is not None and style != "robot":
        raise UsageError("--bumper/--no-bumper is for --style robot (revtool logs have no bumper topic)")
    from sim_logger.mcap_log import STATE_TYPES

    if state_type not in STATE_TYPES:
        raise UsageError(f"--state-type: choose {' or '.join(STATE_TYPES)}, got {state_type!r}")
    if state_type != "laserscan" and style == "robot":
        raise UsageError(f"--state-type {state_type} is for --style revtool: a robot-style log has no run info topic, "
                         "which is where a reader finds the cloud's bins")
    if runs is not None and runs < 1:
        raise UsageError(f"--runs: must be >= 1, got {runs}")
    if steps is not None and steps < 1:
        raise UsageError(f"--steps: must be a positive integer, got {steps}")
    if seed is not None and seed < 0:
        raise UsageError(f"--seed: must be >= 0, got {seed}")
    from revtool.core.outputs import check_name_length

    check_name_length(output)  # before output.is_dir(), which a name too long makes fail
    jobs: list[Job] = []
    if recipe is not None:
        if scenario is not None:
            raise UsageError("--recipe and --scenario are exclusive (the recipe names its scenario)")
        rec = load_recipe(resolve_recipe(recipe))
        if output.suffix == ".mcap":
            raise UsageError(f"-o {output}: with --recipe, -o is a directory")
        for part in rec.parts:
            load_scenario(part.scenario)  # fail early, naming the file/field
        sized = [(runs if runs is not None else part.runs, steps if steps is not None else part.steps, part.scenario)
                 for part in rec.parts]
        _check_bytes(sum(n * estimated_bytes(sc, k, style) for n, k, sc in sized), sum(n for n, _, _ in sized),
                     max((k for _, k, _ in sized), default=0), output, limit=size_limit)
        for part in rec.parts:
            n_runs = runs if runs is not None else part.runs
            s0 = seed if seed is not None else part.seed
            for r in range(n_runs):
                jobs.append(Job(part.scenario, part.pattern, steps if steps is not None else part.steps, s0 + r,
                                output / part.filename(s0 + r), dict(part.noise),
                                str(model) if model is not None else part.model, style, bumper is not False))
    else:
        if scenario is None:
            raise UsageError("--scenario (or --recipe) is required")
        if steps is None:
            raise UsageError("--steps is required (or use --recipe)")
        sc = load_scenario(scenario)
        valid = STYLE_PATTERNS if style == "robot" else PATTERNS
        if pattern not in valid:
            from sim_logger.errors import PatternError

            raise PatternError(f"unknown pattern {pattern!r} (valid{' with --style robot' if style == 'robot' else ''}: {', '.join(valid)})")
        n_runs = runs if runs is not None else 1
        s0 = seed if seed is not None else 0
        _check_bytes(n_runs * estimated_bytes(sc, steps, style), n_runs, steps, output, limit=size_limit)
        single = n_runs == 1 and not output.is_dir() and (output.suffix == ".mcap" or _written_through(output))
        for r in range(n_runs):
            path = output if single else output / f"{sc.id}-{pattern}-s{s0 + r}.mcap"
            jobs.append(Job(scenario, pattern, steps, s0 + r, path, {}, str(model) if model is not None else None,
                            style, bumper is not False))
    if state_type != "laserscan":
        from dataclasses import replace

        jobs = [replace(j, state_type=state_type) for j in jobs]
    if any(j.pattern == "model-pairs" and j.model is None for j in jobs):
        raise UsageError("--pattern model-pairs needs --model FILE (a revtool reversibility model)")
    paths = [j.path for j in jobs]
    if len(set(paths)) != len(paths):
        raise UsageError("two runs would write the same file; give each part a distinct name or seed")
    return jobs


#: Above this many bytes (all runs of one command together), ``revtool collect`` asks for --yes.
SIZE_LIMIT = 2 << 30


def _human(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"


def check_size(jobs: list[Job], *, limit: int | None) -> int:
    """The expected size of the logs in bytes; refuse above ``limit`` (``None``: no limit),
    and always when it exceeds the free space where they go."""
    from sim_logger.run import estimated_bytes

    per: dict[tuple[str, int, str], int] = {}  # estimated once per kind of run, not once per run
    for j in jobs:
        key = (j.scenario, j.steps, j.style)
        if key not in per:
            per[key] = estimated_bytes(j.scenario, j.steps, j.style)
    total = sum(per[(j.scenario, j.steps, j.style)] for j in jobs)
    return _check_bytes(total, len(jobs), max(j.steps for j in jobs), jobs[0].path.parent, limit=limit)


def _check_bytes(total: int, runs: int, steps: int, folder: Path, *, limit: int | None) -> int:
    """:func:`check_size` from the numbers alone (``runs`` runs of up to ``steps`` steps into ``folder``)."""
    import shutil

    from revtool.core.outputs import nearest_existing

    where = nearest_existing(folder)
    free = shutil.disk_usage(where).free if where.is_dir() else None
    size = f"about {_human(total)} for {runs} run(s) of {steps} steps"
    if free is not None and total > free:
        raise RevtoolError(f"--steps: the logs would take {size}, more than the {_human(free)} free in {where}")
    if limit is not None and total > limit:
        raise UsageError(f"--steps: the logs would take {size} (over {_human(limit)}); add --yes to write them")
    return total


_STOP = [False]
_RAISE = [True]  # False while this process simulates: its progress ticks check _STOP


def _check_stop() -> None:
    if _STOP[0]:
        raise KeyboardInterrupt


@contextlib.contextmanager
def _interruptible() -> Iterator[None]:
    """SIGTERM behaves like Ctrl-C, so completed runs stay and partial files go.

    The handler also sets a flag checked at every progress tick: an interrupt that lands
    inside a pymunk (cffi) callback is swallowed there, the flag is not.
    """

    def handler(signum: int, frame: Any) -> None:
        from revtool.core.interrupts import stopping

        stopping()
        _STOP[0] = True
        if _RAISE[0]:  # not inside the simulator: stop right away
            raise KeyboardInterrupt

    _STOP[0] = False
    _RAISE[0] = True
    try:
        old = {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _no_progress(k: int, job: Job) -> AbstractContextManager[ProgressCallback]:
    return contextlib.nullcontext(lambda done, total: None)


def _style_kwargs(j: Job) -> dict[str, Any]:
    """The recording style (and the state's message type) of a job, as :func:`sim_logger.run.run` takes it."""
    kw: dict[str, Any] = {"state_type": j.state_type} if j.state_type != "laserscan" else {}
    if j.style != "robot":
        return kw
    from sim_logger.robot_style import RobotStyle

    return {**kw, "style": "robot", "robot_style": RobotStyle(bumper=j.bumper)}


def _summary(s: Any, final: dict[str, Path]) -> dict[str, Any]:
    """A run's summary naming its final file (a run written through wrote its staged file)."""
    d: dict[str, Any] = s.to_dict()
    d["path"] = str(final.get(d["path"], d["path"]))
    return d


def _run_local(jobs: list[Job], parts: dict[Path, Path], staged: dict[Path, Path], workers: int, force: bool,
               run_progress: RunProgress) -> Iterator[dict[str, Any]]:
    """``parts``: the temporary each run publishes onto its file; ``staged``: for a file written
    through (a device, FIFO, /dev/stdout), the staged file the run writes instead (Outputs copies it)."""
    from sim_logger.run import run

    final = {str(staged[j.path]): j.path for j in jobs if j.path in staged}
    if workers <= 1 or len(jobs) == 1:
        for k, j in enumerate(jobs):
            with run_progress(k, j) as cb:

                def tick(done: int, total: int, cb: ProgressCallback = cb) -> None:
                    cb(done, total)
                    _check_stop()

                _RAISE[0] = False
                try:
                    s = run(j.scenario, j.pattern, j.steps, j.seed, staged.get(j.path, j.path), model=j.model,
                            noise=j.noise or None, force=force, on_progress=tick, part_path=parts.get(j.path),
                            **_style_kwargs(j))
                finally:
                    _RAISE[0] = True
                _check_stop()
            yield _summary(s, final)
        return
    from joblib import delayed

    from revtool.core.parallel import process_pool

    par = process_pool(min(workers, len(jobs)), return_as="generator_unordered")
    calls = (delayed(run)(j.scenario, j.pattern, j.steps, j.seed, staged.get(j.path, j.path), model=j.model,
                          noise=j.noise or None, force=force, part_path=parts.get(j.path), **_style_kwargs(j))
             for j in jobs)
    for s in par(calls):
        yield _summary(s, final)


def _run_dask(jobs: list[Job], parts: dict[Path, Path], staged: dict[Path, Path], scheduler: str, force: bool,
              on_workers: Callable[[int], None]) -> Iterator[dict[str, Any]]:
    """Runs on a dask cluster. The workers get contents, not paths (their working directory
    and files are not this machine's): the loaded scenario and the model's bytes; they
    return the log's bytes, which this machine writes (no shared filesystem needed)."""
    from revtool.core.parallel import dask_client

    client = dask_client(scheduler)
    from dask.distributed import as_completed

    from revtool.core.outputs import publish_file
    from sim_logger import load_scenario
    from sim_logger.patterns import ModelBytes
    from sim_logger.run import run_bytes

    try:
        on_workers(len(client.scheduler_info().get("workers", {})))
        scenarios = {j.scenario: load_scenario(j.scenario) for j in jobs}
        models = {j.model: ModelBytes.read(j.model) for j in jobs if j.model is not None}
        futures = {client.submit(run_bytes, scenarios[j.scenario], j.pattern, j.steps, j.seed,
                                 model=models[j.model] if j.model is not None else None,
                                 noise=j.noise or None, pure=False, **_style_kwargs(j)): j for j in jobs}
        for fut in as_completed(futures):  # type: ignore[no-untyped-call]  # dask.distributed is unannotated
            j = futures[fut]
            summary, data = fut.result()
            if j.path in staged:  # written through at commit
                staged[j.path].write_bytes(data)
            else:
                parts[j.path].write_bytes(data)
                publish_file(parts[j.path], j.path, force=force)
            d = summary.to_dict()
            d["path"] = str(j.path)
            yield d
    finally:
        client.close()


@dataclass(frozen=True)
class CollectResult:
    """What :func:`collect` made: one summary per run, in the jobs' order."""

    runs: tuple[dict[str, Any], ...]
    seconds: float
    executor: str
    workers: int

    def summary(self) -> dict[str, Any]:
        """The ``revtool collect --json`` summary."""
        total_steps = sum(d["steps"] for d in self.runs)
        total_coll = sum(d["collisions"] for d in self.runs)
        return {
            "files": [d["path"] for d in self.runs],
            "runs": len(self.runs),
            "steps": total_steps,
            "collisions": total_coll,
            "collision_rate": total_coll / total_steps if total_steps else 0.0,
            "seconds": self.seconds,
            "executor": self.executor,
            "workers": self.workers,
            "per_run": list(self.runs),
        }


def check_executor(executor: str, scheduler: str | None, workers: int) -> None:
    """Reject inconsistent executor options (``--executor``, ``--scheduler``, ``--workers``)."""
    from revtool.core.parallel import check_workers

    check_workers(workers, executor, scheduler)


def collect(
    jobs: list[Job],
    *,
    workers: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    force: bool = False,
    run_progress: RunProgress | None = None,
    on_run: Callable[[dict[str, Any]], None] | None = None,
    inputs: Sequence[Path | str | None] = (),
    size_limit: int | None = None,
    into: Path | None = None,
) -> CollectResult:
    """Make every job's file; ``on_run(summary)`` is called as each run completes.

    Serial runs report their steps through ``run_progress`` (see :data:`RunProgress`). The
    files go through :class:`revtool.core.outputs.Outputs`: checked before any run (never one of
    ``inputs`` — scenario, recipe, model files), claimed for the whole collection, written
    under unique temporaries; the expected size is checked first (:func:`check_size`).
    Interrupted (Ctrl-C or SIGTERM): completed files stay, the workers are stopped, the
    temporaries of the others are removed, and KeyboardInterrupt propagates. ``into``: the
    folder the jobs' files are named into (``-o DIR``): it gets revtool's mark, and ``force``
    never replaces a foreign file there. A job's file that is an existing character device
    or FIFO (``-o /dev/null``) is written through when the collection ends. A folder
    (``into``) also gets ``foxglove-layout.json``, the Foxglove layout for the logs
    (:mod:`sim_logger.foxglove`).
    """
    from revtool.core.outputs import Outputs
    from sim_logger.foxglove import LAYOUT_NAME, layout_bytes

    check_executor(executor, scheduler, workers)
    t0 = time.perf_counter()
    paths = [j.path for j in jobs]
    # A folder of logs gets the Foxglove layout for them beside (sim_logger.foxglove), unless
    # one is there already (an earlier collect's, or the user's own: never replaced).
    layout = into / LAYOUT_NAME if into is not None and not os.path.lexists(into / LAYOUT_NAME) else None
    outs = Outputs("collect", files=[] if into is not None else paths,
                   into={into: [*paths, *([layout] if layout else [])]} if into is not None else None,
                   inputs=[*inputs, *(j.model for j in jobs)], force=force)
    check_size(jobs, limit=size_limit)
    done: list[dict[str, Any]] = []
    n_workers = [workers]

    def on_workers(n: int) -> None:
        n_workers[0] = n

    with outs, _interruptible():
        if layout is not None:
            outs.file(layout).write_bytes(layout_bytes())
        staged = {j.path: outs.file(j.path) for j in jobs if outs.writes_through(j.path)}
        parts = {j.path: outs.part(j.path) for j in jobs if j.path not in staged}
        it = (_run_dask(jobs, parts, staged, scheduler or "", force, on_workers) if executor == "dask"
              else _run_local(jobs, parts, staged, workers, force, run_progress or _no_progress))
        for d in it:
            _check_stop()
            done.append(d)
            if on_run is not None:
                on_run(d)
    order = {str(j.path): k for k, j in enumerate(jobs)}
    done.sort(key=lambda d: order.get(d["path"], 0))
    return CollectResult(tuple(done), time.perf_counter() - t0, executor, n_workers[0])


__all__ = ["CHECKOUT_RECIPES", "SIZE_LIMIT", "CollectResult", "Job", "RunProgress", "available_recipes", "check_executor",
           "check_size", "collect", "plan_jobs", "recipe_dirs", "resolve_recipe"]
