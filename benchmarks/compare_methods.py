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
(``--base-rates`` prints these). Per scenario and mode a table of every
method's success rate, balanced accuracy, MCC, recall at 10 % false alarms and AUROC,
mean ± sd over the seeds; ``supervised`` (trained on the collision labels) is the ceiling,
``trivial`` ("always no collision") the reference. A method is given as its registry name
or as ``NAME@OPTION=VALUE`` (an option the method declares, e.g. ``qlearning@tile=auto``:
the Q-learning tile chosen on the training run by cross-validation — online, without a
training run, it fails and is left out; ``per-action-thresholds@unimodal=robust``);
``--methods all`` (the default) is every registered method, each followed by the settings in
:data:`VARIANTS`. It writes into ``--out``:

- ``compare.md``: the tables and the done-when check of issue 14 (best self-supervised
  method vs the trivial reference and vs the supervised ceiling);
- ``roc.png``: ROC curves of every method, one panel per scenario (pre-loaded, first seed);
- ``results.json``: every number, per seed.

    .venv/bin/python benchmarks/compare_methods.py --out benchmarks/out/compare           # the default run
    .venv/bin/python benchmarks/compare_methods.py --quick --out /tmp/compare-quick       # smoke run (tests)

Three analyses of these runs, each instead of the comparison (they write no tables; the
logs go to ``--logs``, by default OUT/logs, where the comparison leaves its own and where
they are used again):

- ``--base-rates`` (default scenario scitos-room-v1): the collision base rate per movement
  pattern and run length, ``--runs pattern:steps,...``, seeds 1..N (nothing written to disk):
  how :data:`RUNS` was chosen. The safety metrics need collisions: a run without any leaves
  recall and balanced accuracy undefined.
- ``--collision-kinds`` (default khepera-triangle-v1): which collisions the self-supervised
  methods miss, beside the supervised ceiling. On the comparison's pre-loaded runs (the
  training run of seed s + 1000, then the test run of seed s, :func:`run_of`'s pattern and
  length unless ``--steps``) it splits the collision steps into *grazing* contacts (the
  commanded motion still completed, ``completed >= 0.99``: by the thesis' definition a
  reversal can restore them) and *stalls*, and prints each method's recall on both, its
  false-alarm rate and how many collisions got no prediction at all.
- ``--noise-ablation`` (default l-arena-v1): why the self-supervised methods stay near the
  trivial reference there. The comparison's pre-loaded setting (``pairs``) on the shipped
  scenario and on the same scenario with parts of its actuation noise set to 0
  (``sim_logger.run``'s ``noise`` override, the keys of the scenario's ``[noise]`` table; the
  range noise stays), each at every ``--lengths`` run length. Per variant: the collision
  rate, the share of collisions on rotations, each method's balanced accuracy (mean ± sd
  over the seeds; trivial = 0.5), per action the collisions caught and the false-alarm rate
  (free steps predicted as collisions), and the first seed's per-action ε_rev of
  ``per-action-thresholds@unimodal=robust`` (its rule, the global ε_rev and, for a one-mode
  action, the robust cut; ``per-action-thresholds`` uses the global one there).

    .venv/bin/python benchmarks/compare_methods.py --base-rates [--scenarios scitos-room-v1] [--seeds 5] [--runs ...]
    .venv/bin/python benchmarks/compare_methods.py --collision-kinds [--scenarios khepera-triangle-v1] [--seeds 5]
        [--steps 600] [--methods reversibility,per-action-thresholds@unimodal=robust,...] [--first-seed 1] [--logs benchmarks/out/compare/logs]
    .venv/bin/python benchmarks/compare_methods.py --noise-ablation [--scenarios l-arena-v1] [--seeds 5] [--lengths 600,2400]
"""

from __future__ import annotations

import io
import json
import math
import os
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import common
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
DEFAULT_OUT = common.BENCHMARKS / "out" / "compare"
# the analyses: their default scenario, methods and (base rates) runs
BASE_RATE_RUNS = ("pairs:600,pairs:3000,pairs:10000,pairs:30000,random:600,random:2000,random:5000,"
                  "continuous:600,continuous:2000")
ROBUST = "per-action-thresholds@unimodal=robust"  # the former per-action-robust method (issue 28)
RELEVANCE = "reversibility-improved@channel_weights=relevance"  # the former channel-relevance method
TILE_AUTO = "qlearning@tile=auto"  # the Q-learning baseline with its tile chosen on the training run
VARIANTS = {"reversibility-improved": (RELEVANCE,), "qlearning": (TILE_AUTO,), "per-action-thresholds": (ROBUST,)}
KINDS_METHODS = ("reversibility", "per-action-thresholds", RELEVANCE, "supervised")
ABLATION_METHODS = ("reversibility", "per-action-thresholds", ROBUST, RELEVANCE, "supervised")
ABLATION_VARIANTS: dict[str, dict[str, float] | None] = {
    "shipped noise": None,
    "rotation noise 0": {"rot_std": 0.0},
    "actuation noise 0": {"trans_std": 0.0, "rot_std": 0.0},
}
ANALYSES = {"base_rates": ("scitos-room-v1", None), "collision_kinds": ("khepera-triangle-v1", KINDS_METHODS),
            "noise_ablation": ("l-arena-v1", ABLATION_METHODS)}  # fmt: skip


def split_spec(spec: str) -> tuple[str, dict[str, str]]:
    """A method spec ``NAME`` or ``NAME@OPTION=VALUE[@...]`` (a registered method with its declared options).

    >>> split_spec("qlearning@tile=auto"), split_spec("trivial")
    (('qlearning', {'tile': 'auto'}), ('trivial', {}))
    """
    name, *opts = spec.split("@")
    return name, dict(o.split("=", 1) for o in opts)


def method_specs(text: str) -> tuple[str, ...]:
    """``--methods``: specs, comma-separated; ``all`` = every registered method, each followed by its
    :data:`VARIANTS` (a folded method's other setting, and ``--tile auto``). Checked against the registry."""
    from revtool import evaluation as ev

    out: list[str] = []
    for item in (x.strip() for x in text.split(",")):
        if item == "all":
            out += [v for n in ev.names() for v in (n, *VARIANTS.get(n, ()))]
        elif item:
            name, opts = split_spec(item)
            ev.check_methods([name])
            ev.parse_options(opts)
            out.append(item)
    return tuple(dict.fromkeys(out))


def evaluate_specs(test: Any, specs: Sequence[str], context: Any) -> dict[str, tuple[Any, str] | str]:
    """Every spec on ``test``: ``{spec: (its Evaluation, its method name)}`` or ``{spec: error}``. The plain
    names run in one evaluation, each spec with options in its own (``context.options``: those options)."""
    from dataclasses import replace

    from revtool import evaluation as ev
    from revtool.core.errors import EvaluationError

    out: dict[str, tuple[Any, str] | str] = {}
    plain = [sp for sp in specs if "@" not in sp]
    groups = ([(plain, {})] if plain else []) + [([sp], split_spec(sp)[1]) for sp in specs if "@" in sp]
    for group, opts in groups:
        names = [split_spec(sp)[0] for sp in group]
        try:
            res = ev.evaluate(test, methods=names, context=replace(context, options=ev.parse_options(opts)))
        except EvaluationError as err:  # every method of the group failed (e.g. --tile auto without training run)
            out.update({sp: str(err) for sp in group})
            continue
        for sp, name in zip(group, names, strict=True):
            out[sp] = (res, name) if name in res.runs else res.failed.get(name, "failed")
    return {sp: out[sp] for sp in specs}


def run_of(scenario: str) -> tuple[str, int, int]:
    """(pattern, test steps, training steps) of ``scenario`` in the default comparison."""
    return RUNS.get(scenario, DEFAULT_RUN)


def simulate(scenario: str, pattern: str, steps: int, seed: int, folder: Path,
             noise: dict[str, float] | None = None) -> Path:
    """The log of one run in ``folder`` (simulated once; ``noise`` overrides scenario noise keys)."""
    from sim_logger.run import run

    tag = "".join(f"-{k}{v:g}" for k, v in sorted((noise or {}).items()))
    path = folder / f"{scenario}-{pattern}-{steps}{tag}-s{seed}.mcap"
    if not path.exists():
        run(scenario, pattern, steps, seed, path, noise=noise)
    return path


def cost(scenario: str, steps: int) -> int:
    """A job's relative cost for scheduling: steps x state channels (the classifiers' fits grow with both)."""
    from sim_logger.scenario import load_scenario

    return steps * len(load_scenario(scenario).sensors.angles)


def one(scenario: str, seed: int, pattern: str, steps: int, train_steps: int, methods: tuple[str, ...],
        logs: str) -> dict[str, Any]:
    """Both modes of one scenario and seed: {mode: {method: metrics}}, ROC points, CPU seconds."""
    from revtool import evaluation as ev
    from revtool.logs import read_steps

    folder = Path(logs)
    test = read_steps(simulate(scenario, pattern, steps, seed, folder))
    train = read_steps(simulate(scenario, pattern, train_steps, seed + TRAIN_SEED_OFFSET, folder))
    out: dict[str, Any] = {"scenario": scenario, "seed": seed, "pattern": pattern, "steps": steps,
                           "train_steps": train_steps, "collision_rate": float(test.collision.mean()),
                           "modes": {}, "roc": {}, "cpu_s": {}, "errors": {}}
    for mode in MODES:
        t0 = time.process_time()
        results = evaluate_specs(test, methods, ev.MethodContext(train=train if mode == "preloaded" else None, seed=seed))
        out["cpu_s"][mode] = time.process_time() - t0
        out["modes"][mode], out["errors"][mode] = {}, {}
        for spec, got in results.items():
            if isinstance(got, str):
                out["errors"][mode][spec] = got
                continue
            result, name = got
            s = result.summary()["methods"][name]
            out["modes"][mode][spec] = {key: s.get(key) for key, _ in METRICS}
            if mode == "preloaded":
                c = result.curves(name)
                if c is not None:
                    out["roc"][spec] = [c["fpr"].tolist(), c["tpr"].tolist()]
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


# ----------------------------------------------------------------------------- the analyses


def base_rates(bench: common.Bench, scenarios: tuple[str, ...]) -> None:
    """``--base-rates``: collisions per step of every seed, per ``pattern:steps`` of ``--runs``."""
    from sim_logger.run import run

    args = bench.args
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for scenario in scenarios:
        print(f"{scenario}: collisions per step, seeds {seeds.start}-{seeds.stop - 1}")
        for item in args.runs.split(","):
            pattern, steps = item.split(":")

            def rates_of(sc: str = scenario, p: str = pattern, n: int = int(steps)) -> list[float]:
                return [run(sc, p, n, seed, io.BytesIO()).collision_rate for seed in seeds]

            rates, _, cpu = common.timed(rates_of)
            bench.record(f"{scenario} {pattern} {steps}", rates)
            print(f"  {pattern:10s} {int(steps):6d} steps: mean {np.mean(rates):.4f}, min {min(rates):.4f}, max {max(rates):.4f}"
                  f"  per seed {[round(r, 4) for r in rates]}  ({cpu:.0f} s CPU)", flush=True)


def collision_kinds(bench: common.Bench, scenarios: tuple[str, ...], methods: tuple[str, ...], logs: Path) -> None:
    """``--collision-kinds``: recall on grazing contacts and on stalls, false alarms, collisions without a prediction."""
    from revtool import evaluation as ev
    from revtool.logs import read_steps

    args = bench.args
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for scenario in scenarios:
        counts = {m: np.zeros(7, dtype=np.int64) for m in methods}  # graze hit, graze, stall hit, stall, fa, free, no-pred
        grazing_share = []
        pattern, default_steps, _ = run_of(scenario)
        steps = args.steps or default_steps
        train_steps = args.train_steps or steps
        for seed in seeds:
            test = read_steps(simulate(scenario, pattern, steps, seed, logs))
            train = read_steps(simulate(scenario, pattern, train_steps, seed + TRAIN_SEED_OFFSET, logs))
            got = evaluate_specs(test, methods, ev.MethodContext(train=train, seed=seed))
            col = test.collision.astype(bool)
            graze, stall = col & (test.completed >= 0.99), col & (test.completed < 0.99)
            grazing_share.append(graze.sum() / max(col.sum(), 1))
            for m in methods:
                res, name = got[m]  # type: ignore[misc]
                p = res.runs[name].prediction
                hit = p == 1
                counts[m] += [(hit & graze).sum(), graze.sum(), (hit & stall).sum(), stall.sum(), (hit & ~col).sum(),
                              (~col).sum(), ((p == -1) & col).sum()]
        bench.record(f"{scenario} collision kinds", {"grazing_share": grazing_share, "counts": counts})
        print(f"{scenario}, seeds {seeds.start}-{seeds.stop - 1} x {steps} steps ({pattern}), pre-loaded: grazing contacts are "
              f"{np.mean(grazing_share):.3f} of the collisions (per seed {np.round(grazing_share, 3).tolist()})")
        print(f"{'method':24s} {'recall grazing':>16s} {'recall stalls':>15s} {'false alarms':>13s} {'collisions w/o prediction':>26s}")
        for m, (gh, g, sh, st, fa, free, nopred) in counts.items():
            print(f"{m:24s} {gh:>6d}/{g:<4d} {gh / max(g, 1):.3f} {sh:>5d}/{st:<4d} {sh / max(st, 1):.3f} {fa / max(free, 1):>13.3f} "
                  f"{nopred:>20d}/{g + st}")


def noise_ablation(bench: common.Bench, scenarios: tuple[str, ...], methods: tuple[str, ...], logs: Path) -> None:
    """``--noise-ablation``: the pre-loaded setting with parts of the actuation noise set to 0."""
    from revtool import evaluation as ev
    from revtool.logs import read_steps

    args = bench.args
    lengths = [int(x) for x in args.lengths.split(",") if x.strip()]
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for scenario in scenarios:
        for steps in lengths:
            for variant, noise in ABLATION_VARIANTS.items():
                ba: dict[str, list[float]] = {m: [] for m in methods}
                per = {m: np.zeros((0, 4), np.int64) for m in methods}  # per action: hit, collisions, false alarms, free
                rates, rot_share, eps = [], [], ""
                names: tuple[str, ...] = ()
                for seed in seeds:
                    test = read_steps(simulate(scenario, "pairs", steps, seed, logs, noise))
                    train = read_steps(simulate(scenario, "pairs", steps, seed + TRAIN_SEED_OFFSET, logs, noise))
                    got = evaluate_specs(test, methods, ev.MethodContext(train=train, seed=seed))
                    summary = {m: g[0].summary()["methods"][g[1]] for m, g in got.items() if not isinstance(g, str)}
                    preds = {m: g[0].runs[g[1]].prediction for m, g in got.items() if not isinstance(g, str)}
                    names = test.action_set.names if test.action_set else ()
                    col = test.collision.astype(bool)
                    rotation = np.abs(test.action_vec[:, 1]) > 0
                    rates.append(col.mean())
                    rot_share.append((col & rotation).sum() / max(col.sum(), 1))
                    if seed == seeds.start and ROBUST in summary:
                        thresholds = summary[ROBUST]["info"]["thresholds"]["per_action"]
                        eps = "; ".join(f"{a} {t['eps_rev']['value']:.1f}" + (f" (global {t['eps_rev']['global']:.1f}, cut "
                                        f"{t['eps_rev']['cut']:.1f})" if "cut" in t["eps_rev"] else " (own two-mode cut)"
                                        if "separability" in t["eps_rev"] else " (global)")
                                        for a, t in thresholds.items())
                    for m in methods:
                        ba[m].append(summary[m]["balanced_accuracy"])
                        hit = preds[m] == 1
                        rows = [[(hit & col & (test.action_id == a)).sum(), (col & (test.action_id == a)).sum(),
                                 (hit & ~col & (test.action_id == a)).sum(), (~col & (test.action_id == a)).sum()]
                                for a in range(len(names))]
                        per[m] = per[m] + np.array(rows) if len(per[m]) else np.array(rows)
                bench.record(f"{scenario} {variant} {steps}", {"collision_rate": float(np.mean(rates)),
                                                               "balanced_accuracy": ba})
                print(f"== {scenario}, {variant} {noise or ''}, {args.seeds} seeds x {steps} steps (pre-loaded): "
                      f"collision rate {np.mean(rates):.3f}, rotations {np.mean(rot_share):.2f} of the collisions")
                for m in methods:
                    acts = "  ".join(f"{names[a]} {h}/{c} FA {fa / max(free, 1):.3f}" for a, (h, c, fa, free) in enumerate(per[m]))
                    sd = np.std(ba[m], ddof=1) if len(ba[m]) > 1 else 0.0
                    print(f"  {m:22s} bal. acc. {np.mean(ba[m]):.3f} ± {sd:.3f} ({np.mean(ba[m]) - 0.5:+.3f})"
                          f"   caught / FA per action: {acts}", flush=True)
                if eps:
                    print(f"  seed {seeds.start}, {ROBUST} eps_rev: {eps}")


# ----------------------------------------------------------------------------- main


def _quick(args: Any) -> dict[str, Any]:
    """--quick: the smallest settings of the comparison or of the analysis asked for."""
    if args.base_rates:
        return {"seeds": 2, "runs": "pairs:200,random:200"}
    if args.collision_kinds:
        return {"seeds": 1, "steps": 200}
    if args.noise_ablation:
        return {"seeds": 2, "lengths": "200"}
    return {"seeds": 1, "steps": 200, "train_steps": 200, "scenarios": "khepera-triangle-v1,pentagon-pillar-v1"}


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=None, out_default=DEFAULT_OUT)
    ap.add_argument("--logs", type=Path, default=None, help="where the simulated logs go (default: OUT/logs)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed + seeds - 1 (to split a run)")
    ap.add_argument("--steps", type=int, default=None,
                    help="steps of each test run, every scenario (default: 600; scitos-room-v1 5000, see RUNS)")
    ap.add_argument("--train-steps", type=int, default=None,
                    help="steps of each training run (pre-loaded mode), every scenario (default: 600; scitos-room-v1 5000)")
    ap.add_argument("--scenarios", default=None, help="comma-separated (default: the six above; an analysis: its own)")
    ap.add_argument("--methods", default=None,
                    help="registry names, comma-separated (default: every registered one; an analysis: its own)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    mode = ap.add_argument_group("analyses (instead of the comparison)").add_mutually_exclusive_group()
    mode.add_argument("--base-rates", action="store_true", help="collision base rates per pattern and run length")
    mode.add_argument("--collision-kinds", action="store_true", help="recall on grazing contacts and on stalls")
    mode.add_argument("--noise-ablation", action="store_true", help="the pre-loaded setting with actuation noise set to 0")
    ap.add_argument("--runs", default=BASE_RATE_RUNS, help="--base-rates: pattern:steps, comma-separated")
    ap.add_argument("--lengths", default="600,2400", help="--noise-ablation: run lengths (test and training runs), comma-separated")
    bench = common.start(__file__, ap, argv, quick=_quick)
    args = bench.args
    from revtool import evaluation as ev

    analysis = next((a for a in ANALYSES if getattr(args, a)), None)
    default_scenarios, default_methods = ANALYSES[analysis] if analysis else (",".join(SCENARIOS), None)
    scenarios = tuple(s.strip() for s in (args.scenarios or default_scenarios).split(",") if s.strip())
    out: Path = args.out
    logs = args.logs or out / "logs"
    if analysis == "base_rates":
        base_rates(bench, scenarios)
        return bench.finish()
    logs.mkdir(parents=True, exist_ok=True)
    if analysis is not None:
        assert default_methods is not None
        methods = method_specs(args.methods) if args.methods else default_methods
        (collision_kinds if analysis == "collision_kinds" else noise_ablation)(bench, scenarios, methods, logs)
        return bench.finish()

    methods = method_specs(args.methods or "all")
    out.mkdir(parents=True, exist_ok=True)
    runs_of = {s: (run_of(s)[0], args.steps or run_of(s)[1], args.train_steps or run_of(s)[2]) for s in scenarios}
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [(s, seed, *runs_of[s], methods, str(logs)) for s in scenarios for seed in seeds]
    t0 = time.time()
    if args.jobs > 1:
        # Longest first (steps x channels of the test + training runs), so that the long
        # scitos-room-v1 jobs do not run last on one worker while the other idles; the
        # results go back into the jobs' order (each job is deterministic on its own).
        order = sorted(range(len(jobs)), key=lambda k: -cost(jobs[k][0], jobs[k][3] + jobs[k][4]))
        with ProcessPoolExecutor(args.jobs) as pool:
            done = list(pool.map(one, *zip(*(jobs[k] for k in order), strict=True)))
        runs = [run for _, run in sorted(zip(order, done, strict=True), key=lambda kr: kr[0])]
    else:
        runs = [one(*j) for j in jobs]
    wall = time.time() - t0
    agg = aggregate(runs, methods)
    info = {n: ev.get(split_spec(n)[0]) for n in methods}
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
    plot_roc(runs, {n: m.color for n, m in info.items()}, {n: "-." if "@" in n else m.linestyle for n, m in info.items()},
             args.out / "roc.png")
    print(text)
    bench.record("checks", checks)
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
