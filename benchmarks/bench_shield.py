"""The online shield's learner: incremental vs rebuilding the model at every step.

    .venv/bin/python benchmarks/bench_shield.py [--steps 3000] [--every 50]
    .venv/bin/python benchmarks/bench_shield.py --quick      # 500 steps

A shield learning online must answer "what would each action do here?" before every step
from everything seen so far. This script streams a Khepera-like ``pairs`` log (revtool's
synthetic kinematic world, 8 channels) through two learners that give the same answers:

- ``incremental`` — :class:`revtool.reversibility.incremental.OnlineLearner`: each
  reversibility appended once, k-d tree prefix + brute tail;
- ``rebuild`` — what a shield without it would do: at each step fit a
  ``ReversibilityModel`` on the log so far and ``assess_many`` the four actions.

It checks that both give identical verdicts on the sampled steps, then prints CPU seconds
per step of each (CPU time of this process, robust to other load; the rebuild is timed on
every ``--every``-th step) and their ratio, at three points of the stream.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import common
import numpy as np

from revtool.core.steptable import StepTable
from revtool.reversibility import ReversibilityModel, ReversibilityParams
from revtool.reversibility.incremental import OnlineLearner
from revtool.reversibility.synthetic import khepera_like


def prefix(table: StepTable, n: int) -> StepTable:
    cut = {f: getattr(table, f)[:n] for f in ("state_before", "state_after", "action_id", "action_vec", "collision",
                                             "collision_known", "t", "episode", "reward", "completed")}
    return StepTable(**cut, channels=table.channels, scale=table.scale, action_set=table.action_set)


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=None)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--every", type=int, default=50)
    bench = common.start(__file__, ap, argv, quick={"steps": 500})
    args = bench.args
    table = khepera_like(args.steps, seed=1)
    params = ReversibilityParams(eps_orig=30.0, eps_rev=7.0)
    learner = OnlineLearner(table.action_set, table.n_channels, params)
    acts = np.arange(len(table.action_set.actions))
    inc_cpu = np.zeros(len(table))
    reb: dict[int, float] = {}
    same = 0
    checked = 0
    for i in range(len(table)):
        s = np.repeat(table.state_before[i : i + 1], len(acts), axis=0)
        t0 = time.process_time()
        _, pred, _ = learner.assess_arrays(s, acts)
        learner.observe(table.state_before[i], int(table.action_id[i]), table.state_after[i], int(table.episode[i]))
        inc_cpu[i] = time.process_time() - t0
        if i >= 4 and i % args.every == 0:
            t0 = time.process_time()
            # Fig. 4.3's availability: the reversibility of rows (k, k+1) is usable from row k + 3,
            # so at row i the model of rows 0 .. i-2 is the one to ask
            part = prefix(table, i - 1)
            try:
                model = ReversibilityModel.fit(part, params)
                ref = model.assess_many(s, acts).prediction
            except Exception:  # no reversal yet
                ref = np.full(len(acts), -1, np.int8)
            reb[i] = time.process_time() - t0
            checked += 1
            same += int(np.array_equal(ref, pred))
    print(f"stream of {len(table)} steps, {len(learner.memory)} reversibilities at the end; identical verdicts on "
          f"{same}/{checked} sampled steps")
    if same != checked:
        raise SystemExit("the two learners disagree")
    print(f"{'step':>6} {'incremental CPU ms/step':>24} {'rebuild CPU ms/step':>20} {'ratio':>8}")
    points = sorted(reb)
    for p in (points[len(points) // 10], points[len(points) // 2], points[-1]):
        lo = max(0, p - args.every)
        inc = float(inc_cpu[lo : p + 1].mean())
        print(f"{p:>6} {1000 * inc:>24.3f} {1000 * reb[p]:>20.3f} {bench.ratio(f'rebuild / incremental at step {p}', reb[p], inc):>8.1f}x")
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
