"""``revtool demo``: the main job end to end on the embedded simulator, one report folder.

The demo is a script of library calls, one stage per revtool command (collect → learn →
identify-pairs → export → evaluate → cycles → coverage); each returns the summary that
command prints with ``--json``, which feeds the report. Each stage also carries the
equivalent ``revtool`` command line, listed in the report, so every number in it can be
reproduced by hand (a test runs the listed commands and compares). Sizes: :data:`QUICK` by
default (≤ 3 minutes on 2 cores), :data:`FULL` with ``--full`` (the thesis sizes).
"""

from __future__ import annotations

import contextlib
import shlex
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from revtool import __version__
from revtool.errors import RevtoolError


@dataclass(frozen=True)
class Sizes:
    """How much the demo simulates; reported in the report's first table."""

    pairs_steps: int
    seeds: int
    continuous_steps: int
    coverage_runs: int
    cycle_depth: int
    shield_steps: int = 1000  # time steps per safe-exploration run (revtool shield)


QUICK = Sizes(pairs_steps=2600, seeds=2, continuous_steps=4000, coverage_runs=2, cycle_depth=8, shield_steps=1000)
FULL = Sizes(pairs_steps=5200, seeds=5, continuous_steps=10000, coverage_runs=5, cycle_depth=14, shield_steps=3000)


@dataclass(frozen=True)
class Stage:
    """One step of the demo: the library calls of one revtool command, and that command."""

    key: str
    title: str
    argv: tuple[str, ...]  # the equivalent command line (without "revtool")
    run: Callable[[], dict[str, Any]]  # the library calls; returns the command's --json summary

    def display(self, base: Path) -> str:
        """The command as a user would type it from inside the report folder."""
        words = [str(a).replace(str(base) + "/", "").replace(str(base), ".") for a in self.argv]
        return "revtool " + " ".join(shlex.quote(w) for w in words)


@dataclass
class StageResult:
    stage: Stage
    summary: dict[str, Any]
    seconds: float


@dataclass
class DemoResult:
    out_dir: Path
    sizes: Sizes
    results: list[StageResult] = field(default_factory=list)

    def summary(self, key: str) -> dict[str, Any]:
        for r in self.results:
            if r.stage.key == key:
                return r.summary
        return {}


def run_stage(stage: Stage) -> StageResult:
    """Run one stage; a failure is one RevtoolError naming the stage."""
    from sim_logger.errors import SimError

    start = time.perf_counter()
    try:
        summary = stage.run()
    except (RevtoolError, SimError) as err:
        raise RevtoolError(f"demo stage '{stage.key}' ({stage.title}) failed: {err}") from err
    return StageResult(stage, summary, time.perf_counter() - start)


def run_demo(
    out_dir: Path,
    stages: Sequence[Stage],
    sizes: Sizes,
    *,
    on_stage: Callable[[int, int, Stage], None] | None = None,
) -> DemoResult:
    """Run the stages in order; return their summaries and times."""
    result = DemoResult(out_dir=out_dir, sizes=sizes)
    for i, stage in enumerate(stages):
        if on_stage:
            on_stage(i, len(stages), stage)
        result.results.append(run_stage(stage))
    return result


def versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"revtool": __version__}
    for pkg in ("numpy", "scipy", "scikit-learn", "pymunk", "mcap", "rosbags", "matplotlib"):
        with contextlib.suppress(md.PackageNotFoundError):
            out[pkg] = md.version(pkg)
    return out


# ----------------------------------------------------------------------------- the stages
# Each function is what the command of the same name does with the options shown in its
# Stage.argv (defaults for the rest), returning that command's --json summary.


def collect_stage(out: Path, *, scenario: str, pattern: str, steps: int, seed: int, runs: int = 1,
                  workers: int = 1) -> dict[str, Any]:
    """``revtool collect --scenario S --pattern P --steps N --seed K [--runs R --workers J] -o OUT``."""
    from revtool.collect import collect, plan_jobs

    jobs = plan_jobs(out, scenario=scenario, pattern=pattern, steps=steps, seed=seed, runs=runs, recipe=None,
                     model=None)
    return collect(jobs, workers=workers).summary()


def identify_pairs_stage(log: Path, out: Path) -> dict[str, Any]:
    """``revtool identify-pairs LOG -o OUT``."""
    from revtool.logs import read_steps
    from revtool.pairs import identify_pairs_to_folder

    _, summary = identify_pairs_to_folder(read_steps([log]), out, logs=[log])
    return summary


def learn_stage(logs: Sequence[Path], out: Path, *, base: Path | None = None) -> dict[str, Any]:
    """``revtool learn LOG... -o OUT``.

    With ``base`` (the report folder) the model's provenance names its logs relative to it,
    as ``revtool learn`` run from inside the folder records them (the paths as given): the
    model file does not depend on where the demo ran, and the listed command reproduces it.
    """
    from revtool.atomic import check_writable
    from revtool.reversibility.learn import learn_model
    from revtool.reversibility.params import ReversibilityParams
    from revtool.steptable import SourceFile

    check_writable(out, force=False)
    model, summary = learn_model(logs, ReversibilityParams())
    if base is not None:
        model.sources = tuple(SourceFile(_relative(s.path, base), s.sha256, s.format) for s in model.sources)
        summary["sources"] = [{"path": s.path, "sha256": s.sha256, "format": s.format} for s in model.sources]
    model.save(out)
    return {"output": str(out), **summary}


def _relative(path: str, base: Path) -> str:
    p = Path(path)
    return p.relative_to(base).as_posix() if p.is_absolute() and p.is_relative_to(base) else path


def export_stage(model: Path, out: Path) -> dict[str, Any]:
    """``revtool export MODEL --format json -o OUT``."""
    from revtool.export import export_model

    return export_model(model, "json", out)


def evaluate_stage(logs: Sequence[Path], plots: Path, *, title: str, train: Sequence[Path] = (),
                   predictions: Path | None = None) -> dict[str, Any]:
    """``revtool evaluate LOG... [--train LOG...] --plots DIR [--predictions CSV] --title T``.

    The default methods and parameters of ``revtool evaluate`` (its library call,
    :func:`revtool.evaluation.evaluate_logs`) and its summary.
    """
    from revtool import evaluation as ev
    from revtool.outputs import Outputs

    opts = ev.EvaluateOptions(logs=tuple(logs), train=tuple(train), plots=plots, predictions=predictions, title=title)
    summary, _ = ev.evaluate_logs(opts, Outputs("evaluate", files=opts.output_files(), inputs=opts.input_files()))
    return summary


def cycles_stage(out: Path, *, max_depth: int, workers: int) -> dict[str, Any]:
    """``revtool cycles --max-depth D --workers J -o OUT``."""
    from revtool.cycles import build_cycle_table, outcome_model

    return build_cycle_table(outcome_model("coverage-room-v1"), out, max_depth=max_depth, workers=workers)


def coverage_stage(out: Path, *, runs: int, workers: int, cycle_table: Path) -> dict[str, Any]:
    """``revtool coverage --governor all --runs R --workers J --cycle-table TABLE -o OUT``."""
    from revtool.coverage.benchmark import BenchmarkConfig, expand_governors
    from revtool.coverage.outputs import run_benchmark_to_folder

    config = BenchmarkConfig(governors=expand_governors(["all"]), runs=runs, workers=workers, cycle_table=cycle_table)
    _, summary = run_benchmark_to_folder(config, out)
    return summary


def shield_stage(out: Path, *, seeds: int, steps: int, model: Path, workers: int) -> dict[str, Any]:
    """``revtool shield -s khepera-triangle-v1 --seeds N --steps T --model MODEL --workers J -o OUT``."""
    from revtool.shield.benchmark import BenchmarkParams
    from revtool.shield.outputs import run_benchmark_to_folder, shield_options

    params = BenchmarkParams(scenarios=("khepera-triangle-v1",), seeds=seeds, steps=steps)
    _, summary = run_benchmark_to_folder(params, out, model=model, shield=shield_options(), workers=workers)
    return summary


def plan(out: Path, sizes: Sizes, *, workers: int = 2) -> list[Stage]:
    """The demo's stages, with every output under ``out``."""
    j = str(workers)
    logs, models, pairs = out / "logs", out / "models", out / "pairs"
    k_logs = [logs / "khepera" / f"khepera-triangle-v1-pairs-s{s}.mcap" for s in range(1, sizes.seeds + 1)]
    s_logs = [logs / "scitos-box" / f"scitos-box-v1-pairs-s{s}.mcap" for s in range(1, sizes.seeds + 1)]
    room = logs / "scitos-room-continuous.mcap"
    steps, n = sizes.pairs_steps, sizes.seeds
    k_plots, s_plots, p_plots = out / "plots" / "khepera", out / "plots" / "scitos-box", out / "plots" / "preloaded"
    k_pred = k_plots / "predictions.csv"
    rmodel, cycles = models / "khepera.rmodel", models / "cycles.rvt"

    def collect_pairs(scenario: str, folder: Path) -> Callable[[], dict[str, Any]]:
        return lambda: collect_stage(folder, scenario=scenario, pattern="pairs", steps=steps, seed=1, runs=n,
                                     workers=workers)

    return [
        Stage("collect-khepera", "collect Khepera pairs runs (Fig. 4.4)",
              ("collect", "--scenario", "khepera-triangle-v1", "--pattern", "pairs", "--steps", str(steps),
               "--seed", "1", "--runs", str(n), "--workers", j, "-o", str(logs / "khepera")),
              collect_pairs("khepera-triangle-v1", logs / "khepera")),
        Stage("collect-scitos", "collect Scitos G5 box pairs runs (Fig. 4.5)",
              ("collect", "--scenario", "scitos-box-v1", "--pattern", "pairs", "--steps", str(steps),
               "--seed", "1", "--runs", str(n), "--workers", j, "-o", str(logs / "scitos-box")),
              collect_pairs("scitos-box-v1", logs / "scitos-box")),
        Stage("collect-room", "collect a Scitos large-room continuous run (Fig. 4.7)",
              ("collect", "--scenario", "scitos-room-v1", "--pattern", "continuous",
               "--steps", str(sizes.continuous_steps), "--seed", "1", "-o", str(room)),
              lambda: collect_stage(room, scenario="scitos-room-v1", pattern="continuous",
                                    steps=sizes.continuous_steps, seed=1)),
        Stage("identify-pairs", "identify reverse-action pairs (Figs. 4.7-4.10)",
              ("identify-pairs", str(room), "-o", str(pairs)),
              lambda: identify_pairs_stage(room, pairs)),
        Stage("learn", "learn the model-free reversibility model (Khepera)",
              ("learn", *map(str, k_logs), "-o", str(rmodel)),
              lambda: learn_stage(k_logs, rmodel, base=out)),
        Stage("export", "export the model for a robot (JSON)",
              ("export", str(rmodel), "--format", "json", "-o", str(models / "khepera.json")),
              lambda: export_stage(rmodel, models / "khepera.json")),
        Stage("evaluate-khepera", "evaluate against Q-learning, Khepera (Fig. 4.4)",
              ("evaluate", str(k_logs[0]), "--plots", str(k_plots), "--predictions", str(k_pred),
               "--title", "Khepera II, pairs"),
              lambda: evaluate_stage([k_logs[0]], k_plots, predictions=k_pred, title="Khepera II, pairs")),
        Stage("evaluate-scitos", "evaluate against Q-learning, Scitos G5 (Fig. 4.5)",
              ("evaluate", str(s_logs[0]), "--plots", str(s_plots), "--title", "Scitos G5 box, pairs"),
              lambda: evaluate_stage([s_logs[0]], s_plots, title="Scitos G5 box, pairs")),
        Stage("evaluate-preloaded", "pre-loaded experience: train on one run, test on another (App. B test 3)",
              ("evaluate", str(k_logs[-1]), "--train", str(k_logs[0]), "--plots", str(p_plots),
               "--title", "Khepera II, pre-loaded"),
              lambda: evaluate_stage([k_logs[-1]], p_plots, train=[k_logs[0]], title="Khepera II, pre-loaded")),
        Stage("cycles", "undo-cycle table of the coverage room (§4.2)",
              ("cycles", "--max-depth", str(sizes.cycle_depth), "--workers", j, "-o", str(cycles)),
              lambda: cycles_stage(cycles, max_depth=sizes.cycle_depth, workers=workers)),
        Stage("coverage", "area-coverage benchmark, all governors (Fig. 4.12)",
              ("coverage", "--governor", "all", "--runs", str(sizes.coverage_runs), "--workers", j,
               "--cycle-table", str(cycles), "-o", str(out / "coverage")),
              lambda: coverage_stage(out / "coverage", runs=sizes.coverage_runs, workers=workers, cycle_table=cycles)),
        Stage("shield", "safe exploration with the reversibility shield, Khepera (Fig. 3.1, App. B test 3)",
              ("shield", "-s", "khepera-triangle-v1", "--seeds", str(n), "--steps", str(sizes.shield_steps),
               "--model", str(rmodel), "--workers", j, "-o", str(out / "shield")),
              lambda: shield_stage(out / "shield", seeds=n, steps=sizes.shield_steps, model=rmodel, workers=workers)),
    ]


__all__ = ["FULL", "QUICK", "DemoResult", "Sizes", "Stage", "StageResult", "build_report", "plan", "run_demo",
           "run_stage", "versions", "write_report"]


def write_report(result: DemoResult) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` into the demo folder; return their paths."""
    from revtool.app import report as rp
    from revtool.atomic import write_text

    blocks = build_report(result)
    md = write_text(result.out_dir / "report.md", rp.to_markdown(blocks, result.out_dir), force=True)
    html = write_text(result.out_dir / "report.html", rp.to_html(blocks, "revtool demo report"), force=True)
    return md, html


def _num(x: Any) -> str:
    return "–" if x is None else f"{float(x):.2f}"


def _pct(x: Any) -> str:
    return "–" if x is None else f"{100 * float(x):.0f} %"


def _mean_sd(stat: dict[str, Any] | None, fmt: str = "{:.2f}") -> str:
    if not stat:
        return "–"
    return f"{fmt.format(stat['mean'])} ± {fmt.format(stat['sd'])}"


THESIS_PREDICTION = {
    "evaluate-khepera": "both 20–40 % at the start, 70–90 % after ~3900 steps; Q-learning ends ≈10 points higher",
    "evaluate-scitos": "both 20–40 % at the start, 70–90 % after ~3900 steps; Q-learning ends ≈5 points higher",
    "evaluate-preloaded": "65–70 % from the start, ~80 % after 900 steps",
}
THESIS_COVERAGE = {
    "no-safety": "80/80 cells; object moved 1.5–1.9 m",
    "obstacle-avoidance": "76–79 cells; object not moved; ≥ 50 % slower",
    "reversibility": "80/80 cells; object back near its start; 3–10 % slower",
    "model-free": "(beyond the thesis)",
}


def build_report(result: DemoResult) -> list[Any]:
    """The report's blocks: what ran, the headline tables, the commands, the plots."""
    from revtool.app import report as rp

    out = result.out_dir
    s = result.sizes
    blocks: list[Any] = [rp.Heading("revtool demo report", 1)]
    blocks.append(rp.Paragraph(
        "Collected on the embedded simulator, learned, analysed and benchmarked by revtool; "
        "every number below was printed by the commands listed under *Commands*."
    ))
    blocks.append(rp.Paragraph(f"Versions: {', '.join(f'{k} {v}' for k, v in versions().items())}."))
    blocks.append(rp.Heading("What ran", 2))
    blocks.append(rp.Table(("part", "size"), (
        ("pairs-pattern runs per scenario (khepera-triangle-v1, scitos-box-v1)", f"{s.seeds} seeds (1..{s.seeds}) × {s.pairs_steps} steps"),
        ("scitos-room-v1 continuous run", f"{s.continuous_steps} steps, seed 1"),
        ("cycle search (coverage-room-v1)", f"paths ≤ {s.cycle_depth} actions"),
        ("coverage runs per governor", str(s.coverage_runs)),
        ("safe-exploration runs (khepera-triangle-v1, noise x 2)",
         f"{s.seeds} seeds × {s.shield_steps} steps per agent and condition"),
        ("wall time", f"{sum(r.seconds for r in result.results):.0f} s in {len(result.results)} commands"),
    )))

    blocks.append(rp.Heading("Collision prediction: reversibility model vs Q-learning", 2))
    rows = []
    for key in ("evaluate-khepera", "evaluate-scitos", "evaluate-preloaded"):
        summ = result.summary(key)
        for name, m in summ.get("methods", {}).items():
            rows.append((
                key.removeprefix("evaluate-"), m.get("label", name), _pct(m.get("first_window_rate")),
                _pct(m.get("final_window_rate")), _pct(m.get("mean_rate")),
                str(m.get("first_step_at_70") if m.get("first_step_at_70") is not None else "never"),
                str(m.get("no_prediction")), THESIS_PREDICTION[key],
            ))
    blocks.append(rp.Table(
        ("run", "method", "first window", "final window", "mean", "first step at 70 %", "no prediction", "thesis"),
        tuple(rows),
    ))
    blocks.append(rp.Paragraph("Success rate per window of 100 predictions; \"no prediction\" counts as wrong (thesis §4.1.1)."))
    safety = []
    for key in ("evaluate-khepera", "evaluate-scitos", "evaluate-preloaded"):
        for name, m in result.summary(key).get("methods", {}).items():
            safety.append((key.removeprefix("evaluate-"), m.get("label", name), "yes" if m.get("uses_labels") else "no",
                           *(_num(m.get(k)) for k in ("recall", "specificity", "balanced_accuracy", "mcc", "auroc",
                                                      "recall_at_fpr"))))
    blocks.append(rp.Table(
        ("run", "method", "uses labels", "recall", "specificity", "balanced accuracy", "MCC", "AUROC",
         "recall at 10 % false alarms"),
        tuple(safety),
    ))
    blocks.append(rp.Paragraph(
        "Safety metrics over every step (revtool.evaluation.metrics): \"no prediction\" counts as \"no collision\"; "
        "the trivial reference \"always no collision\" has balanced accuracy 0.50, MCC 0 and AUROC 0.50 — a method "
        "is worth something only above it."))

    learn = result.summary("learn")
    if learn:
        blocks.append(rp.Heading("Model and thresholds", 2))
        blocks.append(rp.Table(("quantity", "value", "how it was chosen"), (
            ("ε_orig", f"{learn.get('eps_orig', float('nan')):.4g}", learn.get("thresholds", {}).get("eps_orig", {}).get("method", "")),
            ("ε_rev", f"{learn.get('eps_rev', float('nan')):.4g}", learn.get("thresholds", {}).get("eps_rev", {}).get("method", "")),
            ("reversibilities", str(learn.get("metrics", {}).get("reversibilities", "–")), "reversal pairs in the Khepera logs"),
            ("distance", str(learn.get("distance")), "d_orig = d_rev"),
        )))

    pairs = result.summary("identify-pairs")
    if pairs:
        blocks.append(rp.Heading("Reverse-action pairs (scitos-room-v1, continuous)", 2))
        prow = []
        for name, st in pairs.get("sets", {}).items():
            thr = st.get("threshold", {})
            rho = st.get("dependence", {}) or {}
            prow.append((
                name, str(st.get("n_pairs")), f"{thr.get('value', float('nan')):.3g}",
                str(thr.get("paper", "–")), f"{rho.get('spearman_rho', float('nan')):.2f}" if rho else "–",
                str(st.get("n_identified")), st.get("rule_text") or st.get("reason") or "",
            ))
        blocks.append(rp.Table(("set", "pairs", "threshold (auto)", "thesis (by eye)", "Spearman ρ", "identified", "rule"), tuple(prow)))

    cyc = result.summary("cycles")
    if cyc:
        blocks.append(rp.Heading("Undo-cycle table (coverage room)", 2))
        blocks.append(rp.Paragraph(
            f"{cyc.get('points')} object positions × actions that move the object on a {cyc.get('grid')} m grid; "
            f"{cyc.get('with_cycle')} with an undo cycle, {cyc.get('super_reversible')} super-reversible; "
            f"built in {cyc.get('wall_s')} s with {cyc.get('workers')} workers (the thesis: ~1 h on a GPU for 14-action paths)."
        ))

    cov = result.summary("coverage")
    if cov:
        blocks.append(rp.Heading("Area coverage with a movable object (Fig. 4.12)", 2))
        crow = []
        for gov, st in cov.get("summary", {}).items():
            crow.append((
                gov, _mean_sd(st.get("cells_covered"), "{:.1f}"), _mean_sd(st.get("object_displacement_m")),
                _mean_sd(st.get("navigation_time_s"), "{:.0f}"), _mean_sd(st.get("time_vs_no_safety"), "{:+.1%}"),
                THESIS_COVERAGE.get(gov, ""),
            ))
        blocks.append(rp.Table(("governor", "cells (of 80)", "object moved (m)", "time (s)", "slower than no-safety", "thesis"), tuple(crow)))

    sh = result.summary("shield")
    if sh:
        blocks.append(rp.Heading("Safe exploration with the reversibility shield (Khepera, beyond the thesis)", 2))
        srow = []
        for r in sh.get("rows", []):
            none = r["condition"] == "none"
            srow.append((
                r["agent"], r["condition"], _mean_sd(r.get("collisions"), "{:.0f}"),
                "–" if none else _pct(r.get("collision_reduction")), _mean_sd(r.get("stall_collisions"), "{:.0f}"),
                _mean_sd(r.get("return"), "{:.1f}"), "–" if none else _pct(r.get("return_ratio")),
                _mean_sd(r.get("vetoes"), "{:.0f}"),
            ))
        blocks.append(rp.Table(("agent", "condition", "collisions", "fewer than none", "stall collisions",
                                "task return", "return vs none", "vetoes"), tuple(srow)))
        blocks.append(rp.Paragraph(
            "Random and Q-learning agents patrol between two goals (+1 per goal; collisions neither cost nor pay) in a "
            "world with twice the simulator's noise: no shield, the shield learning online from zero, the shield "
            "pre-loaded with the model learned above (App. B test 3), and a ground-truth collision check (the "
            "ceiling). Curves: shield/curves-khepera-triangle-v1.png."
        ))

    blocks.append(rp.Heading("Commands", 2))
    blocks.append(rp.Paragraph("Run from inside this folder to reproduce each part (the demo ran exactly these):"))
    blocks.append(rp.Code("\n".join(f"{r.stage.display(out)}    # {r.seconds:.1f} s" for r in result.results)))

    blocks.append(rp.Heading("Plots", 2))
    for png in sorted(out.rglob("*.png")):
        blocks.append(rp.Image(png, str(png.relative_to(out))))

    blocks.append(rp.Heading("Files", 2))
    files = sorted(p for p in out.rglob("*") if p.is_file() and p.suffix in (".mcap", ".rmodel", ".rvt", ".json", ".csv")
                   and not any(part.startswith(".") for part in p.relative_to(out).parts))
    blocks.append(rp.Code("\n".join(str(p.relative_to(out)) for p in files)))
    return blocks
