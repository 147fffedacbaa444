"""Data acquisition in the coverage room: for the model-free governor and for the RMM's contact model.

The thesis' world-model-free model (§3.3.1) learns reversibilities from experience; for the
coverage room the experience must include pushes of the object. :func:`acquire` runs
``episodes`` short episodes of the simulator's own ``pairs`` pattern
(:class:`sim_logger.patterns.Pairs`, Fig. 4.2: a random action, its reverse, a random
action, ...) in the physics simulator, each from a random pose in the area with the object
placed at random within ``near`` metres in front of the robot half of the time (anywhere in
the area otherwise), and writes one MCAP run log per episode. One generator draws the
placements and (through the pattern) the actions, in that order per episode.
:func:`learn_model_free` reads them back through the one reading layer (:mod:`revtool.logs`)
and fits :class:`revtool.reversibility.ReversibilityModel` with automatic thresholds.

For the RMM (thesis §4.2 "Data Acquisition", App. E §V.C): :func:`acquire_pushes` lets the
robot take the simulator's ``random`` pattern (:class:`sim_logger.patterns.Random`) with
the encounters staged — before each action the robot is put at a random pose in the room
(clear of the walls) and, for a translation, the object somewhere in the zone it sweeps, so
that most steps push (in a free random walk pushes are rare) — and writes all of them into
one MCAP run log, each encounter an episode. :func:`learn_contact` reads that log back
through :mod:`revtool.logs` (ground-truth poses, ``/revtool/object``) and fits the RMM's
push model to it (:mod:`revtool.rmm.contact`), held-out pushes kept apart for the report.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from revtool.coverage.errors import CoverageError
from revtool.coverage.metrics import covered_cells
from revtool.coverage.result import EpisodeResult
from revtool.coverage.runlog import write_run_log
from revtool.coverage.setup import CoverageSetup, random_object_position
from revtool.coverage.simworld import SimWorld
from revtool.coverage.world import StepRecord


def acquire(setup: CoverageSetup, folder: Path | None, *, episodes: int = 60, steps: int = 60, seed: int = 0, near: float = 0.9) -> tuple[list[Path], list[EpisodeResult]]:
    """Run ``episodes`` pairs-pattern episodes; write one log each into ``folder`` (unless None)."""
    from sim_logger.patterns import make_pattern
    from sim_logger.scenario import load_scenario

    scenario = load_scenario(setup.scenario)
    rng = np.random.default_rng(seed)
    results = []
    x0, y0, x1, y1 = setup.area.bounds
    paths = []
    for ep in range(episodes):
        start = (float(rng.uniform(x0 + 0.5, x1 - 0.5)), float(rng.uniform(y0 + 0.5, y1 - 0.5)), float(rng.integers(6)) * math.pi / 3)
        if rng.random() < 0.5:
            d = float(rng.uniform(setup.footprint.radius + setup.object_radius + 0.02, near))
            b = start[2] + float(rng.uniform(-0.5, 0.5))
            obj = (start[0] + d * math.cos(b), start[1] + d * math.sin(b))
        else:
            obj = random_object_position(setup, rng)
        world = SimWorld(setup, obj, seed=seed * 1000 + ep, start=start)
        pattern = make_pattern("pairs", scenario, rng)
        recs: list[StepRecord] = []
        while len(recs) < steps:
            recs.append(world.step(str(pattern.next_action())))
        res = EpisodeResult("acquisition", seed * 1000 + ep, obj, world.object_position(), recs, [False] * len(recs),
                            covered_cells(setup.area, np.zeros((0, 2))), np.zeros(setup.area.n_cells, bool), 0, "acquisition")
        results.append(res)
        if folder is not None:
            p = folder / f"acquisition-{ep:03d}.mcap"
            write_run_log(p, res, setup, world="sim", initial_scan=world.initial_scan)
            paths.append(p)
    return paths, results


def learn_model_free(setup: CoverageSetup, *, seed: int = 0, episodes: int = 60, steps: int = 60, params: Any = None) -> Any:
    """A ReversibilityModel learned from :func:`acquire` runs (auto thresholds).

    Default predictor: ``noise-aware`` (thesis §6.2 improvement; per-beam noise weights).
    With the faithful Euclidean predictor and this little data, free-space rotations are
    often predicted irreversible (the rear compartment's wall contacts dominate the nearest
    reversibilities) and the governor barely moves.
    """
    from revtool.core.steptable import SourceFile
    from revtool.logs import read_steps
    from revtool.reversibility import ReversibilityModel, ReversibilityParams

    with tempfile.TemporaryDirectory(prefix="revtool-acq-") as tmp:
        paths, _ = acquire(setup, Path(tmp), episodes=episodes, steps=steps, seed=seed)
        # Fitted while the logs exist: the model records their SHA-256.
        model = ReversibilityModel.fit(read_steps(paths), params or ReversibilityParams(predictor="noise-aware"))
        # The logs lived in a temporary folder that is gone once this returns: the provenance
        # names each by a stable name (acquisition-seed<S>/acquisition-<i>.mcap, what
        # acquire() would write into a folder of that name) and its content digest, so that
        # the same seed gives a byte-identical model file wherever and whenever it is learned.
        model.sources = tuple(SourceFile(stable_source_name(src.path, seed), src.sha256, src.format)
                              for src in model.sources)
        return model


def stable_source_name(path: str, seed: int) -> str:
    """The provenance name of an acquisition log: ``acquisition-seed<S>/<file name>``."""
    return f"acquisition-seed{seed}/{Path(path).name}"




def acquire_pushes(setup: CoverageSetup, path: Path, *, encounters: int = 600, seed: int = 0) -> Path:
    """Staged random-pattern encounters with the object, in one run log at ``path`` (module docstring)."""
    from sim_logger.patterns import make_pattern
    from sim_logger.scenario import load_scenario

    if encounters < 1:
        raise CoverageError(f"acquisition: encounters must be >= 1, got {encounters}")
    scenario = load_scenario(setup.scenario)
    rng = np.random.default_rng(seed)
    pattern = make_pattern("random", scenario, rng)
    xmin, ymin, xmax, ymax = setup.room
    vec = dict(setup.actions)
    longest = max(abs(v[0]) for v in vec.values())
    # The robot's whole body and the pushed object stay off the walls.
    margin = longest + 0.5 + 2 * setup.object_radius + 0.2
    discs = setup.footprint.array()
    r_o = setup.object_radius
    world = SimWorld(setup, (xmin + 0.3, ymin + 0.3), seed=seed)
    recs: list[StepRecord] = []
    for _ in range(encounters):
        action = str(pattern.next_action())
        pose = (float(rng.uniform(xmin + margin, xmax - margin)), float(rng.uniform(ymin + margin, ymax - margin)),
                float(rng.uniform(-math.pi, math.pi)))
        d = vec[action][0]
        c, s_ = math.cos(pose[2]), math.sin(pose[2])
        while True:
            if d != 0.0:
                # In the zone the translation sweeps, just clear of the body (discs of the footprint).
                lat = float(rng.uniform(-0.45, 0.45))
                along = math.copysign(float(rng.uniform(0.25, abs(d) + 0.6)), d)
            else:
                lat = float(rng.uniform(-1.5, 1.5))
                along = float(rng.uniform(-1.5, 1.5))
            clear = np.hypot(discs[:, 0] - along, discs[:, 1] - lat) >= discs[:, 2] + r_o + 0.005
            if clear.all():
                break
        obj = (pose[0] + c * along - s_ * lat, pose[1] + s_ * along + c * lat)
        world.stage(pose, obj)
        recs.append(world.step(action))
    res = EpisodeResult("acquisition-pushes", seed, recs[0].object_before, recs[-1].object_after, recs, [False] * len(recs),
                        covered_cells(setup.area, np.zeros((0, 2))), np.zeros(setup.area.n_cells, bool), 0, "acquisition")
    return write_run_log(path, res, setup, world="sim")


def learn_contact(setup: CoverageSetup, log: Path, *, train_fraction: float = 0.7, seed: int = 0) -> dict[str, Any]:
    """Fit the RMM's push model to the pushes of a log from :func:`acquire_pushes`.

    Returns ``{"fit": ContactFit, "model": OutcomeModel (nominal robot statistics, fitted
    contact), "held_out": per-model error rows, "train"/"test": sample counts}``; the
    held-out rows compare the fitted model with the nominal (``motion``) and the
    line-of-centres (``centres``) ones on the pushes the fit did not see.
    """
    from revtool.logs import read_steps
    from revtool.rmm import OutcomeModel, load_geometry
    from revtool.rmm.contact import (
        PushData,
        fit_contact,
        fitted_outcome_model,
        held_out_table,
        reference_models,
    )

    geom = load_geometry(setup.scenario)
    data = PushData.from_table(geom, read_steps([log]))
    train, test = data.split(train_fraction, seed)
    fit = fit_contact(geom, train)
    models = {**reference_models(geom), "fitted": (fit.contact, fit.slide)}
    return {"fit": fit, "model": fitted_outcome_model(OutcomeModel.nominal(geom), fit),
            "held_out": held_out_table(geom, test, models), "train": len(train), "test": len(test)}


__all__ = ["acquire", "acquire_pushes", "learn_contact", "learn_model_free", "stable_source_name"]
