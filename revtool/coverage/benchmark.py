"""The area-coverage benchmark: runs × governors, in parallel, seeded (thesis §4.2, Fig. 4.12).

Run ``i`` of every governor uses the same object placement (uniform in the area, drawn from
``numpy.random.default_rng(seed)``, clear of the robot's start) and the same simulator
seed (``seed * 1000 + i``), so the governors are compared pairwise on identical rooms.
Each (governor, run) is one joblib task; results are identical for any ``workers``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from revtool.coverage.episode import EpisodeResult, run_episode
from revtool.coverage.errors import CoverageError
from revtool.coverage.governors import (
    GOVERNORS,
    THESIS_GOVERNORS,
    Governor,
    NoSafety,
    ObstacleAvoidance,
    Reversibility,
    check_governor,
)
from revtool.coverage.metrics import summarize
from revtool.coverage.planner import PLANNERS, make_planner
from revtool.coverage.setup import (
    DEFAULT_SCENARIO,
    CoverageSetup,
    coverage_setup,
    random_object_position,
)
from revtool.coverage.undo import UNDO_MODES

WORLDS = ("sim", "kinematic", "model")

# Thesis Fig. 4.12 / §4.2 (simulated and real, 5 runs per mode), as stated in the text.
THESIS = {
    "no-safety": {"cells": "80/80", "object": "moved 1.5–1.9 m", "time": "fastest (reference)"},
    "obstacle-avoidance": {"cells": "76–79", "object": "≈ not moved", "time": "≥ 50 % slower"},
    "reversibility": {"cells": "80/80", "object": "back near its start", "time": "3–10 % slower"},
    "model-free": {"cells": "—", "object": "—", "time": "— (not in the thesis)"},
}


@dataclass(frozen=True)
class BenchmarkConfig:
    governors: tuple[str, ...] = THESIS_GOVERNORS
    runs: int = 5
    seed: int = 0
    workers: int = 1
    world: str = "sim"
    scenario: str = DEFAULT_SCENARIO
    cycle_table: Path | None = None
    model: Path | None = None
    patience: int = 30
    max_actions: int = 2000
    # The reversibility governor (issue 17; the thesis' semantics in brackets):
    undo: str = "closed"  # post-actions re-planned from the observed object ["open": executed as given]
    contact: str = "fitted"  # the RMM's push model fitted to logged pushes ["motion"; also "centres"]
    accept: float = 0.8  # share of the noisy outcomes a cycle must return in [0: any one of them]
    # The planner: "detour" (keep-out hints, detours at once) | "retry" (the thesis' robot).
    planner: str = "detour"

    def validate(self) -> None:
        if not self.governors:
            raise CoverageError("--governor: no governor given")
        for g in self.governors:
            check_governor(g)
        if self.runs < 1:
            raise CoverageError(f"--runs: must be at least 1, got {self.runs}")
        if self.workers < 1:
            raise CoverageError(f"--workers: must be at least 1, got {self.workers}")
        if self.world not in WORLDS:
            raise CoverageError(f"--world: unknown world {self.world!r} (choose from {', '.join(WORLDS)})")
        if self.patience < 1 or self.max_actions < 1:
            raise CoverageError("patience and max_actions must be at least 1")
        if self.undo not in UNDO_MODES:
            raise CoverageError(f"--undo: unknown mode {self.undo!r} (choose from {', '.join(UNDO_MODES)})")
        if self.contact not in CONTACTS:
            raise CoverageError(f"--contact: unknown contact model {self.contact!r} (choose from {', '.join(CONTACTS)})")
        if not 0.0 <= self.accept <= 1.0:
            raise CoverageError(f"--accept: must be 'any' or a share in [0, 1], got {self.accept}")
        if self.planner not in PLANNERS:
            raise CoverageError(f"--planner: unknown planner {self.planner!r} (choose from {', '.join(PLANNERS)})")

    def to_dict(self) -> dict[str, Any]:
        return {
            "governors": list(self.governors),
            "runs": self.runs,
            "seed": self.seed,
            "workers": self.workers,
            "world": self.world,
            "scenario": self.scenario,
            "cycle_table": str(self.cycle_table) if self.cycle_table else None,
            "model": str(self.model) if self.model else None,
            "patience": self.patience,
            "max_actions": self.max_actions,
            "undo": self.undo,
            "contact": self.contact,
            "accept": self.accept,
            "planner": self.planner,
        }


@dataclass
class RunOutput:
    """What a worker sends back: the metrics and the arrays the plots need."""

    governor: str
    run: int
    metrics: dict[str, Any]
    path: np.ndarray
    objects: np.ndarray
    covered: np.ndarray
    skipped: np.ndarray
    log: str | None = None


@dataclass
class BenchmarkResult:
    config: BenchmarkConfig
    setup: CoverageSetup
    runs: dict[str, list[RunOutput]] = field(default_factory=dict)
    wall_s: float = 0.0
    learned_model: Path | None = None
    built_cycle_table: Path | None = None
    contact_fit: dict[str, Any] | None = None  # the fitted push model and its held-out errors (JSON-able)
    timings: dict[str, float] = field(default_factory=dict)  # seconds: cycle_table_s, model_free_learn_s, runs_s

    def metrics(self) -> dict[str, list[dict[str, Any]]]:
        return {g: [r.metrics for r in rs] for g, rs in self.runs.items()}

    def summary(self) -> dict[str, dict[str, dict[str, float]]]:
        """Per governor: mean/sd/min/max of each metric, and time relative to no-safety."""
        out: dict[str, dict[str, dict[str, float]]] = {}
        base = None
        if "no-safety" in self.runs:
            base = {r.run: r.metrics["navigation_time_s"] for r in self.runs["no-safety"]}
        for g, rs in self.runs.items():
            s = {k: summarize(np.array([r.metrics[k] for r in rs], dtype=np.float64)) for k in ("cells_covered", "object_displacement_m", "navigation_time_s", "actions", "denied", "post_actions", "undo_events", "undo_residual_mean_m")}
            if base is not None:
                rel = np.array([r.metrics["navigation_time_s"] / base[r.run] - 1.0 for r in rs if base.get(r.run)])
                if rel.size:
                    s["time_vs_no_safety"] = summarize(rel)
            out[g] = s
        return out


CONTACTS = ("fitted", "motion", "centres")
# The data acquisition for the fitted contact model is its own phase (thesis §4.2: acquisition,
# processing, then the test runs), seeded apart from the runs: every --seed gets the same RMM
# world model and the same cycle table (reusable with --cycle-table).
ACQUISITION_SEED = 0


def contact_model(setup: CoverageSetup, contact: str, *, seed: int = 0, folder: Path | None = None,
                  encounters: int = 600) -> tuple[Any, dict[str, Any] | None]:
    """The RMM's outcome model with the chosen push model; for ``fitted`` also the fit's report.

    ``motion`` (the nominal model) and ``centres`` need no data. ``fitted``: staged
    random-pattern pushes are logged (:func:`revtool.coverage.acquisition.acquire_pushes`,
    ``folder/acquisition-pushes.mcap`` or a temporary file), read back and fitted
    (:func:`revtool.coverage.acquisition.learn_contact`); the report holds the chosen
    parameters and the held-out end-point errors beside the nominal and line-of-centres models.
    """
    import tempfile

    from revtool.rmm import OutcomeModel, load_geometry
    from revtool.rmm.dynamics import as_contact

    if contact != "fitted":
        base = OutcomeModel.nominal(load_geometry(setup.scenario))
        return replace(base, contact=as_contact(contact)), None
    from revtool.coverage.acquisition import acquire_pushes, learn_contact

    with tempfile.TemporaryDirectory(prefix="revtool-push-") as tmp:
        log = (folder or Path(tmp)) / "acquisition-pushes.mcap"
        acquire_pushes(setup, log, encounters=encounters, seed=seed)
        fit = learn_contact(setup, log, seed=seed)
    names = tuple(fit["model"].action_set.names)
    report = {**fit["fit"].to_dict(names), "encounters": encounters, "train": fit["train"], "test": fit["test"],
              "held_out": fit["held_out"], "log": log.name if folder is not None else None}
    return fit["model"], report


def build_cycle_table(setup: CoverageSetup, *, workers: int = 1, model: Any = None,
                      on_progress: Callable[[int, int], None] | None = None) -> Any:
    """The reversibility governor's cycle table for the scenario (what `revtool cycles` makes).

    Built on ``model`` (default: the nominal outcome model) with the thesis' parameters
    (App. E: 0.03 m grid, paths of up to 14 actions); takes minutes. Pass ``--cycle-table``
    to reuse one.
    """
    from revtool.rmm import CycleTable, OutcomeModel, load_geometry

    model = model if model is not None else OutcomeModel.nominal(load_geometry(setup.scenario))
    return CycleTable.build(model, workers=workers, on_progress=on_progress)


def object_positions(setup: CoverageSetup, runs: int, seed: int) -> list[tuple[float, float]]:
    """The seeded object placement of each run (shared by every governor)."""
    rng = np.random.default_rng(seed)
    return [random_object_position(setup, rng) for _ in range(runs)]


def make_world(config: BenchmarkConfig, setup: CoverageSetup, obj: tuple[float, float], run: int) -> Any:
    sim_seed = config.seed * 1000 + run
    if config.world == "kinematic":
        from revtool.coverage.kinematics import KinematicWorld

        return KinematicWorld(setup, obj, noise=0.02, seed=sim_seed)
    if config.world == "model":
        from revtool.coverage.modelworld import ModelWorld
        from revtool.rmm import CycleTable

        # The reversibility governor's own world model: its cycle table's (or the chosen contact's).
        model = (CycleTable.load(config.cycle_table).model if config.cycle_table is not None
                 else contact_model(setup, "motion" if config.contact == "fitted" else config.contact)[0])
        return ModelWorld(setup, obj, seed=sim_seed, model=model)
    from revtool.coverage.simworld import SimWorld

    return SimWorld(setup, obj, seed=sim_seed)


def make_governor(name: str, config: BenchmarkConfig, setup: CoverageSetup, run: int = 0) -> Governor:
    """A fresh governor (governors keep per-run state)."""
    if name == "no-safety":
        return NoSafety()
    if name == "obstacle-avoidance":
        return ObstacleAvoidance()
    if name == "reversibility":
        # In the RMM's own world the robot is the RMM's disc: no compartment to guard against.
        gov = Reversibility(setup, cycle_table=config.cycle_table, seed=config.seed * 1000 + run,
                            footprint_guard=config.world != "model", min_return_share=config.accept,
                            search_candidates=config.undo == "closed")
        return gov
    if name == "model-free":
        from revtool.coverage.governors import ModelFree

        return ModelFree(setup, model=config.model, seed=config.seed)
    raise CoverageError(f"--governor: unknown governor {name!r} (choose from {', '.join(GOVERNORS)}, all)")  # pragma: no cover


def run_one(config: BenchmarkConfig, setup: CoverageSetup, governor: str, run: int, obj: tuple[float, float], log_dir: Path | None) -> RunOutput:
    """One (governor, run) task; writes its MCAP log into ``log_dir`` when given."""
    world = make_world(config, setup, obj, run)
    gov = make_governor(governor, config, setup, run)
    planner = make_planner(config.planner, setup, keep_out_penalty=getattr(gov, "keep_out_penalty", None))
    undo = None
    if config.undo == "closed" and isinstance(gov, Reversibility):
        from revtool.coverage.undo import ClosedLoopUndo

        undo = ClosedLoopUndo(gov.rmm.model, gov.rmm.room, speeds=(setup.v, setup.w))
    result: EpisodeResult = run_episode(world, gov, planner, seed=config.seed * 1000 + run, patience=config.patience,
                                        max_actions=config.max_actions, undo=undo)
    log = None
    if log_dir is not None:
        from revtool.coverage.runlog import write_run_log

        p = log_dir / f"{governor}-run{run}.mcap"
        write_run_log(p, result, setup, world=config.world, initial_scan=getattr(world, "initial_scan", None))
        log = p.name
    m = result.metrics()
    m["run"] = run
    return RunOutput(governor, run, m, result.path(), result.objects(), result.covered, result.skipped, log)


def _run_with_artefact(
    artefact: Any,
    filename: str,
    with_path: Callable[[Path | None], BenchmarkConfig],
    timing_key: str,
    t_start: float,
    *,
    log_dir: Path | None,
    model_dir: Path | None,
    on_progress: Callable[[int, int], None] | None,
) -> tuple[BenchmarkResult, Path | None]:
    """Save a once-made artefact (cycle table or model) as ``model_dir/filename`` (or a
    temporary file) and run the benchmark on ``with_path(path)``.

    Returns the result, with ``with_path(None)`` as its config (the report says the artefact
    was made here, not given) and the time since ``t_start`` under ``timings[timing_key]``,
    and the saved path (None when it went to a temporary file).
    """
    import tempfile

    t_made = time.perf_counter() - t_start
    with tempfile.TemporaryDirectory(prefix="revtool-cov-") as tmp:
        path = (model_dir or Path(tmp)) / filename
        artefact.save(path, force=True)
        res = run_benchmark(with_path(path), log_dir=log_dir, model_dir=model_dir, on_progress=on_progress)
    res.config = with_path(None)
    res.timings[timing_key] = t_made
    res.wall_s = time.perf_counter() - t_start
    return res, (path if model_dir is not None else None)


def run_benchmark(
    config: BenchmarkConfig,
    *,
    log_dir: Path | None = None,
    model_dir: Path | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> BenchmarkResult:
    """Run every governor ``config.runs`` times; logs go to ``log_dir`` (which must exist).

    The reversibility governor without ``config.cycle_table`` builds the cycle table once,
    here (:func:`build_cycle_table`, minutes), saved as ``model_dir/cycles.rvt``.
    The model-free governor without ``config.model`` learns its model once, here, from
    :func:`revtool.coverage.acquisition.learn_model_free`; it is saved as
    ``model_dir/model-free.rmodel`` (or a temporary file) and shared by every run.
    """
    config.validate()
    t_start = time.perf_counter()
    setup = coverage_setup(config.scenario)
    # A file given for a governor is read first, whichever governors run: a wrong one (a log
    # given as --model) fails now, not after the minutes of building a cycle table or model.
    for g, given in (("model-free", config.model), ("reversibility", config.cycle_table)):
        if given is not None:
            make_governor(g, config, setup)
    kw: dict[str, Any] = {"log_dir": log_dir, "model_dir": model_dir, "on_progress": on_progress}
    if "reversibility" in config.governors and config.cycle_table is None:
        t_fit = time.perf_counter()
        model, fit = contact_model(setup, config.contact, seed=ACQUISITION_SEED, folder=model_dir)
        t_fit = time.perf_counter() - t_fit
        table = build_cycle_table(setup, workers=config.workers, model=model)
        res, saved = _run_with_artefact(table, "cycles.rvt", lambda path: replace(config, cycle_table=path),
                                        "cycle_table_s", t_start, **kw)
        res.built_cycle_table = saved
        if fit is not None:
            res.contact_fit = fit
            res.timings["contact_fit_s"] = t_fit
            res.timings["cycle_table_s"] -= t_fit
        return res
    if "model-free" in config.governors and config.model is None:
        if config.world != "sim":
            raise CoverageError("--governor model-free: needs a world with a laser scanner (--world sim)")
        from revtool.coverage.acquisition import learn_model_free

        model = learn_model_free(setup, seed=config.seed)
        res, saved = _run_with_artefact(model, "model-free.rmodel", lambda path: replace(config, model=path),
                                        "model_free_learn_s", t_start, **kw)
        res.learned_model = saved
        return res
    # Fail early, in the parent, on a bad cycle table or model (one clean error line).
    for g in config.governors:
        gov = make_governor(g, config, setup)
        if isinstance(gov, Reversibility) and gov.table is not None:
            # A given table brings its own world model: report the contact model it was built with.
            config = replace(config, contact=gov.rmm.model.contact.name)
    objs = object_positions(setup, config.runs, config.seed)
    tasks = [(g, i) for g in config.governors for i in range(config.runs)]
    t0 = time.perf_counter()
    outputs: list[RunOutput] = []
    if config.workers == 1 or len(tasks) == 1:
        for k, (g, i) in enumerate(tasks):
            outputs.append(run_one(config, setup, g, i, objs[i], log_dir))
            if on_progress:
                on_progress(k + 1, len(tasks))
    else:
        from joblib import delayed

        from revtool.core.parallel import process_pool

        par = process_pool(config.workers)
        gen = par(delayed(run_one)(config, setup, g, i, objs[i], log_dir) for g, i in tasks)
        for k, out in enumerate(gen):
            outputs.append(out)
            if on_progress:
                on_progress(k + 1, len(tasks))
    res = BenchmarkResult(config, setup, wall_s=time.perf_counter() - t_start)
    res.timings["runs_s"] = time.perf_counter() - t0
    for out in outputs:
        res.runs.setdefault(out.governor, []).append(out)
    for rs in res.runs.values():
        rs.sort(key=lambda r: r.run)
    return res


def _fmt(s: dict[str, float], digits: int, unit: str = "") -> str:
    return f"{s['mean']:.{digits}f} ± {s['sd']:.{digits}f}{unit}"


def markdown_table(result: BenchmarkResult) -> str:
    """revtool's numbers (mean ± sd over runs) beside the thesis' (Fig. 4.12, §4.2)."""
    summ = result.summary()
    n = result.config.runs
    lines = [
        f"| governor | cells covered (of {result.setup.area.n_cells}) | thesis | object displacement (m) | thesis | navigation time (sim. s) | vs no-safety | thesis | actions |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for g, s in summ.items():
        th = THESIS.get(g, {"cells": "—", "object": "—", "time": "—"})
        cells = s["cells_covered"]
        rel = s.get("time_vs_no_safety")
        rel_txt = "—" if rel is None or g == "no-safety" else f"{100 * rel['mean']:+.1f} % (±{100 * rel['sd']:.1f})"
        lines.append(
            f"| {g} | {_fmt(cells, 1)} (min {cells['min']:.0f}) | {th['cells']} | {_fmt(s['object_displacement_m'], 2)} "
            f"| {th['object']} | {_fmt(s['navigation_time_s'], 1)} | {rel_txt} | {th['time']} | {_fmt(s['actions'], 0)} |"
        )
    lines.append("")
    lines.append(f"{n} run(s) per governor, seed {result.config.seed}, world `{result.config.world}` ({result.setup.scenario}); mean ± sd (sample sd).")
    return "\n".join(lines) + "\n"


def runs_csv(result: BenchmarkResult) -> str:
    cols = ["governor", "run", "seed", "cells_covered", "cells_skipped", "object_displacement_m", "navigation_time_s", "actions",
            "post_actions", "denied", "collisions", "undo_events", "undo_residual_mean_m", "undo_residual_max_m", "undo_replans",
            "undo_gave_up", "stop_reason"]
    rows = [",".join(cols)]
    for rs in result.runs.values():
        for r in rs:
            m = r.metrics
            vals = [m[c] for c in cols]
            rows.append(",".join(f"{v:.6g}" if isinstance(v, float) and math.isfinite(v) else str(v) for v in vals))
    return "\n".join(rows) + "\n"


def expand_governors(names: Sequence[str]) -> tuple[str, ...]:
    """``all`` -> the three thesis governors; validates each name.

    ``model-free`` (beyond the thesis) is run only when named: on the coverage room it gets
    stuck (docs/coverage.md, "The model-free governor": 42 ± 33 cells of 80 in 5 runs, one
    run 1 cell), so ``all`` — and the demo — leave it out.
    """
    out: list[str] = []
    for n in names:
        for part in str(n).split(","):
            part = part.strip()
            if not part:
                continue
            picked = list(THESIS_GOVERNORS) if part == "all" else [check_governor(part)]
            out.extend(p for p in picked if p not in out)
    return tuple(out)


__all__ = [
    "THESIS",
    "WORLDS",
    "BenchmarkConfig",
    "BenchmarkResult",
    "RunOutput",
    "expand_governors",
    "markdown_table",
    "object_positions",
    "run_benchmark",
    "run_one",
    "runs_csv",
]
