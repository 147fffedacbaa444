"""The area-coverage benchmark (docs/design.md, 'The coverage benchmark'; thesis §4.2, App. E, Fig. 4.12).

A Scitos G5 covers the 5 × 4 m area of ``coverage-room-v1`` (80 cells of 0.5 m) in
lawnmower order with a movable object in it, under a governor that allows or denies each
planned action: ``no-safety``, ``obstacle-avoidance``, ``reversibility`` (the RMM through
the safety module, undo paths as post-actions) or ``model-free``.

Modules: setup (geometry from the scenario), geometry (area, cells, footprint), planner
(lawnmower lattice planner), governors, episode (one run), result (its record), metrics,
worlds (simworld: the physics simulator; modelworld: the RMM's dynamics; kinematics:
revtool's footprint model),
acquisition (data for the model-free governor), runlog (MCAP logs), benchmark (runs ×
governors in parallel, tables), plots (PNGs; import it explicitly, it loads matplotlib).

    from revtool.coverage import BenchmarkConfig, run_benchmark, markdown_table
    result = run_benchmark(BenchmarkConfig(governors=("no-safety", "obstacle-avoidance"), runs=5))
    print(markdown_table(result))
"""

from revtool.coverage.benchmark import (
    THESIS,
    WORLDS,
    BenchmarkConfig,
    BenchmarkResult,
    RunOutput,
    build_cycle_table,
    expand_governors,
    markdown_table,
    object_positions,
    run_benchmark,
    runs_csv,
)
from revtool.coverage.episode import run_episode
from revtool.coverage.errors import CoverageError
from revtool.coverage.geometry import COVERAGE_ACTIONS, CoverageArea, Footprint
from revtool.coverage.governors import (
    GOVERNORS,
    THESIS_GOVERNORS,
    Decision,
    Governor,
    ModelFree,
    NoSafety,
    ObstacleAvoidance,
    Reversibility,
)
from revtool.coverage.metrics import covered_cells, displacement
from revtool.coverage.planner import LawnmowerPlanner
from revtool.coverage.result import EpisodeResult
from revtool.coverage.setup import CoverageSetup, coverage_setup, random_object_position
from revtool.coverage.world import CoverageWorld, StepRecord

__all__ = [
    "COVERAGE_ACTIONS",
    "GOVERNORS",
    "THESIS",
    "THESIS_GOVERNORS",
    "WORLDS",
    "BenchmarkConfig",
    "BenchmarkResult",
    "CoverageArea",
    "CoverageError",
    "CoverageSetup",
    "CoverageWorld",
    "Decision",
    "EpisodeResult",
    "Footprint",
    "Governor",
    "LawnmowerPlanner",
    "ModelFree",
    "NoSafety",
    "ObstacleAvoidance",
    "Reversibility",
    "RunOutput",
    "StepRecord",
    "build_cycle_table",
    "coverage_setup",
    "covered_cells",
    "displacement",
    "expand_governors",
    "markdown_table",
    "object_positions",
    "random_object_position",
    "run_benchmark",
    "run_episode",
    "runs_csv",
]
