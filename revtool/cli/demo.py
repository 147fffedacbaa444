"""`revtool demo`: collect → learn → identify-pairs → evaluate → cycles → coverage, one report."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated

import typer

from revtool.app.demo import FULL, QUICK, plan, run_demo, write_report
from revtool.cli.common import ForceOpt, JsonOpt, QuietOpt, emit_json, info, workers_option

OutOpt = Annotated[Path, typer.Option("--output", "-o", help="Report folder (created; refuses a non-empty one without --force; --force replaces only an earlier demo report).")]
FullOpt = Annotated[bool, typer.Option("--full", help="Thesis sizes: 5200-step runs, 5 seeds, 14-action cycles, 5 coverage runs, 3000-step shield runs.")]
WorkersOpt = Annotated[int, workers_option("the runs of the collect, cycles, coverage and shield stages, as in those commands")]


def command(
    out: OutOpt = Path("demo-report"),
    full: FullOpt = False,
    workers: WorkersOpt = 2,
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
) -> None:
    """Run the main job end to end on the embedded simulator and write a report.

    Stages (each an ordinary revtool command, listed in the report so it can be rerun):
    collect Khepera and Scitos pairs runs and a Scitos large-room continuous run,
    identify-pairs, learn, export, evaluate against Q-learning (plus pre-loaded
    experience), cycles, coverage (the thesis' three governors), shield (safe
    exploration with the reversibility shield, Khepera). Writes OUT/report.md and the
    self-contained OUT/report.html — a summary with one verdict per part first, then
    each part's table with its plots, the scenarios' pictures, the commands and links to
    every file — with the logs (and OUT/logs/foxglove-layout.json, a Foxglove layout for
    them), models and tables beside them.

    The default sizes finish in about 3 minutes on 2 cores; --full uses the thesis sizes.

    Examples:

      revtool demo -o demo-report

      revtool demo --full --workers 2 -o thesis-report --force
    """
    from revtool.core.outputs import Outputs

    outs = Outputs("demo", folders=[out], force=force)
    sizes = FULL if full else QUICK
    here = Path(".")  # the stages run inside the staging folder with relative paths, so the
    # files they write (summaries, model provenance) name paths inside the report folder

    def on_stage(i: int, n: int, stage) -> None:  # type: ignore[no-untyped-def]
        info(f"[{i + 1}/{n}] {stage.title}: {stage.display(here)}", quiet=quiet)

    with outs, contextlib.chdir(outs.folder(out)):
        result = run_demo(here, plan(here, sizes, workers=workers), sizes, on_stage=on_stage)
        write_report(result)
    report_md, report_html = out / "report.md", out / "report.html"
    info(f"report: {report_html}", quiet=quiet)
    if json_out:
        emit_json(
            {
                "report_md": str(report_md),
                "report_html": str(report_html),
                "sizes": vars(sizes),
                "stages": [{"key": r.stage.key, "command": r.stage.display(here), "seconds": round(r.seconds, 2)} for r in result.results],
            }
        )
