"""Reproduce thesis Figs. 4.4 / 4.5 and App. B test 3 on the embedded simulator (issue 5).

For every seed it simulates logs with ``sim_logger.run`` (as ``revtool collect`` does), evaluates them with
revtool.evaluation (the reversibility model, faithful and noise-aware, vs Q-learning)
and writes, into ``--out``:

- ``reproduce.md``: a Markdown table mean ± sd over the seeds next to the thesis numbers,
  the tile-size sweep of the Q-learning baseline, and the run settings;
- ``fig4_4.png``, ``fig4_5.png``, ``appB_test3.png``: per-window success rate (mean ± sd
  over seeds) of every method, thesis bands drawn faintly; ``tile_sweep.png``;
- ``results.json``: every number in the tables, per seed.

Experiments (thesis §4.1.1, App. B §3):

- ``fig4_4``: Khepera II in the right-triangle box, ``pairs`` pattern, 5200 steps;
- ``fig4_5``: Scitos G5 in the 970 × 1500 mm box, ``pairs``, 5200 steps;
- ``appB_test3``: pre-loaded experience — both methods pre-loaded with the first 4000
  steps of a Scitos box run, scored on a 1000-step run of a noisier copy of the scenario
  (the thesis' "real" run had real sensor and actuator noise; the test run multiplies
  every noise value of the scenario by ``--noise-factor``).

The simulator is not tuned to the thesis numbers; docs/evaluate.md discusses what
differs and why.

    .venv/bin/python benchmarks/reproduce_thesis.py --out benchmarks/out/reproduce
    .venv/bin/python benchmarks/reproduce_thesis.py --out docs/evaluate --logs runs/reproduce   # the README figures
    .venv/bin/python benchmarks/reproduce_thesis.py --seeds 2 --steps 1200 --out /tmp/quick   # smoke run
    .venv/bin/python benchmarks/reproduce_thesis.py --quick --out /tmp/quick   # smaller: 2 seeds, 800 + 300 steps
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import common
import numpy as np

from revtool import evaluation as ev
from revtool.evaluation.qlearning import QParams
from revtool.logs import read_steps
from revtool.reversibility import ReversibilityParams

THESIS = {
    "fig4_4": "start 20–40 %, 70–90 % after 3900 steps; Q-learning ≈ 10 points above reversibility",
    "fig4_4_4ch": "as Fig. 4.4",
    "fig4_5": "start 20–40 %, 70–90 % after 3900 steps; Q-learning ≈ 5 points above reversibility",
    "appB_test3": "pre-loaded: 65–70 % (App. B text: 70–75 %) from the start, ~80 % (80–90 %) after 900 steps",
}
SCENARIOS = {"fig4_4": "khepera-triangle-v1", "fig4_5": "scitos-box-v1", "appB_test3": "scitos-box-v1"}
TITLES = {
    "fig4_4": "Fig. 4.4 — Khepera II, triangle box, pairs",
    "fig4_4_4ch": "Fig. 4.4, 4-reading state — Khepera II, front/left/back/right rays only (§4.1.1: s = (d0..d3))",
    "fig4_5": "Fig. 4.5 — Scitos G5, 970 × 1500 mm box, pairs",
    "appB_test3": "App. B test 3 — pre-loaded with 4000 steps, noisier run",
}
THESIS_EPS = ReversibilityParams(eps_orig=11000.0, eps_rev=10000.0, distance="sqeuclidean")
TILES = (1344.0, 672.0, 336.0, 168.0, 84.0, 42.0, 21.0, 10.0)
# Rows of the report: every default method of the evaluation registry (its label and colour,
# with the settings used here), plus variants of a method run with other parameters:
# row -> (method, label, colour).
ROW_LABELS_HERE = {  # the registry's methods, as configured in this script
    "reversibility": "reversibility, faithful (auto ε)",
    "reversibility-improved": "reversibility, noise-aware (§6.2)",
    "qlearning": "Q-learning, tile 168 (thesis)",
    "trivial": "reference: always predict 'no collision'",
}
VARIANTS = {
    "reversibility-thesis-eps": ("reversibility", "reversibility, faithful (thesis ε 11000/10000, sq. Euclidean)", "tab:cyan"),
    "qlearning-best-tile": ("qlearning", "Q-learning, best tile of the sweep", "tab:orange"),
    "qlearning-appA": ("qlearning", "Q-learning, App. A variant (Q ← αr + Q, α = 0.1, App. A reward), tile 168", "tab:purple"),
}
AFTER = {"reversibility-thesis-eps": "reversibility", "qlearning-best-tile": "qlearning", "qlearning-appA": "qlearning-best-tile"}


def _rows() -> tuple[dict[str, str], dict[str, str], dict[str, str], tuple[str, ...]]:
    """(row -> method, row -> label, row -> colour, row order): registry methods and their variants."""
    method = {n: n for n in ev.names(default_only=True)}
    label = {n: ROW_LABELS_HERE.get(n, ev.get(n).label) for n in method}
    color = {n: ev.get(n).color for n in method}
    order = list(method)
    for row, (m, lab, col) in VARIANTS.items():
        method[row], label[row], color[row] = m, lab, col
        order.insert(order.index(AFTER[row]) + 1, row)
    return method, label, color, tuple(order)


ROW_METHOD, ROW_LABELS, COLORS, ROW_ORDER = _rows()


# ----------------------------------------------------------------------------- collecting


def noisier(scenario: str, factor: float) -> dict[str, float]:
    """The scenario's [noise] values multiplied by ``factor`` (a noise override for sim_logger.run)."""
    from sim_logger.scenario import load_scenario

    return {k: float(v) * factor for k, v in load_scenario(scenario).noise.to_dict().items()}


def collect(scenario: str, steps: int, seed: int, path: Path, noise: dict[str, float] | None = None) -> float:
    """Simulate a ``pairs`` run with sim_logger unless the log exists; return seconds spent."""
    from sim_logger.run import run

    if path.exists():
        return 0.0
    path.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    run(scenario, "pairs", steps, seed, path, noise=noise)
    return time.perf_counter() - t0


def _collect_job(job: tuple[str, int, int, Path, dict[str, float] | None]) -> float:
    return collect(*job)


# ----------------------------------------------------------------------------- evaluating


def window_metrics(rates: np.ndarray, ends: np.ndarray, *, preloaded: bool) -> dict[str, float | None]:
    rates, ends = np.asarray(rates), np.asarray(ends)
    if preloaded:
        near = (ends > 800) & (ends <= 1000)  # "~80 % after 900 steps"
        later = rates[near] if near.any() else rates[-2:]
    else:
        late = ends > 3900  # "70-90 % after 3900 steps"
        later = rates[late] if late.any() else rates[-max(1, len(rates) // 4):]
    hit = np.flatnonzero(rates >= 0.7)
    return {
        "start": float(rates[0]),
        "later": float(later.mean()),
        "final": float(rates[-1]),
        "last10": float(rates[-10:].mean()),
        "first70": float(ends[hit[0]]) if hit.size else None,
    }


def run_methods(table: Any, *, prior_table: Any = None, tile_best: float | None = None, window: int = 100) -> dict[str, Any]:
    """Every row of the report on one test table (optionally pre-loaded from prior_table:
    each method fits its own prior from it, as ``revtool evaluate --train`` does)."""
    out: dict[str, Any] = {}
    res = ev.evaluate(table, rev_params=ReversibilityParams(), q_params=QParams(), train=prior_table, window=window)
    for name in res.runs:
        out[name] = res
    out["reversibility-thesis-eps"] = ev.evaluate(table, methods=["reversibility"], rev_params=THESIS_EPS,
                                                  train=prior_table, window=window)
    out["qlearning-appA"] = ev.evaluate(table, methods=["qlearning"], q_params=QParams(variant="appA", reward="appA"),
                                        train=prior_table, window=window)
    if tile_best is not None:
        out["qlearning-best-tile"] = ev.evaluate(table, methods=["qlearning"], q_params=QParams(tile=tile_best),
                                                 train=prior_table, window=window)
        out["qlearning-best-tile"].info["best_tile"] = tile_best
    return out


SAFETY_KEYS = ("recall", "specificity", "balanced_accuracy", "mcc", "auroc", "recall_at_fpr")


def summarize_runs(evals: dict[str, Any], *, preloaded: bool) -> dict[str, Any]:
    rows = {}
    for row, e in evals.items():
        method = ROW_METHOD[row]
        rates = e.rates(method)
        m = window_metrics(rates, e.ends, preloaded=preloaded)
        pred = e.runs[method].prediction
        m["no_prediction"] = float(np.mean(pred == -1))
        m["mean"] = float(e.hits(method).mean())
        safety = e.metrics(method)
        for key in SAFETY_KEYS:
            m[key] = safety[key]
        m["curve"] = rates.tolist()
        if "best_tile" in e.info:
            m["tile"] = e.info["best_tile"]
        rows[row] = m
    first = next(iter(evals.values()))
    return {"rows": rows, "ends": first.ends.tolist(), "collision_rate": float(first.collision.mean()), "steps": first.steps}


def tile_sweep(table: Any, tiles: tuple[float, ...] = TILES, window: int = 100) -> dict[str, dict[str, float]]:
    out = {}
    for tile in tiles:
        e = ev.evaluate(table, methods=["qlearning"], q_params=QParams(tile=tile), window=window)
        rates = e.rates("qlearning")
        out[f"{tile:g}"] = {"last10": float(rates[-10:].mean()), "mean": float(e.hits("qlearning").mean()),
                            "cells": int(e.runs["qlearning"].info["cells"])}
    return out


def channel_span(table: Any) -> dict[str, float]:
    x = table.state_before
    return {"min": float(np.min(x)), "max": float(np.max(x)), "median_span": float(np.median(x.max(0) - x.min(0)))}


# ----------------------------------------------------------------------------- reporting


def ms(values: list[float | None], pct: bool = True, digits: int = 0) -> str:
    v = np.array([x for x in values if x is not None], dtype=float)
    missing = len(values) - len(v)
    if not len(v):
        return "never" if digits == 0 else "–"
    f = 100.0 if pct else 1.0
    s = f"{v.mean() * f:.{digits}f} ± {v.std(ddof=1) * f:.{digits}f}" if len(v) > 1 else f"{v.mean() * f:.{digits}f}"
    if pct:
        s += " %"
    if missing:
        s += f" ({missing} never)" if digits == 0 else f" ({missing} undefined)"
    return s


def report_table(name: str, per_seed: list[dict[str, Any]], *, preloaded: bool) -> str:
    later = "≈ 900 steps (windows 800–1000)" if preloaded else "after 3900 steps"
    lines = [
        f"**{TITLES[name]}** — thesis: {THESIS[name]}. {len(per_seed)} seeds, "
        f"collisions {ms([s['collision_rate'] for s in per_seed])} of {per_seed[0]['steps']} steps.",
        "",
        f"| method | first window | {later} | last 10 windows | final window | first window ≥ 70 % (step) | no prediction |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in ROW_ORDER:
        if row not in per_seed[0]["rows"]:
            continue
        vals = [s["rows"][row] for s in per_seed]
        label = ROW_LABELS[row] + (f" ({vals[0]['tile']:g})" if "tile" in vals[0] else "")
        lines.append(
            f"| {label} | {ms([v['start'] for v in vals])} | {ms([v['later'] for v in vals])} | "
            f"{ms([v['last10'] for v in vals])} | {ms([v['final'] for v in vals])} | "
            f"{ms([v['first70'] for v in vals], pct=False)} | {ms([v['no_prediction'] for v in vals])} |"
        )
    lines += ["", "Safety metrics over all steps (revtool.evaluation.metrics; the trivial reference: balanced "
              "accuracy 0.50, MCC 0, AUROC 0.50):", "",
              "| method | recall | specificity | balanced accuracy | MCC | AUROC | recall at 10 % false alarms |",
              "|---|---|---|---|---|---|---|"]
    for row in ROW_ORDER:
        if row not in per_seed[0]["rows"]:
            continue
        vals = [s["rows"][row] for s in per_seed]
        label = ROW_LABELS[row] + (f" ({vals[0]['tile']:g})" if "tile" in vals[0] else "")
        lines.append(f"| {label} | " + " | ".join(ms([v.get(k) for v in vals], pct=False, digits=2)
                                                   for k in SAFETY_KEYS) + " |")
    gaps = [s["rows"]["qlearning"]["last10"] - s["rows"]["reversibility"]["last10"] for s in per_seed]
    lines += ["", f"Q-learning (tile 168) minus reversibility (faithful, auto ε), last 10 windows: "
              f"{np.mean(gaps) * 100:+.1f} ± {np.std(gaps, ddof=1) * 100 if len(gaps) > 1 else 0:.1f} points."]
    if "qlearning-best-tile" in per_seed[0]["rows"]:
        gb = [s["rows"]["qlearning-best-tile"]["last10"] - s["rows"]["reversibility"]["last10"] for s in per_seed]
        lines.append(f"Q-learning (best tile) minus reversibility (faithful, auto ε): {np.mean(gb) * 100:+.1f} ± "
                     f"{np.std(gb, ddof=1) * 100 if len(gb) > 1 else 0:.1f} points.")
    return "\n".join(lines)


def plot_curves(name: str, per_seed: list[dict[str, Any]], path: Path, *, preloaded: bool) -> None:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    ends = np.asarray(per_seed[0]["ends"])
    fig, ax = plt.subplots(figsize=(8, 4.2), dpi=110)
    xmax = float(ends[-1])
    for x0, x1, lo, hi, label in ev.THESIS_BANDS["preloaded" if preloaded else "simulated"]:
        right = xmax if x1 is None else min(float(x1), xmax)
        if right > x0:
            ax.fill_between([x0, right], lo * 100, hi * 100, color="0.5", alpha=0.12, linewidth=0)
            ax.text(x0 + 0.01 * xmax, hi * 100 + 1, label, fontsize=6.5, color="0.45")
    for row in ROW_ORDER:
        if row not in per_seed[0]["rows"] or row in ("reversibility-thesis-eps", "qlearning-appA"):
            continue
        if per_seed[0]["rows"][row].get("tile") == 168.0:
            continue  # the best tile is the thesis' one: the same curve as "qlearning"
        curves = np.array([s["rows"][row]["curve"] for s in per_seed]) * 100
        mean, sd = curves.mean(0), curves.std(0)
        if row == "trivial":
            ax.plot(ends, mean, color=COLORS[row], lw=1.0, ls="--", label=ROW_LABELS[row])
            continue
        ax.plot(ends, mean, color=COLORS[row], lw=1.5, label=ROW_LABELS[row])
        ax.fill_between(ends, mean - sd, mean + sd, color=COLORS[row], alpha=0.15, linewidth=0)
    ax.set_ylim(0, 100)
    ax.set_xlim(0, xmax)
    ax.set_xlabel("step")
    ax.set_ylabel("correct predictions per 100 steps (%)")
    ax.set_title(f"{TITLES[name]} ({len(per_seed)} seeds, mean ± sd)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7.5)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_sweep(sweeps: dict[str, list[dict[str, Any]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    for name, runs in sweeps.items():
        tiles = [float(t) for t in runs[0]]
        vals = np.array([[r[t]["last10"] for t in runs[0]] for r in runs]) * 100
        ax.errorbar(tiles, vals.mean(0), yerr=vals.std(0), marker="o", capsize=3, label=TITLES[name].split(" — ")[0])
    ax.set_xscale("log")
    ax.set_xlabel("Q-learning tile size (×1000 readings, mm)")
    ax.set_ylabel("success rate, last 10 windows (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Tile-size sweep of the Q-learning baseline", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def provenance() -> str:
    """The git commit the numbers came from (and whether the simulator/revtool were modified)."""
    import subprocess

    def git(*a: str) -> str:
        try:
            return subprocess.run(["git", *a], capture_output=True, text=True, check=False, timeout=10,
                                  cwd=Path(__file__).resolve().parents[1]).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    head = git("rev-parse", "--short", "HEAD") or "unknown"
    dirty = git("status", "--porcelain", "--", "sim_logger", "revtool")
    return f"revtool/sim_logger at commit {head}" + (" with uncommitted changes" if dirty else "")


def embed(doc: Path, lines: list[str], out: Path) -> None:
    """Put the report between the markers of ``doc``, image links made relative to ``doc``."""
    begin, end = "<!-- reproduce:begin -->", "<!-- reproduce:end -->"
    text = doc.read_text(encoding="utf-8")
    if begin not in text or end not in text:
        raise SystemExit(f"{doc}: markers {begin} / {end} not found")
    rel = os.path.relpath(out.resolve(), doc.resolve().parent)
    body = "\n".join(re.sub(r"!\[([^\]]*)\]\(([^)/]+\.png)\)", lambda m: f"![{m.group(1)}]({rel}/{m.group(2)})", ln)
                     for ln in lines)
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    doc.write_text(f"{head}{begin}\n{body}\n{end}{tail}", encoding="utf-8")


# ----------------------------------------------------------------------------- main


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=None, out_default=common.BENCHMARKS / "out" / "reproduce")
    ap.add_argument("--logs", type=Path, default=None, help="folder for the simulated logs (default: OUT/logs; reused if present)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=5200)
    ap.add_argument("--train-steps", type=int, default=4000)
    ap.add_argument("--test-steps", type=int, default=1000)
    ap.add_argument("--noise-factor", type=float, default=3.0)
    ap.add_argument("--workers", type=int, default=max(1, min(4, os.cpu_count() or 1)))
    ap.add_argument("--doc", type=Path, default=None,
                    help="also replace the block between '<!-- reproduce:begin -->' and '<!-- reproduce:end -->' in this "
                         "Markdown file with the tables (images linked relative to it)")
    bench = common.start(__file__, ap, argv, quick={"seeds": 2, "steps": 800, "train_steps": 600, "test_steps": 300})
    args = bench.args
    out: Path = args.out
    logs = args.logs or out / "logs"
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(1, args.seeds + 1))
    noise = noisier(SCENARIOS["appB_test3"], args.noise_factor)

    jobs = []
    for s in seeds:
        jobs.append((SCENARIOS["fig4_4"], args.steps, s, logs / f"khepera_s{s}.mcap", None))
        jobs.append((SCENARIOS["fig4_5"], args.steps, s, logs / f"scitos_s{s}.mcap", None))
        jobs.append((SCENARIOS["appB_test3"], args.test_steps, 1000 + s, logs / f"scitos_noisy_s{s}.mcap", noise))
    def collect_all() -> list[float]:
        with ProcessPoolExecutor(args.workers) as pool:
            return list(pool.map(_collect_job, jobs))

    spent, wall, _ = common.timed(collect_all)
    print(f"collected {len(jobs)} logs in {wall:.0f} s wall ({sum(spent):.0f} s of collect time)", flush=True)

    results: dict[str, Any] = {"settings": {k: str(v) for k, v in vars(args).items()} | {"test3_noise": noise},
                               "experiments": {}}
    sweeps: dict[str, list[dict[str, Any]]] = {"fig4_4": [], "fig4_5": []}
    tables: dict[str, list[Any]] = {"fig4_4": [], "fig4_5": []}
    spans: dict[str, Any] = {}
    for s in seeds:
        tables["fig4_4"].append(read_steps([logs / f"khepera_s{s}.mcap"]))
        tables["fig4_5"].append(read_steps([logs / f"scitos_s{s}.mcap"]))
    for name in ("fig4_4", "fig4_5"):
        for t in tables[name]:
            sweeps[name].append(tile_sweep(t))
        spans[name] = channel_span(tables[name][0])
    best = {}
    for name, runs in sweeps.items():
        means = {t: np.mean([r[t]["last10"] for r in runs]) for t in runs[0]}
        best[name] = float(max(means, key=lambda k: means[k]))
    best["appB_test3"] = best["fig4_5"]

    # §4.1.1 uses s = (d0, d1, d2, d3) (front, back, left, right): Khepera's rays at 0/90/180/270°.
    tables["fig4_4_4ch"] = [t.with_channels([0, 2, 4, 6]) for t in tables["fig4_4"]]
    best["fig4_4_4ch"] = float(max(TILES, key=lambda tl: np.mean([tile_sweep(t, (tl,))[f"{tl:g}"]["last10"] for t in tables["fig4_4_4ch"]])))
    for name in ("fig4_4", "fig4_4_4ch", "fig4_5"):
        per_seed = []
        for t in tables[name]:
            per_seed.append(summarize_runs(run_methods(t, tile_best=best[name]), preloaded=False))
        results["experiments"][name] = per_seed
        print(f"{name}: done", flush=True)
    per_seed = []
    for i, s in enumerate(seeds):
        train = tables["fig4_5"][i]
        train = train.select(np.arange(min(args.train_steps, len(train))))
        test = read_steps([logs / f"scitos_noisy_s{s}.mcap"])
        per_seed.append(summarize_runs(run_methods(test, prior_table=train, tile_best=best["appB_test3"]), preloaded=True))
    results["experiments"]["appB_test3"] = per_seed
    results["tile_sweep"] = sweeps
    results["best_tile"] = best
    results["reading_span"] = spans

    md = [f"# Reproduction of thesis Figs. 4.4/4.5 and App. B test 3 ({len(seeds)} seeds)", ""]
    for name, per in results["experiments"].items():
        png = out / f"{name}.png"
        plot_curves(name, per, png, preloaded=name == "appB_test3")
        md += [report_table(name, per, preloaded=name == "appB_test3"), "", f"![{name}]({png.name})", ""]
    plot_sweep(sweeps, out / "tile_sweep.png")
    md += ["**Tile-size sweep** (Q-learning alone, success rate over the last 10 windows, mean ± sd over seeds; "
           "cells = distinct (tile, action) pairs visited):", "",
           "| tile | " + " | ".join(TITLES[n].split(" — ")[0] for n in sweeps) + " |", "|---|" + "---|" * len(sweeps)]
    for tile in sweeps["fig4_4"][0]:
        cells = []
        for n in sweeps:
            v = [r[tile]["last10"] for r in sweeps[n]]
            c = int(np.mean([r[tile]["cells"] for r in sweeps[n]]))
            cells.append(f"{ms(v)} ({c} cells)")
        md.append(f"| {tile} | " + " | ".join(cells) + " |")
    md += ["", f"Best tile (highest mean): Khepera {best['fig4_4']:g}, Scitos {best['fig4_5']:g}. Reading ranges (×1000): "
           + "; ".join(f"{TITLES[n].split(' — ')[0]}: {v['min']:.0f}–{v['max']:.0f}, median channel span {v['median_span']:.0f}"
                       for n, v in spans.items()),
           "", "![tile sweep](tile_sweep.png)", "",
           f"Settings: {args.steps} steps per simulated run; test 3 pre-loaded with the first {args.train_steps} steps of each "
           f"Scitos run, scored on {args.test_steps} steps of a Scitos box run with the scenario's noise × {args.noise_factor:g} "
           f"({', '.join(f'{k} {v:g}' for k, v in noise.items() if v)}); window 100; "
           "auto thresholds unless marked; App. B update (α = 0.01) and reward."]
    md.append("")
    md.append(f"Code: {provenance()}.")
    (out / "reproduce.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    if args.doc is not None:
        embed(args.doc, md[2:], out)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=lambda o: None if isinstance(o, float) and math.isnan(o) else str(o)))
    print(f"wrote {out / 'reproduce.md'}")
    bench.record("best_tile", best)
    for name, per in results["experiments"].items():  # against the references of the same runs: Q-learning, trivial
        gap = [s["rows"]["qlearning"]["last10"] - s["rows"]["reversibility"]["last10"] for s in per]
        bench.record(f"{name}: Q-learning minus reversibility, last 10 windows", float(np.mean(gap)))
        if "trivial" in per[0]["rows"]:
            gain = [s["rows"]["reversibility"]["last10"] - s["rows"]["trivial"]["last10"] for s in per]
            bench.record(f"{name}: reversibility minus trivial, last 10 windows", float(np.mean(gain)))
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
