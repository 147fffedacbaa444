"""Speed of `revtool evaluate` on a 10^6-step, 8-channel log (docs/benchmarks.md; issue 5 item 6).

Builds an in-memory step table of a Khepera-like robot (8 range sensors, max 100 mm,
×1000 readings) doing the thesis' `pairs` pattern in a 196 × 125 mm box, with collisions
from the geometry, then times one full evaluation (both reversibility predictors and
Q-learning, scoring, summary). Before timing it checks that the fast Q-learning pass
gives exactly the predictions of the naive per-step reference on a prefix, and prints
the speed-up over that reference (measured on the prefix, extrapolated per step).

    .venv/bin/python benchmarks/bench_evaluate.py            # 10^6 steps
    .venv/bin/python benchmarks/bench_evaluate.py --steps 200000 --prefix 5000
    .venv/bin/python benchmarks/bench_evaluate.py --quick    # 20 000 steps, prefix 2000

Prints ratios and steps per second; no absolute claims are tested anywhere.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import common
import numpy as np

from revtool import evaluation as ev
from revtool.core.steptable import Action, ActionSet, StepTable
from revtool.evaluation import qlearning as ql

KHEPERA = ActionSet(
    (Action("F", (0.016, 0.0)), Action("B", (-0.016, 0.0)), Action("L", (0.0, math.radians(30))), Action("R", (0.0, -math.radians(30)))),
    {"F": "B", "B": "F", "L": "R", "R": "L"},
)


def box_ranges(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, w: float, h: float, radius: float, rmax: float) -> np.ndarray:
    """(N, 8) ranges (m, from the body's edge) of 8 evenly spaced rays to the walls of a w × h box; +inf past rmax."""
    ang = yaw[:, None] + np.arange(8) * (2 * math.pi / 8)
    c, s = np.cos(ang), np.sin(ang)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 1e-12, (w - x[:, None]) / c, np.where(c < -1e-12, -x[:, None] / c, np.inf))
        ty = np.where(s > 1e-12, (h - y[:, None]) / s, np.where(s < -1e-12, -y[:, None] / s, np.inf))
    d = np.minimum(tx, ty) - radius
    return np.where(d > rmax, np.inf, np.maximum(d, 0.0))


def synthetic_khepera(n: int, seed: int = 0, noise_mm: float = 1.0) -> StepTable:
    """A `pairs` run (random, reverse, random, ...) with stalls at the walls; ×1000 readings."""
    rng = np.random.default_rng(seed)
    w, h, radius, rmax = 0.196, 0.125, 0.035, 0.100
    vecs = KHEPERA.vectors()
    rev = KHEPERA.reverse_ids()
    aid = np.empty(n, np.int64)
    rand = rng.integers(0, 4, n)
    xs, ys, yaws = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    coll = np.zeros(n, bool)
    comp = np.ones(n)
    x, y, yaw = w / 2, h / 2, 0.0
    prev = 0
    for i in range(n):
        a = int(rev[prev]) if i % 3 == 1 else int(rand[i])
        aid[i] = a
        prev = a
        xs[i], ys[i], yaws[i] = x, y, yaw
        dt, dr = vecs[a]
        if dt:
            nx, ny = x + dt * math.cos(yaw), y + dt * math.sin(yaw)
            lo_x, hi_x, lo_y, hi_y = radius, w - radius, radius, h - radius
            if lo_x <= nx <= hi_x and lo_y <= ny <= hi_y:
                x, y = nx, ny
            else:  # stall at the wall: only the feasible fraction of the motion happens
                mx, my = dt * math.cos(yaw), dt * math.sin(yaw)
                fx = (hi_x - x) / mx if mx > 1e-15 else ((lo_x - x) / mx if mx < -1e-15 else 1.0)
                fy = (hi_y - y) / my if my > 1e-15 else ((lo_y - y) / my if my < -1e-15 else 1.0)
                f = min(max(min(fx, fy, 1.0), 0.0), 1.0)
                x, y = x + f * mx, y + f * my
                coll[i], comp[i] = True, f
        else:
            yaw = (yaw + dr) % (2 * math.pi)
    xs[n], ys[n], yaws[n] = x, y, yaw
    ranges = box_ranges(xs, ys, yaws, w, h, radius, rmax) * 1000.0
    ranges = ranges + np.where(np.isfinite(ranges), rng.normal(0, noise_mm, ranges.shape), 0.0)
    ranges = np.where(np.isfinite(ranges), ranges, rmax * 1000.0)  # no return -> range_max, as revtool.logs does
    return StepTable(
        state_before=ranges[:-1], state_after=ranges[1:], action_id=aid, action_vec=vecs[aid], collision=coll,
        collision_known=np.ones(n, bool), t=np.arange(n, dtype=np.int64) * 10**9, episode=np.zeros(n, np.int64),
        channels=tuple(f"s{i}" for i in range(8)), scale=1000.0, action_set=KHEPERA, completed=comp,
    )


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=None)
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--prefix", type=int, default=20_000, help="steps checked against the naive references")
    ap.add_argument("--tile", type=float, default=168.0)
    bench = common.start(__file__, ap, argv, quick={"steps": 20_000, "prefix": 2000})
    args = bench.args

    table, t_gen, _ = common.timed(lambda: synthetic_khepera(args.steps, seed=1))
    print(f"synthetic Khepera pairs log: {len(table)} steps, {table.n_channels} channels, "
          f"{table.collision.mean() * 100:.1f} % collisions (built in {t_gen:.1f} s)")

    from revtool.reversibility import ReversibilityParams

    rev_params = ReversibilityParams()
    qp = ql.QParams(tile=args.tile)

    # Exactness on a prefix, and the naive reference's speed.
    prefix = table.select(np.arange(min(args.prefix, len(table))))
    ref, t_ref, _ = common.timed(lambda: ql.reference_qlearning(prefix, qp))
    t_ref /= len(prefix)
    fast = ql.online_qlearning(prefix, qp)
    assert np.array_equal(fast.q_before, ref), "fast Q-learning differs from the naive reference"
    print(f"Q-learning fast == naive reference on the first {len(prefix)} steps: OK")

    res_q, t_q, _ = common.timed(lambda: ql.online_qlearning(table, qp))
    print(f"Q-learning alone: {len(table) / t_q:,.0f} steps/s, {bench.ratio('qlearning_vs_naive', t_ref * len(table), t_q):.0f}x "
          f"the naive per-step reference ({len(res_q.table)} cells)")

    # The reversibility engine on the same prefix: fast == naive brute force (decisions).
    naive_params = replace(rev_params, method="naive")
    ref_rev, t_rev_ref, _ = common.timed(lambda: ev.evaluate(prefix, methods=["reversibility"], rev_params=naive_params))
    fast_rev = ev.evaluate(prefix, methods=["reversibility"], rev_params=rev_params)
    assert np.array_equal(ref_rev.runs["reversibility"].prediction, fast_rev.runs["reversibility"].prediction), \
        "fast reversibility predictions differ from the naive reference"
    print(f"reversibility fast == naive brute force on the first {len(prefix)} steps: OK")

    per_method = {}
    total = 0.0
    cpu_total = 0.0
    for name in ev.names(default_only=True):
        # CPU time: what the wall time would be on an idle core
        r, per_method[name], cpu = common.timed(lambda n=name: ev.evaluate(table, methods=[n], rev_params=rev_params, q_params=qp))
        cpu_total += cpu
        total += per_method[name]
        m = r.summary()["methods"][name]
        bench.record(f"method {name}", {"wall_s": per_method[name], "cpu_s": cpu})
        print(f"  {name:24s} {per_method[name]:6.1f} s wall, {cpu:6.1f} s CPU ({len(table) / per_method[name]:>9,.0f} steps/s)  final window "
              f"{m['final_window_rate'] * 100:5.1f} %  mean {m['mean_rate'] * 100:5.1f} %  no prediction {m['no_prediction']}")
    _, t_par, _ = common.timed(lambda: ev.evaluate(table, rev_params=rev_params, q_params=qp, workers=2))
    print(f"full evaluation with --workers 2 (methods in threads): {t_par:.1f} s = {len(table) / t_par:,.0f} steps/s; "
          f"ratio to the ≈60 s budget {t_par / 60:.2f}; {bench.ratio('workers2_vs_sequential', total, t_par):.2f}x the sequential run")
    # The brute force is O(N * M) with M ~ N/3 reversibilities: its cost grows ~ quadratically.
    naive_full = t_rev_ref * (len(table) / len(prefix)) ** 2
    print(f"full evaluation, methods one after another: {total:.1f} s wall ({cpu_total:.1f} s CPU) for {len(table)} steps "
          f"= {len(table) / total:,.0f} steps/s")
    print(f"reversibility speed-up over the naive brute force: {bench.ratio('reversibility_vs_naive', naive_full, per_method['reversibility']):,.0f}x "
          f"(naive measured on {len(prefix)} steps: {t_rev_ref:.1f} s, extrapolated quadratically to {len(table)} steps)")
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
