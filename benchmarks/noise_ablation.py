"""Why the self-supervised methods stay near the trivial reference on l-arena-v1 (issue 14): an ablation.

compare_methods' pre-loaded setting (``pairs``; the training run of seed s + 1000, then the
test run of seed s) on the shipped scenario and on the same scenario with parts of its
actuation noise set to 0 (``sim_logger.run``'s ``noise`` override, the keys of the
scenario's ``[noise]`` table; the range noise stays), each at every ``--steps`` length.
Per variant it prints the collision rate, the share of collisions on rotations, each
method's balanced accuracy (mean ± sd over the seeds; trivial = 0.5), per action the
collisions caught and the false-alarm rate (free steps predicted as collisions), and the
first seed's per-action ε_rev of ``per-action-robust`` (its rule, the global ε_rev and,
for a one-mode action, the robust cut; ``per-action-thresholds`` uses the global one there).

    .venv/bin/python benchmarks/noise_ablation.py [--scenario l-arena-v1] [--seeds 5] [--steps 600,2400]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from compare_methods import TRAIN_SEED_OFFSET, _simulate

METHODS = ("reversibility", "per-action-thresholds", "per-action-robust", "channel-relevance", "supervised")
VARIANTS: dict[str, dict[str, float] | None] = {
    "shipped noise": None,
    "rotation noise 0": {"rot_std": 0.0},
    "actuation noise 0": {"trans_std": 0.0, "rot_std": 0.0},
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="l-arena-v1")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", default="600,2400", help="run lengths (test and training runs), comma-separated")
    ap.add_argument("--logs", type=Path, default=None, help="folder for the simulated logs (default: a temporary one)")
    args = ap.parse_args(argv)

    from revtool import evaluation as ev
    from revtool.logs import read_steps

    lengths = [int(x) for x in args.steps.split(",") if x.strip()]
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.logs or Path(tmp)
        for steps in lengths:
            for variant, noise in VARIANTS.items():
                ba: dict[str, list[float]] = {m: [] for m in METHODS}
                per = {m: np.zeros((0, 4), np.int64) for m in METHODS}  # per action: hit, collisions, false alarms, free
                rates, rot_share, eps = [], [], ""
                for seed in range(1, args.seeds + 1):
                    test = read_steps(_simulate(args.scenario, "pairs", steps, seed, folder, noise))
                    train = read_steps(_simulate(args.scenario, "pairs", steps, seed + TRAIN_SEED_OFFSET, folder, noise))
                    result = ev.evaluate(test, methods=list(METHODS), context=ev.MethodContext(train=train, seed=seed))
                    summary = result.summary()["methods"]
                    names = test.action_set.names if test.action_set else ()
                    col = test.collision.astype(bool)
                    rotation = np.abs(test.action_vec[:, 1]) > 0
                    rates.append(col.mean())
                    rot_share.append((col & rotation).sum() / max(col.sum(), 1))
                    if seed == 1:
                        thresholds = summary["per-action-robust"]["info"]["thresholds"]["per_action"]
                        eps = "; ".join(f"{a} {t['eps_rev']['value']:.1f}" + (f" (global {t['eps_rev']['global']:.1f}, cut "
                                        f"{t['eps_rev']['cut']:.1f})" if "cut" in t["eps_rev"] else " (own two-mode cut)"
                                        if "separability" in t["eps_rev"] else " (global)")
                                        for a, t in thresholds.items())
                    for m in METHODS:
                        ba[m].append(summary[m]["balanced_accuracy"])
                        hit = result.runs[m].prediction == 1
                        rows = [[(hit & col & (test.action_id == a)).sum(), (col & (test.action_id == a)).sum(),
                                 (hit & ~col & (test.action_id == a)).sum(), (~col & (test.action_id == a)).sum()]
                                for a in range(len(names))]
                        per[m] = per[m] + np.array(rows) if len(per[m]) else np.array(rows)
                print(f"== {args.scenario}, {variant} {noise or ''}, {args.seeds} seeds x {steps} steps (pre-loaded): "
                      f"collision rate {np.mean(rates):.3f}, rotations {np.mean(rot_share):.2f} of the collisions")
                for m in METHODS:
                    acts = "  ".join(f"{names[a]} {h}/{c} FA {fa / max(free, 1):.3f}" for a, (h, c, fa, free) in enumerate(per[m]))
                    print(f"  {m:22s} bal. acc. {np.mean(ba[m]):.3f} ± {np.std(ba[m], ddof=1):.3f} ({np.mean(ba[m]) - 0.5:+.3f})"
                          f"   caught / FA per action: {acts}", flush=True)
                print(f"  seed 1, per-action-robust eps_rev: {eps}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
