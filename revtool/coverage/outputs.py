"""The coverage benchmark's output folder: tables, plots, MCAP logs and ``summary.json``.

:func:`run_benchmark_to_folder` is ``revtool coverage`` without the rendering.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from revtool.core.jsonable import dumps
from revtool.core.outputs import Outputs
from revtool.coverage.benchmark import BenchmarkConfig, BenchmarkResult, markdown_table, run_benchmark, runs_csv


def run_benchmark_to_folder(
    config: BenchmarkConfig, out: Path, *, force: bool = False, on_progress: Callable[[int, int], None] | None = None
) -> tuple[BenchmarkResult, dict[str, Any]]:
    """Run the benchmark and write ``out`` (a folder, atomically); return the result and its summary.

    The folder goes through :class:`revtool.core.outputs.Outputs` (marked as coverage's own; never
    the cycle table or model it reads; ``force`` replaces only an earlier coverage folder).
    """
    config.validate()
    outs = Outputs("coverage", folders=[out], inputs=[config.cycle_table, config.model], force=force)
    with outs:
        tmp = outs.folder(out)
        logs = tmp / "logs"
        logs.mkdir()
        result = run_benchmark(config, log_dir=logs, model_dir=tmp, on_progress=on_progress)
        files = write_outputs(result, tmp, out)
    return result, output_summary(result, out, files)


def write_outputs(result: BenchmarkResult, folder: Path, out: Path | None = None) -> list[str]:
    """table.md, runs.csv, the PNGs and summary.json into ``folder``; returns the files (logs included).

    ``summary.json`` names ``out``, the folder's final place (default: ``folder``).
    """
    from revtool.coverage.plots import plot_metrics, plot_trajectory

    files = []
    (folder / "table.md").write_text(markdown_table(result), encoding="utf-8")
    (folder / "runs.csv").write_text(runs_csv(result), encoding="utf-8")
    files += ["table.md", "runs.csv"]
    plot_metrics(result.metrics(), folder / "metrics.png", title=f"coverage benchmark, {result.config.runs} runs per governor ({result.config.world})")
    files.append("metrics.png")
    for g, rs in result.runs.items():
        name = f"trajectory-{g}.png"
        plot_trajectory(rs[0], result.setup.area, folder / name, object_radius=result.setup.object_radius, room=result.setup.room)
        files.append(name)
    for rs in result.runs.values():
        files += [f"logs/{r.log}" for r in rs if r.log]
    if result.learned_model is not None:
        files.append(result.learned_model.name)
    if result.built_cycle_table is not None:
        files.append(result.built_cycle_table.name)
        if result.contact_fit is not None and result.contact_fit.get("log"):
            files.append(result.contact_fit["log"])  # the logged pushes the contact model was fitted to
    summary = output_summary(result, folder if out is None else out, files)
    (folder / "summary.json").write_text(dumps(summary), encoding="utf-8")
    files.append("summary.json")
    return files


def output_summary(result: BenchmarkResult, out: Path, files: list[str]) -> dict[str, Any]:
    """The ``revtool coverage --json`` summary (and ``summary.json``) of a result written to ``out``."""
    return {
        "out": str(out),
        "config": result.config.to_dict(),
        "setup": result.setup.to_dict(),
        "wall_s": result.wall_s,
        "timings_s": result.timings,
        "summary": result.summary(),
        "contact_fit": result.contact_fit,
        "runs": result.metrics(),
        "files": files,
    }


__all__ = ["output_summary", "run_benchmark_to_folder", "write_outputs"]
