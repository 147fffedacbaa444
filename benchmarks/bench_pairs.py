"""Speed of reverse-pair identification (bar: 10^5 steps of 421 beams in seconds; docs/benchmarks.md).

Builds a synthetic ``continuous`` run (a robot in a rectangular room, 421 analytic laser
ranges: ray / wall intersections, the scan model of tests/test_pairs.py; sensing and
actuation noise), runs the whole
vectorized analysis (``revtool.pairs.identify_pairs``: single actions, TT/RR/RT-TR pairs,
thresholds, Spearman, fits) and times it; then runs a naive per-pair Python loop (one
numpy call per step and per pair, the way the thesis iterated through its log file) on a
prefix, checks it gives the same d_rev values there, and prints the speed-up of the
vectorized pipeline over the naive loop extrapolated to all steps.

    .venv/bin/python benchmarks/bench_pairs.py [--steps 100000] [--beams 421] [--prefix 5000]
    .venv/bin/python benchmarks/bench_pairs.py --quick     # 5000 steps, prefix 1000
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import common
import numpy as np

from revtool.core.steptable import StepTable
from revtool.pairs import identify_pairs
from revtool.pairs.synthetic import room_scans


def continuous_run(n: int, beams: int, seed: int = 0) -> StepTable:
    """A §4.1.2-style random run in a 40 x 40 m room (scans built in chunks)."""
    rng = np.random.default_rng(seed)
    width = height = 40.0
    is_t = rng.random(n) < 0.5
    vec = np.zeros((n, 2))
    vec[is_t, 0] = rng.uniform(-1.0, 1.0, is_t.sum())
    vec[~is_t, 1] = rng.uniform(-1.57, 1.57, (~is_t).sum())
    pose = np.zeros((n + 1, 3))
    x, y, th = width / 2, height / 2, 0.0
    pose[0] = (x, y, th)
    noise = 1 + 0.01 * rng.standard_normal((n, 2))
    for i in range(n):
        d = vec[i, 0] * noise[i, 0]
        nx, ny = x + d * math.cos(th), y + d * math.sin(th)
        if 0.4 < nx < width - 0.4 and 0.4 < ny < height - 0.4:  # else stall: the step does nothing
            x, y = nx, ny
        th += vec[i, 1] * noise[i, 1]
        pose[i + 1] = (x, y, th)
    scans = np.empty((n + 1, beams))
    for lo in range(0, n + 1, 8192):
        hi = min(n + 1, lo + 8192)
        scans[lo:hi] = room_scans(pose[lo:hi, 0], pose[lo:hi, 1], pose[lo:hi, 2], width=width, height=height, beams=beams)
    scans += 0.005 * rng.standard_normal(scans.shape)
    return StepTable(
        state_before=scans[:-1], state_after=scans[1:], action_id=np.full(n, -1), action_vec=vec,
        collision=np.zeros(n, bool), collision_known=np.ones(n, bool), t=np.arange(n, dtype=np.int64),
        episode=np.zeros(n, np.int64), channels=tuple(f"s{i}" for i in range(beams)),
    )  # fmt: skip


def naive_distances(tab: StepTable, prefix: int) -> tuple[list[float], list[float]]:
    """Per-step and per-pair Manhattan d_rev, one Python iteration each (the reference)."""
    single, pairs = [], []
    for i in range(prefix):
        v = tab.action_vec[i]
        if (v[0] != 0) != (v[1] != 0):
            single.append(float(np.abs(tab.state_after[i] - tab.state_before[i]).sum()))
        if i + 1 < len(tab) and tab.episode[i + 1] == tab.episode[i]:
            w = tab.action_vec[i + 1]
            if (v[0] != 0) != (v[1] != 0) and (w[0] != 0) != (w[1] != 0):
                pairs.append(float(np.abs(tab.state_after[i + 1] - tab.state_before[i]).sum()))
    return single, pairs


def pure_python_distances(tab: StepTable, prefix: int) -> list[float]:
    """Per-pair Manhattan d_rev with a Python loop over the beams too (a log-file iteration)."""
    out = []
    for i in range(prefix - 1):
        a, b = tab.state_after[i + 1].tolist(), tab.state_before[i].tolist()
        out.append(sum(abs(x - y) for x, y in zip(a, b, strict=True)))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat_help="runs of the vectorized analysis (best of N; default 1)")
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--beams", type=int, default=421)
    ap.add_argument("--prefix", type=int, default=5000)
    bench = common.start(__file__, ap, argv, quick={"steps": 5000, "prefix": 1000})
    args = bench.args

    tab, t_gen, _ = common.timed(lambda: continuous_run(args.steps, args.beams))
    print(f"synthetic run: {args.steps} steps x {args.beams} beams built in {t_gen:.1f} s")

    vec = common.repeat(lambda: identify_pairs(tab), args.repeat)
    res, t_vec = vec.result, vec.best_wall
    bench.record("identify_pairs_s", t_vec)
    print(f"vectorized identify_pairs: {t_vec:.2f} s for {len(res.pairs.step)} pairs + {len(res.single.step)} single actions"
          + (f" (best of {args.repeat})" if args.repeat > 1 else ""))
    for name, r in res.sets.items():
        fit = "-" if r.fit is None else f"slope {r.fit.slope:.3f}, R² {r.fit.r2:.3f}"
        print(f"  {name:5s} eps {r.threshold.value:9.3f}  rho {r.dependence.rho:.3f}  identified {r.n_identified:5d}  {fit}  -> {r.words}")

    prefix = min(args.prefix, args.steps)
    (single, pairs), t_naive, _ = common.timed(lambda: naive_distances(tab, prefix))
    pm = res.pairs.step < prefix
    sm = res.single.step < prefix
    np.testing.assert_allclose(res.pairs.d_rev[pm], pairs, rtol=1e-12)
    np.testing.assert_allclose(res.single.d_rev[sm], single, rtol=1e-12)
    t_naive_all = t_naive * args.steps / prefix
    print(f"naive per-pair loop: {t_naive:.2f} s on a {prefix}-step prefix (same d_rev: yes), "
          f"~{t_naive_all:.1f} s extrapolated to {args.steps} steps (distances only)")  # fmt: skip
    print(f"speed-up of the whole vectorized analysis over the naive per-pair numpy loop: "
          f"{bench.ratio('vectorized_vs_naive_loop', t_naive_all, t_vec):.1f}x")
    small = min(500, prefix)
    ref, t_py, _ = common.timed(lambda: pure_python_distances(tab, small))
    t_py *= args.steps / small
    np.testing.assert_allclose(res.pairs.d_rev[res.pairs.step < small - 1], [ref[i] for i in res.pairs.step[res.pairs.step < small - 1]], rtol=1e-9)
    print(f"pure-Python loop over pairs and beams: ~{t_py:.1f} s extrapolated from {small} steps (same d_rev: yes); "
          f"speed-up {bench.ratio('vectorized_vs_pure_python', t_py, t_vec):.0f}x")  # fmt: skip
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
