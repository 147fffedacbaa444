"""Robot-style logs: the fully automatic pipeline against the simulator's own (issue 16).

For each scenario (Khepera triangle, Scitos box) and seed, one ``pairs`` run is recorded by
sim_logger's robot-style recorder (``--style robot``: /cmd_vel, /odom, /scan, bumper, no
/revtool/action) together with a *reference* revtool log of the same run (ActionStep per
commanded step with the simulator's collision flag, scans at the step boundaries).

- **reference pipeline**: ``read_steps(reference)`` — the commanded actions from
  /revtool/action, the simulator's collision flag — then ``evaluate``;
- **automatic pipeline**: ``read_with_actions(robot log)`` with the defaults (segment /cmd_vel →
  automatic actions and reverse pairs → labels from the bumper, or from stalls with
  ``--labels stall``) — then ``evaluate`` scored on those derived labels.

Both read the states ×1000 (mm), so Q-learning's tile 168 means the same in both. Printed per
run and as mean ± sd over seeds: steps recovered (a segmented step starts and ends within
0.1 s of a commanded one and its automatic action has the commanded direction), derived
labels agreeing with the simulator's flag on the recovered steps (bumper and stall), and per
method the success rate (mean over all steps, and the final window of 100) and the MCC
(:mod:`revtool.evaluation.metrics`, as ``evaluate`` reports it: "collision predicted" vs the
labels on the steps whose label is known; no prediction counts as "no collision predicted";
printed x100, so "points" compare like the rates) of both pipelines and their difference.

    .venv/bin/python benchmarks/bench_robot_logs.py --steps 2000 --seeds 5 --workers 2
    .venv/bin/python benchmarks/bench_robot_logs.py --quick     # 300 steps, 2 seeds

``--json`` writes the per-run results too; ``--out DIR`` keeps the recorded logs.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import common
import numpy as np
from joblib import Parallel, delayed

from revtool.evaluation import evaluate
from revtool.logs import TopicMap, read_steps
from revtool.logs.messages import collect_topics
from revtool.logs.reader import open_log
from revtool.pairs import read_with_actions
from sim_logger.run import run

SCENARIOS = ("khepera-triangle-v1", "scitos-box-v1")
METHODS = ("reversibility", "reversibility-improved", "qlearning", "trivial")
TOL_NS = 100_000_000


def _record(scenario: str, seed: int, steps: int, folder: str) -> tuple[str, str, float]:
    robot = Path(folder) / f"{scenario}-{steps}-s{seed}-robot.mcap"
    ref = Path(folder) / f"{scenario}-{steps}-s{seed}-reference.mcap"
    t0 = time.process_time()
    run(scenario, "pairs", steps, seed, robot, style="robot", reference=ref, force=True)  # force: a kept --out folder
    return str(robot), str(ref), time.process_time() - t0


def _commanded(ref: str) -> dict[str, np.ndarray]:
    with open_log(Path(ref)) as (reader, _):
        return collect_topics(reader, Path(ref), {"/revtool/action": "action"}, None)["/revtool/action"]


def match(table: Any, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Index of the segmented step matching each commanded step (start and end within 0.1 s), -1 if none."""
    ts, te = table.t, table.meta["step_end"]
    out = np.full(len(start), -1, np.int64)
    for i, (s, e) in enumerate(zip(start, end, strict=True)):
        k = np.flatnonzero((ts < e) & (te > s))
        if len(k) == 1 and abs(ts[k[0]] - s) <= TOL_NS and abs(te[k[0]] - e) <= TOL_NS:
            out[i] = k[0]
    return out


def _scores(table: Any) -> dict[str, dict[str, float]]:
    ev = evaluate(table, methods=METHODS, window=100)
    return {name: {"mean_rate": m["mean_rate"], "final_window": m["final_window_rate"], "mcc": m["mcc"]}
            for name, m in ev.summary()["methods"].items()}  # fmt: skip


def one_run(robot: str, ref: str) -> dict[str, Any]:
    reference = read_steps(ref)
    auto = read_with_actions(robot, TopicMap(scale=1000.0))
    stall = read_steps(robot, TopicMap(scale=1000.0, collision_labels="stall"))
    cmd = _commanded(ref)
    m = match(auto, cmd["start"], cmd["end"])
    ok = m >= 0
    names = reference.action_names()
    auto_names = auto.action_names()
    direction = np.array([ok[i] and auto_names[m[i]][:1] == names[i][:1] for i in range(len(m))])
    ms = match(stall, cmd["start"], cmd["end"])
    oks = ms >= 0
    return {
        "robot": robot, "steps_commanded": len(reference), "steps_segmented": len(auto),
        "recovered": float(direction.mean()),
        "auto_actions": [a["name"] for a in auto.meta["auto_actions"].get("actions", [])],
        "auto_reverse": auto.meta["auto_actions"].get("reverse"),
        "collisions_true": int(reference.collision.sum()),
        "labels_bumper": auto.meta["collision_labels"], "labels_stall": stall.meta["collision_labels"],
        "agree_bumper": float((auto.collision[m[ok]] == cmd["collision"][ok]).mean()),
        "agree_stall": float((stall.collision[ms[oks]] == cmd["collision"][oks]).mean()),
        "reference": _scores(reference), "automatic": _scores(auto), "automatic_stall": _scores(stall),
    }  # fmt: skip


def _fmt(xs: list[float], pct: bool = True) -> str:
    a = np.array(xs) * (100 if pct else 1)
    return f"{a.mean():6.1f} ± {a.std():4.1f}" if pct else f"{a.mean():6.3f} ± {a.std():5.3f}"


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=None)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    bench = common.start(__file__, ap, argv, quick={"steps": 300, "seeds": 2})
    args = bench.args
    results: dict[str, list[dict[str, Any]]] = {}
    with bench.folder() as folder:
        tmp = str(folder)
        jobs = [(sc, seed) for sc in SCENARIOS for seed in range(1, args.seeds + 1)]
        t0 = time.perf_counter()
        logs = Parallel(n_jobs=args.workers)(delayed(_record)(sc, seed, args.steps, tmp) for sc, seed in jobs)
        sim_cpu = sum(c for _, _, c in logs)
        print(f"simulated {len(jobs)} runs x {args.steps} steps: {time.perf_counter() - t0:.0f} s wall, {sim_cpu:.0f} s CPU")
        rows = Parallel(n_jobs=args.workers)(delayed(one_run)(robot, ref) for robot, ref, _ in logs)
        for (sc, _), row in zip(jobs, rows, strict=True):
            results.setdefault(sc, []).append(row)
    for sc, rs in results.items():
        print(f"\n== {sc}: {len(rs)} seeds x {args.steps} steps, pairs pattern")
        print(f"  steps segmented {[r['steps_segmented'] for r in rs]} of {[r['steps_commanded'] for r in rs]} commanded")
        print(f"  automatic actions (seed 1): {rs[0]['auto_actions']}  reverse pairs: {rs[0]['auto_reverse']}")
        print(f"  recovered steps (start/end within 0.1 s, same direction): {_fmt([r['recovered'] for r in rs])} %")
        print(f"  derived labels agree with the simulator's flag: bumper {_fmt([r['agree_bumper'] for r in rs])} %,"
              f" stall {_fmt([r['agree_stall'] for r in rs])} %")
        print(f"  labels (seed 1): {rs[0]['labels_bumper']} | {rs[0]['labels_stall']}")
        print(f"  {'method':24s} {'metric':13s} {'reference':>15s} {'automatic':>15s} {'diff':>14s} {'auto (stall)':>15s}")
        for meth in METHODS:
            for key, pct in (("mean_rate", True), ("final_window", True), ("mcc", True)):
                ref_v = [r["reference"][meth][key] for r in rs]
                aut_v = [r["automatic"][meth][key] for r in rs]
                st_v = [r["automatic_stall"][meth][key] for r in rs]
                diff = [a - b for a, b in zip(aut_v, ref_v, strict=True)]
                print(f"  {meth:24s} {key:13s} {_fmt(ref_v, pct):>15s} {_fmt(aut_v, pct):>15s} {_fmt(diff, pct):>14s} {_fmt(st_v, pct):>15s}")
    bench.record("runs", results)
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
