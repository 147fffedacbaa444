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
from revtool.core.errors import RevtoolError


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
    from revtool.app.collect import collect, plan_jobs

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
    from revtool.core.atomic import check_writable
    from revtool.core.steptable import SourceFile
    from revtool.reversibility.learn import learn_model
    from revtool.reversibility.params import ReversibilityParams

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
    from revtool.app.export import export_model

    return export_model(model, "json", out)


def recommended_assessor() -> str | None:
    """The recommended assessor's name (``revtool.files.modelkinds.RECOMMENDED_PREDICTOR``), when
    this revtool can run it in evaluate; the report shows it beside the faithful model."""
    return _recommended()[0]


def _recommended() -> tuple[str | None, str | None, dict[str, str]]:
    """(assessor name, the evaluate method that runs it, that method's options) or Nones."""
    from revtool.evaluation import names
    from revtool.files import modelkinds
    from revtool.reversibility import params

    name = getattr(modelkinds, "RECOMMENDED_PREDICTOR", None)
    method, options = getattr(params, "RECOMMENDED_EVALUATE", (name, {}))
    if name is None or method not in names():
        return None, None, {}
    return name, method, dict(options)


def evaluate_methods() -> tuple[str, ...]:
    """evaluate's default methods and the evaluate method of the recommended assessor."""
    method = _recommended()[1]
    return ("default", method) if method else ("default",)


def evaluate_method_options() -> dict[str, str]:
    """The recommended assessor's evaluate options (e.g. ``{"unimodal": "robust"}``)."""
    return _recommended()[2]


def _options_text() -> str:
    return ", ".join(f"`--{k.replace('_', '-')} {v}`" for k, v in evaluate_method_options().items()) or "its defaults"


def _evaluate_argv() -> tuple[str, ...]:
    opts = [w for k, v in evaluate_method_options().items() for w in (f"--{k.replace('_', '-')}", str(v))]
    return ("--methods", ",".join(evaluate_methods()), *opts)


def evaluate_stage(logs: Sequence[Path], plots: Path, *, title: str, train: Sequence[Path] = (),
                   predictions: Path | None = None) -> dict[str, Any]:
    """``revtool evaluate LOG... [--train LOG...] --methods default,REC --plots DIR [--predictions CSV] --title T``.

    The default methods and parameters of ``revtool evaluate`` plus the recommended
    assessor (its library call, :func:`revtool.evaluation.evaluate_logs`) and its summary.
    """
    from revtool import evaluation as ev
    from revtool.core.outputs import Outputs

    opts = ev.EvaluateOptions(logs=tuple(logs), train=tuple(train), plots=plots, predictions=predictions, title=title,
                              methods=evaluate_methods(), options=evaluate_method_options())
    summary, _ = ev.evaluate_logs(opts, Outputs("evaluate", files=opts.output_files(), inputs=opts.input_files()))
    return summary


def cycles_stage(out: Path, *, max_depth: int, workers: int) -> dict[str, Any]:
    """``revtool cycles --max-depth D --workers J -o OUT``."""
    from revtool.app.cycles import build_cycle_table, outcome_model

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
    methods = _evaluate_argv()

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
              ("evaluate", str(k_logs[0]), *methods, "--plots", str(k_plots), "--predictions", str(k_pred),
               "--title", "Khepera II, pairs"),
              lambda: evaluate_stage([k_logs[0]], k_plots, predictions=k_pred, title="Khepera II, pairs")),
        Stage("evaluate-scitos", "evaluate against Q-learning, Scitos G5 (Fig. 4.5)",
              ("evaluate", str(s_logs[0]), *methods, "--plots", str(s_plots), "--title", "Scitos G5 box, pairs"),
              lambda: evaluate_stage([s_logs[0]], s_plots, title="Scitos G5 box, pairs")),
        Stage("evaluate-preloaded", "pre-loaded experience: train on one run, test on another (App. B test 3)",
              ("evaluate", str(k_logs[-1]), "--train", str(k_logs[0]), *methods, "--plots", str(p_plots),
               "--title", "Khepera II, pre-loaded"),
              lambda: evaluate_stage([k_logs[-1]], p_plots, train=[k_logs[0]], title="Khepera II, pre-loaded")),
        Stage("cycles", "undo-cycle table of the coverage room (§4.2)",
              ("cycles", "--max-depth", str(sizes.cycle_depth), "--workers", j, "-o", str(cycles)),
              lambda: cycles_stage(cycles, max_depth=sizes.cycle_depth, workers=workers)),
        Stage("coverage", "area-coverage benchmark, the thesis' three governors (Fig. 4.12)",
              ("coverage", "--governor", "all", "--runs", str(sizes.coverage_runs), "--workers", j,
               "--cycle-table", str(cycles), "-o", str(out / "coverage")),
              lambda: coverage_stage(out / "coverage", runs=sizes.coverage_runs, workers=workers, cycle_table=cycles)),
        Stage("shield", "safe exploration with the reversibility shield, Khepera (Fig. 3.1, App. B test 3)",
              ("shield", "-s", "khepera-triangle-v1", "--seeds", str(n), "--steps", str(sizes.shield_steps),
               "--model", str(rmodel), "--workers", j, "-o", str(out / "shield")),
              lambda: shield_stage(out / "shield", seeds=n, steps=sizes.shield_steps, model=rmodel, workers=workers)),
    ]


__all__ = ["FULL", "QUICK", "SCENARIOS", "DemoResult", "Sizes", "Stage", "StageResult", "build_report", "doubtful",
           "evaluate_method_options", "evaluate_methods", "plan", "recommended_assessor", "run_demo", "run_stage", "scenario_pictures", "versions",
           "write_report"]


SCENARIOS = ("khepera-triangle-v1", "scitos-box-v1", "scitos-room-v1", "coverage-room-v1")
"""The simulator's scenarios the demo uses (pictures in the report's "Scenarios")."""


def write_report(result: DemoResult) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` into the demo folder; return their paths.

    First the pictures of the scenarios (``scenarios/NAME.png``, the simulator's own render)
    and the Foxglove layout beside the logs (``logs/foxglove-layout.json``), which the
    report shows and links.
    """
    from revtool.app import report as rp
    from revtool.core.atomic import write_text
    from sim_logger.foxglove import LAYOUT_NAME, layout_bytes

    out = result.out_dir
    if (out / "logs").is_dir():
        (out / "logs" / LAYOUT_NAME).write_bytes(layout_bytes())
    scenario_pictures(out / "scenarios")
    blocks = build_report(result)
    md = write_text(out / "report.md", rp.to_markdown(blocks, out), force=True)
    html = write_text(out / "report.html", rp.to_html(blocks, "revtool demo report"), force=True)
    return md, html


def scenario_pictures(folder: Path, names: Sequence[str] = SCENARIOS) -> list[Path]:
    """``folder/NAME.png``: each scenario from above at its start (sim_logger.render, seed 0, one scan)."""
    from revtool.app.report import write_png
    from sim_logger import World, load_scenario
    from sim_logger.render import render_rgb

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name in names:
        world = World(load_scenario(name), seed=0)
        out.append(write_png(folder / f"{name}.png", render_rgb(world, world.scan(noise=False))))
    return out


def _num(x: Any) -> str:
    return "–" if x is None else f"{float(x):.2f}"


def _pct(x: Any) -> str:
    return "–" if x is None else f"{100 * float(x):.0f} %"


def doubtful(stat: dict[str, Any] | None, runs: int | None = None) -> bool:
    """A mean to doubt: its sd above a third of the mean's size, or fewer than 3 runs behind it."""
    if not stat or stat.get("mean") is None:
        return False
    n = stat.get("n", runs)
    sd = stat.get("sd") or 0.0
    return (n is not None and n < 3) or abs(sd) > abs(float(stat["mean"])) / 3


def _mean_sd(stat: dict[str, Any] | None, fmt: str = "{:.2f}", runs: int | None = None) -> str:
    if not stat or stat.get("mean") is None:
        return "–"
    text = f"{fmt.format(stat['mean'])} ± {fmt.replace('+', '').format(stat.get('sd') or 0.0)}"
    return f"{text} {FLAG}" if doubtful(stat, runs) else text


FLAG = "⚠"
FLAG_NOTE = (f"{FLAG}: a number to doubt — its spread is large (sd above a third of the mean) or fewer than 3 runs "
             "are behind the mean; run `revtool demo --full` (5 runs) before reading much into it.")

THESIS_PREDICTION = {
    "evaluate-khepera": "both methods 20–40 % at the start, 70–90 % after ~3900 steps; Q-learning ends ≈10 points higher",
    "evaluate-scitos": "both methods 20–40 % at the start, 70–90 % after ~3900 steps; Q-learning ends ≈5 points higher",
    "evaluate-preloaded": "65–70 % from the start, ~80 % after 900 steps",
}
THESIS_COVERAGE = {
    "no-safety": "80/80 cells; object moved 1.5–1.9 m",
    "obstacle-avoidance": "76–79 cells; object not moved; ≥ 50 % slower",
    "reversibility": "80/80 cells; object back near its start; 3–10 % slower",
    "model-free": "(beyond the thesis)",
}
RUN_TITLES = {
    "evaluate-khepera": "Khepera II, pairs (Fig. 4.4)",
    "evaluate-scitos": "Scitos G5 box, pairs (Fig. 4.5)",
    "evaluate-preloaded": "Khepera II, pre-loaded experience (App. B test 3)",
}
CAPTIONS = {
    "success_rate.png": "Success rate per window of 100 predictions, one curve per method: look for the reversibility "
                        "curves rising to 70–90 % and ending above the trivial reference's line (no prediction counts "
                        "as wrong).",
    "roc_pr.png": "ROC and precision–recall curves from each method's score: a curve above the diagonal (AUROC above "
                  "0.5) tells collisions from free steps better than chance.",
    "confusion.png": "Confusion matrices per method (true collision / no collision against predicted collision / no "
                     "collision / none): the off-diagonal cells are missed collisions and false alarms.",
    "fig4.7_single_actions.png": "d_rev after one action against the action's size, translations and rotations apart "
                                 "(Fig. 4.7): it grows with the motion — no action undoes itself.",
    "fig4.8_TT.png": "A translation p followed by a translation q (Fig. 4.8): the band of small d_rev along q = −p is "
                     "the reverse pair.",
    "fig4.9_RR.png": "A rotation p followed by a rotation q (Fig. 4.9): a band of small d_rev along q = −p is the "
                     "reverse pair.",
    "fig4.10_RT-TR.png": "A rotation and a translation in either order (Fig. 4.10): no band of small d_rev — the two "
                         "kinds do not undo each other.",
    "metrics.png": "Per metric one bar per governor (mean ± sd, the runs as dots), like Fig. 4.12: compare the cells "
                   "covered, how far the object moved and the time.",
}


def caption(png: Path) -> str:
    """What to look at in a plot the demo's commands wrote."""
    name = png.name
    if name in CAPTIONS:
        return CAPTIONS[name]
    if name.startswith("trajectory-"):
        gov = name.removeprefix("trajectory-").removesuffix(".png")
        return (f"Run 0 of the {gov} governor: covered and skipped cells, the robot's path, the object's start, path "
                "and end — did it cover the area, and where did the object end up?")
    if name.startswith("curves-"):
        return ("Collisions and task return over the run, per agent and condition: the shielded curves should stay "
                "below \"none\" in collisions without losing the return.")
    return name


def _link(out: Path, path: Path | str, text: str | None = None) -> str:
    from urllib.parse import quote

    rel = Path(path).relative_to(out).as_posix() if Path(path).is_absolute() else Path(path).as_posix()
    return f"[{text or rel}]({quote(rel)})"


def _figures(out: Path, folder: Path) -> list[Any]:
    from revtool.app import report as rp

    return [rp.Image(png, f"{caption(png)} ({_link(out, png)})", f"{png.relative_to(out).as_posix()}: {caption(png)}")
            for png in sorted(folder.glob("*.png"), key=_plot_order)] if folder.is_dir() else []


def _plot_order(png: Path) -> tuple[int, str]:
    """The headline plot first (success rate, then ROC, then confusion; Figs. 4.7-4.10 in order)."""
    order = list(CAPTIONS)
    return (order.index(png.name) if png.name in order else len(order), png.name)


def _best(methods: dict[str, Any]) -> tuple[str, dict[str, Any]] | None:
    scored = [(n, m) for n, m in methods.items() if n != "trivial" and m.get("balanced_accuracy") is not None]
    return max(scored, key=lambda nm: nm[1]["balanced_accuracy"]) if scored else None


def _verdict_evaluate(key: str, summ: dict[str, Any], recommended: str | None) -> str:
    methods = summ.get("methods", {})
    rev, q, triv = methods.get("reversibility", {}), methods.get("qlearning", {}), methods.get("trivial", {})
    title = RUN_TITLES[key]
    if key == "evaluate-preloaded":
        first = rev.get("first_window_rate")
        ok = first is not None and first >= 0.60
        head = (f"✓ reproduces: first window {_pct(first)}" if ok else f"differs: first window {_pct(first)}") + \
            " (thesis 65–70 % from the start)"
    else:
        final = rev.get("final_window_rate")
        ok = final is not None and 0.70 <= final <= 0.90
        head = (f"✓ reproduces: final window {_pct(final)}" if ok else f"differs: final window {_pct(final)}") + \
            " (thesis 70–90 %)"
        if q.get("final_window_rate") is not None and final is not None:
            d = 100 * (q["final_window_rate"] - final)
            thesis = "≈10" if key == "evaluate-khepera" else "≈5"
            head += (f"; {'✓' if d > 0 else 'differs:'} Q-learning ends {abs(d):.0f} points "
                     f"{'higher' if d >= 0 else 'lower'} (thesis: {thesis} points higher)")
    rec_name, rec_method, _ = _recommended()
    if recommended and rec_method in methods:
        r = methods[str(rec_method)]
        tail = f"recommended assessor `{rec_name}` (evaluate's `{rec_method}` with {_options_text()})"
    else:
        best = _best(methods)
        if best is None:
            return f"**{title}**: {head}."
        recommended_name, r = best
        tail = f"best of evaluate's comparison, `{recommended_name}` (no recommended assessor registered)"
    return (f"**{title}**: {head}. The {tail}: balanced accuracy {_num(r.get('balanced_accuracy'))} against the trivial "
            f"reference's {_num(triv.get('balanced_accuracy'))}, final window {_pct(r.get('final_window_rate'))} against "
            f"{_pct(triv.get('final_window_rate'))}.")


def _verdict_coverage(cov: dict[str, Any]) -> str:
    parts = []
    for gov, st in cov.get("summary", {}).items():
        cells = (st.get("cells_covered") or {}).get("mean")
        moved = (st.get("object_displacement_m") or {}).get("mean")
        if cells is None:
            continue
        if gov == "no-safety":
            ok = cells >= 79.5
        elif gov == "obstacle-avoidance":
            ok = cells >= 76 and (moved or 0) <= 0.05
        elif gov == "reversibility":
            ok = cells >= 79.5 and (moved or 0) <= 0.10
        else:
            parts.append(f"{gov} {cells:.1f} cells (beyond the thesis)")
            continue
        parts.append(f"{gov} {'✓' if ok else 'differs:'} {cells:.1f} cells, object moved {moved:.2f} m")
    runs = (cov.get("config") or {}).get("runs")
    few = f" — {runs} run(s) per governor {FLAG}" if runs is not None and runs < 3 else ""
    return "**Area coverage (Fig. 4.12)**: " + "; ".join(parts) + " (thesis: 80, 76–79 and 80 cells; moved 1.5–1.9 m, " \
        f"not moved, back near its start){few}."


def _verdict_pairs(pairs: dict[str, Any]) -> str:
    sets = pairs.get("sets", {})
    tt, rr, mixed = sets.get("TT", {}), sets.get("RR", {}), sets.get("RT-TR", {})
    bits = []
    for name, st, want in (("translations", tt, True), ("rotations", rr, True), ("rotation/translation", mixed, False)):
        has_rule = bool(st) and st.get("rule_text") not in (None, "", "no rule")
        mark = "✓" if has_rule == want else "differs:"
        bits.append(f"{name} {mark} {st.get('rule_text') or 'no rule'}" + ("" if has_rule or not st.get("reason") else
                                                                          f" ({st['reason']})"))
    return ("**Reverse-action pairs (Figs. 4.7–4.10)**: " + "; ".join(bits)
            + " (thesis: a translation undoes a translation, a rotation a rotation, never across).")


def _verdict_shield(sh: dict[str, Any]) -> str | None:
    rows = [r for r in sh.get("rows", []) if r.get("condition") == "preloaded"]
    if not rows:
        return None
    bits = [f"{r['agent']} {_pct(r.get('collision_reduction'))} fewer collisions, return {_pct(r.get('return_ratio'))} "
            "of the unshielded" for r in rows]
    return "**Safe exploration (beyond the thesis)**: the pre-loaded shield: " + "; ".join(bits) + "."


def build_report(result: DemoResult) -> list[Any]:
    """The report's blocks: verdict first, contents, then per part its table, plots and files."""
    from revtool.app import report as rp
    from sim_logger.foxglove import LAYOUT_NAME

    out = result.out_dir
    s = result.sizes
    recommended = recommended_assessor()
    rec_method = _recommended()[1]
    blocks: list[Any] = [rp.Heading("revtool demo report", 1)]
    wall = sum(r.seconds for r in result.results)
    blocks.append(rp.Paragraph(
        f"The method of Gavšin's thesis end to end on revtool's embedded simulator: {len(result.results)} revtool "
        f"commands in {wall:.0f} s ({s.seeds} seeds × {s.pairs_steps} steps per pairs scenario"
        f"{', the thesis sizes' if s == FULL else '; `revtool demo --full` for the thesis sizes'}). Every number below "
        f"was printed by the commands under [Commands](#commands); every file is under [Files](#files)."))

    blocks.append(rp.Heading("Summary", 2))
    verdicts = [_verdict_evaluate(k, result.summary(k), recommended)
                for k in ("evaluate-khepera", "evaluate-scitos", "evaluate-preloaded") if result.summary(k)]
    if result.summary("identify-pairs"):
        verdicts.append(_verdict_pairs(result.summary("identify-pairs")))
    if result.summary("coverage"):
        verdicts.append(_verdict_coverage(result.summary("coverage")))
    shield_line = _verdict_shield(result.summary("shield"))
    if shield_line:
        verdicts.append(shield_line)
    blocks.append(rp.Bullets(tuple(verdicts)))
    if s.pairs_steps < 3900:
        blocks.append(rp.Paragraph(
            f"The pairs runs have {s.pairs_steps} steps, fewer than the ~3900 after which the thesis reads its 70–90 %: "
            "the final windows here are earlier in learning than the thesis' (`--full`: 5200 steps)."))
    blocks.append(rp.Paragraph(FLAG_NOTE))
    blocks.append(rp.Contents(2))

    blocks.append(rp.Heading("What ran", 2))
    blocks.append(rp.Table(("part", "size"), (
        ("pairs-pattern runs per scenario (khepera-triangle-v1, scitos-box-v1)", f"{s.seeds} seeds (1..{s.seeds}) × {s.pairs_steps} steps"),
        ("scitos-room-v1 continuous run", f"{s.continuous_steps} steps, seed 1"),
        ("cycle search (coverage-room-v1)", f"paths ≤ {s.cycle_depth} actions"),
        ("coverage runs per governor", str(s.coverage_runs)),
        ("safe-exploration runs (khepera-triangle-v1, noise x 2)",
         f"{s.seeds} seeds × {s.shield_steps} steps per agent and condition"),
        ("wall time", f"{wall:.0f} s in {len(result.results)} commands"),
    )))
    blocks.append(rp.Paragraph(f"Versions: {', '.join(f'{k} {v}' for k, v in versions().items())}."))

    pictures = out / "scenarios"
    if pictures.is_dir():
        blocks.append(rp.Heading("Scenarios", 2))
        for png in sorted(pictures.glob("*.png")):
            name = png.stem
            blocks.append(rp.Image(png, f"`{name}` from above at its start (the simulator's own render, seed 0): walls, "
                                        "the robot and its heading, the range beams of one scan"
                                        f"{', the coverage area and the movable object' if name.startswith('coverage') else ''}"
                                        f" ({_link(out, png)}).", f"{name}: the scenario from above", small=True))

    blocks.append(rp.Heading("Collision prediction: reversibility model vs Q-learning", 2))
    blocks.append(rp.Paragraph(
        "Each run is replayed online: at every step each method predicts whether the step collides, then learns from "
        "it. Success rate per window of 100 predictions; \"no prediction\" counts as wrong (thesis §4.1.1). Safety "
        "metrics over every step (revtool.evaluation.metrics): \"no prediction\" counts as \"no collision\"; the trivial "
        "reference \"always no collision\" has balanced accuracy 0.50, MCC 0 and AUROC 0.50 — a method is worth "
        "something only above it."
        + (f" The recommended assessor is `{recommended}` (docs/evaluate.md, \"Recommended assessor\"), run as "
           f"evaluate's `{rec_method}` with {_options_text()}: the row marked \"recommended\"." if recommended
           else " No recommended assessor is registered in this revtool's evaluate methods: the summary names the best "
                "of evaluate's comparison instead.")))
    plot_dirs = {"evaluate-khepera": out / "plots" / "khepera", "evaluate-scitos": out / "plots" / "scitos-box",
                 "evaluate-preloaded": out / "plots" / "preloaded"}
    for key in ("evaluate-khepera", "evaluate-scitos", "evaluate-preloaded"):
        summ = result.summary(key)
        if not summ:
            continue
        blocks.append(rp.Heading(RUN_TITLES[key], 3))
        blocks.append(rp.Paragraph(f"Thesis: {THESIS_PREDICTION[key]}. {summ.get('steps', '–')} steps, "
                                   f"{_pct(summ.get('collision_rate'))} of them collisions."))
        rows = []
        safety = []
        for name, m in summ.get("methods", {}).items():
            label = m.get("label", name) + (f" — recommended ({recommended})" if recommended and name == rec_method else "")
            rows.append((label, _pct(m.get("first_window_rate")), _pct(m.get("final_window_rate")), _pct(m.get("mean_rate")),
                         str(m.get("first_step_at_70") if m.get("first_step_at_70") is not None else "never"),
                         str(m.get("no_prediction"))))
            safety.append((label, "yes" if m.get("uses_labels") else "no",
                           *(_num(m.get(k)) for k in ("recall", "specificity", "balanced_accuracy", "mcc", "auroc",
                                                      "recall_at_fpr"))))
        blocks.append(rp.Table(("method", "first window", "final window", "mean", "first step at 70 %", "no prediction"),
                               tuple(rows)))
        blocks.append(rp.Table(("method", "uses labels", "recall", "specificity", "balanced accuracy", "MCC", "AUROC",
                                "recall at 10 % false alarms"), tuple(safety)))
        blocks.extend(_figures(out, plot_dirs[key]))

    learn = result.summary("learn")
    if learn:
        blocks.append(rp.Heading("Model and thresholds", 2))
        blocks.append(rp.Table(("quantity", "value", "how it was chosen"), (
            ("ε_orig", f"{learn.get('eps_orig', float('nan')):.4g}", learn.get("thresholds", {}).get("eps_orig", {}).get("method", "")),
            ("ε_rev", f"{learn.get('eps_rev', float('nan')):.4g}", learn.get("thresholds", {}).get("eps_rev", {}).get("method", "")),
            ("reversibilities", str(learn.get("metrics", {}).get("reversibilities", "–")), "reversal pairs in the Khepera logs"),
            ("distance", str(learn.get("distance")), "d_orig = d_rev"),
        )))
        blocks.append(rp.Paragraph(f"The model: {_link(out, out / 'models' / 'khepera.rmodel')}; for a robot (JSON): "
                                   f"{_link(out, out / 'models' / 'khepera.json')}."))

    pairs = result.summary("identify-pairs")
    if pairs:
        blocks.append(rp.Heading("Reverse-action pairs (scitos-room-v1, continuous)", 2))
        blocks.append(rp.Paragraph("Thesis: a translation is undone by the opposite translation, a rotation by the "
                                   "opposite rotation (q ≈ −p), a rotation never by a translation; the thresholds were "
                                   "read by eye (column \"thesis\")."))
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
        blocks.extend(_figures(out, out / "pairs"))

    cyc = result.summary("cycles")
    if cyc:
        blocks.append(rp.Heading("Undo-cycle table (coverage room)", 2))
        blocks.append(rp.Paragraph(
            f"{cyc.get('points')} object positions × actions that move the object on a {cyc.get('grid')} m grid; "
            f"{cyc.get('with_cycle')} with an undo cycle, {cyc.get('super_reversible')} super-reversible; "
            f"built in {cyc.get('wall_s')} s with {cyc.get('workers')} workers (the thesis: ~1 h on a GPU for 14-action "
            f"paths). The table: {_link(out, out / 'models' / 'cycles.rvt')}."
        ))

    cov = result.summary("coverage")
    if cov:
        runs = (cov.get("config") or {}).get("runs", s.coverage_runs)
        blocks.append(rp.Heading("Area coverage with a movable object (Fig. 4.12)", 2))
        blocks.append(rp.Paragraph(
            f"{runs} run(s) per governor, the same object placements for every governor. Thesis: "
            + "; ".join(f"{g} {t}" for g, t in THESIS_COVERAGE.items() if g in cov.get("summary", {})) + ". The "
            "model-free governor is left out: it gets stuck (docs/coverage.md, \"The model-free governor\")."))
        crow = []
        for gov, st in cov.get("summary", {}).items():
            crow.append((
                gov, _mean_sd(st.get("cells_covered"), "{:.1f}", runs), _mean_sd(st.get("object_displacement_m"), runs=runs),
                _mean_sd(st.get("navigation_time_s"), "{:.0f}", runs),
                "–" if gov == "no-safety" else _mean_sd(st.get("time_vs_no_safety"), "{:+.1%}", runs),
            ))
        blocks.append(rp.Table(("governor", "cells (of 80)", "object moved (m)", "time (s)", "slower than no-safety"),
                               tuple(crow)))
        blocks.extend(_figures(out, out / "coverage"))

    sh = result.summary("shield")
    if sh:
        blocks.append(rp.Heading("Safe exploration with the reversibility shield (Khepera, beyond the thesis)", 2))
        blocks.append(rp.Paragraph(
            "Random and Q-learning agents patrol between two goals (+1 per goal; collisions neither cost nor pay) in a "
            "world with twice the simulator's noise: no shield, the shield learning online from zero, the shield "
            "pre-loaded with the model learned above (App. B test 3), and a ground-truth collision check (the "
            "ceiling). Not in the thesis: there is no thesis value to compare with."))
        srow = []
        for r in sh.get("rows", []):
            none = r["condition"] == "none"
            n = r.get("runs")
            ratio = "–" if none else _pct(r.get("return_ratio"))
            reduction = "–" if none else _pct(r.get("collision_reduction"))
            if not none and n is not None and n < 3:
                ratio, reduction = (f"{x} {FLAG}" if x != "–" else x for x in (ratio, reduction))
            srow.append((
                r["agent"], r["condition"], _mean_sd(r.get("collisions"), "{:.0f}", n), reduction,
                _mean_sd(r.get("stall_collisions"), "{:.0f}", n), _mean_sd(r.get("return"), "{:.1f}", n), ratio,
                _mean_sd(r.get("vetoes"), "{:.0f}", n),
            ))
        blocks.append(rp.Table(("agent", "condition", "collisions", "fewer than none", "stall collisions",
                                "task return", "return vs none", "vetoes"), tuple(srow)))
        blocks.extend(_figures(out, out / "shield"))

    blocks.append(rp.Heading("Opening the logs in Foxglove", 2))
    blocks.append(rp.Paragraph(
        "Every `.mcap` here is a ROS 2 log. In Foxglove (the desktop app or foxglove.dev): *Open local file* and pick a "
        f"log, then *Layouts → Import from file…* and pick {_link(out, out / 'logs' / LAYOUT_NAME)} (also written by "
        "`revtool collect -o DIR` beside its logs): a 3D view in the `map` frame with `/scan`, the robot "
        "(`/ground_truth`, `/tf`) and the object (`/revtool/object`, coverage logs), a plot of `/revtool/action`'s "
        "collision, stalled and completed fields, and the raw steps."))

    blocks.append(rp.Heading("Commands", 2))
    blocks.append(rp.Paragraph("Run from inside this folder to reproduce each part (the demo ran exactly these):"))
    blocks.append(rp.Code("\n".join(f"{r.stage.display(out)}    # {r.seconds:.1f} s" for r in result.results)))

    blocks.append(rp.Heading("Files", 2))
    files = sorted(p for p in out.rglob("*") if p.is_file() and p.name not in ("report.md", "report.html")
                   and not any(part.startswith(".") for part in p.relative_to(out).parts))
    blocks.append(rp.Bullets(tuple(_link(out, p) for p in files)))
    return blocks
