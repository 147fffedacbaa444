"""Every registered evaluation method on six scenarios, online and pre-loaded (issue 14).

For each scenario and seed it simulates a run with ``sim_logger.run`` (as ``revtool
collect`` does; pattern and length per scenario, :data:`RUNS`) and evaluates it with every
method on the evaluation registry (whatever is registered when it runs) through
``revtool.evaluation.evaluate``:

- **online**: the methods start with no experience (step ``t`` uses steps before ``t``);
- **pre-loaded**: each method is first fitted on a training run of the same scenario
  (another seed, ``--train-steps`` steps; App. B test 3's ``--train``), then scored online
  on the same test run.

Scenarios: the four shipped with the thesis' robots (``khepera-triangle-v1``,
``scitos-box-v1``, ``scitos-room-v1``, ``coverage-room-v1``) and the two noisy ones of
issue 14 (``l-arena-v1``, ``pentagon-pillar-v1``). Runs: 600 test and 600 training steps of
``pairs`` (Fig. 4.2), except ``scitos-room-v1``: 5000 + 5000 steps of ``random`` (one
uniformly random action per step; a step followed by its reverse is a reversibility, about
a quarter of the steps). The reason, measured (``sim_logger.run``, seeds 1-5, collisions
per step): the room is 10 x 8 m, the robot starts in its middle with 0.15 m steps, and
``pairs`` moves it by one random action in three, so it rarely reaches furniture or a
wall — 0 collisions in every 600-step ``pairs`` run (undefined recall and balanced
accuracy), 0-0.6 % at 3000 steps, 1.1-1.6 % at 10 000, 1.1-2.5 % at 30 000; ``continuous``
(its §4.1.2 pattern) redraws motions that come within 0.1 m of an obstacle (0-0.6 % at
2000 steps); ``random`` at 600 / 2000 / 5000 steps gives 0-0.5 % / 0.15-5.9 % / 1.9-9.0 %
(mean 4.7 %), the first length where every seed has a usable base rate
(``benchmarks/base_rates.py`` prints these). Per scenario and mode a table of every
method's success rate, balanced accuracy, MCC, recall at 10 % false alarms and AUROC,
mean ± sd over the seeds; ``supervised`` (trained on the collision labels) is the ceiling,
``trivial`` ("always no collision") the reference. It writes into ``--out``:

- ``compare.md``: the tables and the done-when check of issue 14 (best self-supervised
  method vs the trivial reference and vs the supervised ceiling);
- ``roc.png``: ROC curves of every method, one panel per scenario (pre-loaded, first seed);
- ``results.json``: every number, per seed.

    .venv/bin/python benchmarks/compare_methods.py --out benchmarks/out/compare           # the default run
    .venv/bin/python benchmarks/compare_methods.py --quick --out /tmp/compare-quick       # smoke run (tests)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

SCENARIOS = ("khepera-triangle-v1", "scitos-box-v1", "scitos-room-v1", "coverage-room-v1", "l-arena-v1",
             "pentagon-pillar-v1")
THESIS_SCENARIOS = ("khepera-triangle-v1", "scitos-box-v1")  # the done-when's "thesis' two scenarios"
MODES = ("online", "preloaded")
METRICS = (("mean_rate", "success"), ("balanced_accuracy", "bal. acc."), ("mcc", "MCC"),
           ("recall_at_fpr", "recall @10 % FA"), ("auroc", "AUROC"))
TRAIN_SEED_OFFSET = 1000  # the training run of seed s has seed s + 1000
DEFAULT_RUN = ("pairs", 600, 600)  # pattern, test steps, training steps
RUNS = {"scitos-room-v1": ("random", 5000, 5000)}  # why: the module docstring (measured base rates)


def run_of(scenario: str) -> tuple[str, int, int]:
    """(pattern, test steps, training steps) of ``scenario`` in the default comparison."""
    return RUNS.get(scenario, DEFAULT_RUN)


def _simulate(scenario: str, pattern: str, steps: int, seed: int, folder: Path,
              noise: dict[str, float] | None = None) -> Path:
    """The log of one run in ``folder`` (simulated once; ``noise`` overrides scenario noise keys)."""
    from sim_logger.run import run

    tag = "".join(f"-{k}{v:g}" for k, v in sorted((noise or {}).items()))
    path = folder / f"{scenario}-{pattern}-{steps}{tag}-s{seed}.mcap"
    if not path.exists():
        run(scenario, pattern, steps, seed, path, noise=noise)
    return path


def _cost(scenario: str, steps: int) -> int:
    """A job's relative cost for scheduling: steps x state channels (the classifiers' fits grow with both)."""
    from sim_logger.scenario import load_scenario

    return steps * len(load_scenario(scenario).sensors.angles)


def one(scenario: str, seed: int, pattern: str, steps: int, train_steps: int, methods: tuple[str, ...],
        logs: str) -> dict[str, Any]:
    """Both modes of one scenario and seed: {mode: {method: metrics}}, ROC points, CPU seconds."""
    from revtool import evaluation as ev
    from revtool.logs import read_steps

    folder = Path(logs)
    test = read_steps(_simulate(scenario, pattern, steps, seed, folder))
    train = read_steps(_simulate(scenario, pattern, train_steps, seed + TRAIN_SEED_OFFSET, folder))
    out: dict[str, Any] = {"scenario": scenario, "seed": seed, "pattern": pattern, "steps": steps,
                           "train_steps": train_steps, "collision_rate": float(test.collision.mean()),
                           "modes": {}, "roc": {}, "cpu_s": {}, "errors": {}}
    for mode in MODES:
        t0 = time.process_time()
        result = ev.evaluate(test, methods=methods, context=ev.MethodContext(train=train if mode == "preloaded" else None,
                                                                             seed=seed))
        out["cpu_s"][mode] = time.process_time() - t0
        summary = result.summary()["methods"]
        out["modes"][mode] = {name: {key: s.get(key) for key, _ in METRICS} for name, s in summary.items()
                              if "error" not in s}
        out["errors"][mode] = {name: s["error"] for name, s in summary.items() if "error" in s}
        if mode == "preloaded":
            for name in result.runs:
                c = result.curves(name)
                if c is not None:
                    out["roc"][name] = [c["fpr"].tolist(), c["tpr"].tolist()]
    return out


def _mean_sd(values: list[float | None]) -> tuple[float, float, int]:
    v = np.array([x for x in values if x is not None and not math.isnan(x)], dtype=np.float64)
    if not len(v):
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0, len(v)


def aggregate(runs: list[dict[str, Any]], methods: tuple[str, ...]) -> dict[str, Any]:
    """{scenario: {mode: {method: {metric: [mean, sd, n]}}}} over the seeds."""
    out: dict[str, Any] = {}
    for scenario in dict.fromkeys(r["scenario"] for r in runs):
        mine = [r for r in runs if r["scenario"] == scenario]
        out[scenario] = {}
        for mode in MODES:
            out[scenario][mode] = {}
            for name in methods:
                per = [r["modes"][mode].get(name) for r in mine]
                if not any(per):
                    continue
                out[scenario][mode][name] = {key: list(_mean_sd([p.get(key) if p else None for p in per]))
                                             for key, _ in METRICS}
    return out


def done_when(agg: dict[str, Any], self_supervised: tuple[str, ...]) -> list[dict[str, Any]]:
    """Issue 14's check per scenario (pre-loaded): best self-supervised balanced accuracy vs the
    trivial reference (+10 points) and, on the thesis' two scenarios, vs the supervised ceiling (-5 points)."""
    rows = []
    for scenario, modes in agg.items():
        table = modes["preloaded"]
        cands = {n: v["balanced_accuracy"][0] for n, v in table.items() if n in self_supervised and n != "trivial"}
        cands = {n: v for n, v in cands.items() if not math.isnan(v)}
        if not cands:
            continue
        best = max(cands, key=lambda n: cands[n])
        triv = table.get("trivial", {}).get("balanced_accuracy", [0.5])[0]
        sup = table.get("supervised", {}).get("balanced_accuracy", [math.nan])[0]
        row = {"scenario": scenario, "best": best, "best_ba": cands[best], "trivial_ba": triv,
               "margin_over_trivial": cands[best] - triv, "beats_trivial_by_10": cands[best] - triv >= 0.10,
               "supervised_ba": sup, "gap_to_supervised": sup - cands[best] if not math.isnan(sup) else None}
        if scenario in THESIS_SCENARIOS and not math.isnan(sup):
            row["within_5_of_supervised"] = sup - cands[best] <= 0.05
        rows.append(row)
    return rows


def _fmt(cell: list[float]) -> str:
    mean, sd, n = cell
    return "—" if n == 0 else f"{mean:.3f} ± {sd:.3f}"


def markdown(agg: dict[str, Any], checks: list[dict[str, Any]], labels: dict[str, str], uses_labels: dict[str, bool],
             settings: dict[str, Any], runs: list[dict[str, Any]]) -> str:
    lines = ["# Method comparison (benchmarks/compare_methods.py)", "",
             "Settings: " + ", ".join(f"{k} = {v}" for k, v in settings.items()), "",
             "Mean ± sd over the seeds. `supervised` is trained on the collision labels (the ceiling, never a "
             "competitor); `trivial` is 'always no collision' (balanced accuracy 0.5, AUROC 0.5); every other method "
             "without '(labels)' never reads the collision flag.", ""]
    for scenario, modes in agg.items():
        mine = [r for r in runs if r["scenario"] == scenario]
        rates = [r["collision_rate"] for r in mine]
        run = f"{mine[0]['pattern']}, {mine[0]['steps']} + {mine[0]['train_steps']} steps"
        for mode in MODES:
            lines += [f"## {scenario} — {mode} (collision rate {np.mean(rates):.3f}; {run})", "",
                      "| method | " + " | ".join(h for _, h in METRICS) + " |",
                      "|---|" + "---|" * len(METRICS)]
            for name, cells in modes[mode].items():
                tag = " (labels)" if uses_labels.get(name) else ""
                lines.append(f"| {name}{tag} | " + " | ".join(_fmt(cells[k]) for k, _ in METRICS) + " |")
            failed = sorted({n for r in runs if r["scenario"] == scenario for n in r["errors"][mode]})
            if failed:
                lines += ["", "failed on some seeds: " + ", ".join(failed)]
            lines.append("")
    lines += ["## Done-when check (issue 14, pre-loaded)", "",
              "| scenario | best self-supervised | bal. acc. | − trivial | ≥ +10 points | supervised | gap | within 5 points |",
              "|---|---|---|---|---|---|---|---|"]
    for c in checks:
        within = c.get("within_5_of_supervised")
        gap = c["gap_to_supervised"]
        lines.append(f"| {c['scenario']} | {c['best']} | {c['best_ba']:.3f} | {c['margin_over_trivial']:+.3f} | "
                     f"{'yes' if c['beats_trivial_by_10'] else 'no'} | {c['supervised_ba']:.3f} | "
                     f"{'—' if gap is None else f'{gap:+.3f}'} | {'—' if within is None else ('yes' if within else 'no')} |")
    lines.append("")
    return "\n".join(lines)


def plot_roc(runs: list[dict[str, Any]], colors: dict[str, str], styles: dict[str, str], path: Path) -> None:
    """One panel per scenario: the ROC curves of the first seed's pre-loaded run (object API)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    firsts = {}
    for r in runs:
        firsts.setdefault(r["scenario"], r)
    n = len(firsts)
    cols = min(3, n)
    rows = -(-n // cols)
    fig = Figure(figsize=(5 * cols, 4.4 * rows))
    FigureCanvasAgg(fig)
    for k, (scenario, r) in enumerate(firsts.items()):
        ax = fig.add_subplot(rows, cols, k + 1)
        for name, (fpr, tpr) in r["roc"].items():
            ax.plot(fpr, tpr, color=colors.get(name, "k"), linestyle=styles.get(name, "-"), lw=1.3, label=name)
        ax.axvline(0.1, color="0.7", lw=0.8, linestyle=":")
        ax.set_title(f"{scenario} (pre-loaded, seed {r['seed']})", fontsize=9)
        ax.set_xlabel("false-alarm rate")
        ax.set_ylabel("collision recall")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        if k == 0:
            ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("benchmarks/out/compare"))
    ap.add_argument("--logs", type=Path, default=None, help="where the simulated logs go (default: OUT/logs)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=None,
                    help="steps of each test run, every scenario (default: 600; scitos-room-v1 5000, see RUNS)")
    ap.add_argument("--train-steps", type=int, default=None,
                    help="steps of each training run (pre-loaded mode), every scenario (default: 600; scitos-room-v1 5000)")
    ap.add_argument("--scenarios", default=None, help="comma-separated (default: the six above)")
    ap.add_argument("--methods", default="all", help="registry names, comma-separated (default: every registered one)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    ap.add_argument("--quick", action="store_true", help="smoke run: 1 seed, 200 + 200 steps, 2 scenarios unless given")
    args = ap.parse_args(argv)
    from revtool import evaluation as ev

    if args.quick:
        args.seeds, args.steps, args.train_steps = 1, 200, 200
        args.scenarios = args.scenarios or "khepera-triangle-v1,pentagon-pillar-v1"
    methods = ev.check_methods([args.methods])
    scenarios = tuple(s.strip() for s in (args.scenarios or ",".join(SCENARIOS)).split(",") if s.strip())
    args.out.mkdir(parents=True, exist_ok=True)
    logs = args.logs or args.out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    runs_of = {s: (run_of(s)[0], args.steps or run_of(s)[1], args.train_steps or run_of(s)[2]) for s in scenarios}
    jobs = [(s, seed, *runs_of[s], methods, str(logs)) for s in scenarios for seed in range(1, args.seeds + 1)]
    t0 = time.time()
    if args.jobs > 1:
        # Longest first (steps x channels of the test + training runs), so that the long
        # scitos-room-v1 jobs do not run last on one worker while the other idles; the
        # results go back into the jobs' order (each job is deterministic on its own).
        order = sorted(range(len(jobs)), key=lambda k: -_cost(jobs[k][0], jobs[k][3] + jobs[k][4]))
        with ProcessPoolExecutor(args.jobs) as pool:
            done = list(pool.map(one, *zip(*(jobs[k] for k in order), strict=True)))
        runs = [run for _, run in sorted(zip(order, done, strict=True), key=lambda kr: kr[0])]
    else:
        runs = [one(*j) for j in jobs]
    wall = time.time() - t0
    agg = aggregate(runs, methods)
    info = {n: ev.get(n) for n in methods}
    self_supervised = tuple(n for n, m in info.items() if not m.uses_labels)
    checks = done_when(agg, self_supervised)
    settings = {"seeds": args.seeds,
                "runs (pattern, test + train steps)": "; ".join(f"{s} {p} {n} + {m}" for s, (p, n, m) in runs_of.items()),
                "jobs": args.jobs, "wall s": round(wall, 1),
                "CPU s": round(sum(sum(r["cpu_s"].values()) for r in runs), 1)}
    text = markdown(agg, checks, {n: m.label for n, m in info.items()}, {n: m.uses_labels for n, m in info.items()},
                    settings, runs)
    (args.out / "compare.md").write_text(text, encoding="utf-8")
    (args.out / "results.json").write_text(json.dumps({"settings": settings, "aggregate": agg, "checks": checks,
                                                        "runs": [{k: v for k, v in r.items() if k != "roc"} for r in runs]},
                                                       indent=1), encoding="utf-8")
    plot_roc(runs, {n: m.color for n, m in info.items()}, {n: m.linestyle for n, m in info.items()}, args.out / "roc.png")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
