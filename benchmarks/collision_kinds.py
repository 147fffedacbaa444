"""Which collisions the self-supervised methods miss, beside the supervised ceiling (issue 14).

On compare_methods' runs of one scenario (pre-loaded: the training run of seed s + 1000,
then the test run of seed s, the scenario's pattern in compare_methods, ``pairs`` but for
scitos-room-v1), it splits the collision steps into *grazing*
contacts (the commanded motion still completed, ``completed >= 0.99``: by the thesis'
definition a reversal can restore them) and *stalls*, and prints each method's recall on
both, its false-alarm rate and how many collisions got no prediction at all.

    .venv/bin/python benchmarks/collision_kinds.py [--scenario khepera-triangle-v1] [--seeds 5] [--steps 600]
        [--methods reversibility,per-action-robust,...] [--first-seed 1]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from compare_methods import TRAIN_SEED_OFFSET, _simulate, run_of

METHODS = ("reversibility", "per-action-thresholds", "channel-relevance", "supervised")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="khepera-triangle-v1")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed + seeds - 1 (to split a run)")
    ap.add_argument("--methods", default=",".join(METHODS), help="registry names, comma-separated")
    ap.add_argument("--steps", type=int, default=None,
                    help="steps of each test and training run (default: compare_methods' test steps of the scenario)")
    ap.add_argument("--logs", type=Path, default=None, help="folder of compare_methods' logs (default: a temporary one)")
    args = ap.parse_args(argv)

    from revtool import evaluation as ev
    from revtool.logs import read_steps

    methods = tuple(m for m in args.methods.split(",") if m)
    counts = {m: np.zeros(7, dtype=np.int64) for m in methods}  # graze hit, graze, stall hit, stall, fa, free, no-pred
    grazing_share = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.logs or Path(tmp)
        pattern, default_steps, _ = run_of(args.scenario)
        args.steps = args.steps or default_steps
        seeds = range(args.first_seed, args.first_seed + args.seeds)
        for seed in seeds:
            test = read_steps(_simulate(args.scenario, pattern, args.steps, seed, folder))
            train = read_steps(_simulate(args.scenario, pattern, args.steps, seed + TRAIN_SEED_OFFSET, folder))
            result = ev.evaluate(test, methods=list(methods), context=ev.MethodContext(train=train, seed=seed))
            col = test.collision.astype(bool)
            graze, stall = col & (test.completed >= 0.99), col & (test.completed < 0.99)
            grazing_share.append(graze.sum() / max(col.sum(), 1))
            for m in methods:
                p = result.runs[m].prediction
                hit = p == 1
                counts[m] += [(hit & graze).sum(), graze.sum(), (hit & stall).sum(), stall.sum(), (hit & ~col).sum(),
                              (~col).sum(), ((p == -1) & col).sum()]
    print(f"{args.scenario}, seeds {seeds.start}-{seeds.stop - 1} x {args.steps} steps ({pattern}), pre-loaded: grazing contacts are "
          f"{np.mean(grazing_share):.3f} of the collisions (per seed {np.round(grazing_share, 3).tolist()})")
    print(f"{'method':24s} {'recall grazing':>16s} {'recall stalls':>15s} {'false alarms':>13s} {'collisions w/o prediction':>26s}")
    for m, (gh, g, sh, s, fa, free, nopred) in counts.items():
        print(f"{m:24s} {gh:>6d}/{g:<4d} {gh / max(g, 1):.3f} {sh:>5d}/{s:<4d} {sh / max(s, 1):.3f} {fa / max(free, 1):>13.3f} "
              f"{nopred:>20d}/{g + s}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
