"""Cycle search speed (docs/benchmarks.md): plain enumeration vs revtool's search, and the whole table.

1. One position, the same depth, the same run: the thesis' plain enumeration of every
   path (vectorized numpy, ``revtool.rmm.plain_enumeration``) against the exact
   branch-and-bound search (``revtool.rmm.CycleSearch``). Both must give the same best
   cost; the ratio of their wall times is printed (bar: >= 100x).
2. The whole cycle table of ``coverage-room-v1`` (every analyzed position on the 0.03 m
   grid x every action that moves the object, cycles of <= 14 actions), with joblib
   workers (bar: <= 120 s on 2 cores). The thesis: ~1 h on an i7-920 + Tesla C1060.

Usage:
    .venv/bin/python benchmarks/bench_cycles.py                  # depth 10, table at 14, 2 workers
    .venv/bin/python benchmarks/bench_cycles.py --depth 9 --skip-table
    .venv/bin/python benchmarks/bench_cycles.py --quick           # depth 7, bounds at 10, table at 6
    taskset -c 0,1 .venv/bin/python benchmarks/bench_cycles.py   # pin to 2 cores
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence

import common

from revtool.rmm import CycleSearch, CycleTable, OutcomeModel, load_geometry, plain_enumeration


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat_help="repetitions of each head-to-head timing (best of N; default 1)")
    ap.add_argument("--depth", type=int, default=10, help="path length for the head-to-head (default 10)")
    ap.add_argument("--position", default="0.45,0.3", help="object position in the robot frame, m (default 0.45,0.3)")
    ap.add_argument("--action", default="F", help="first action (default F)")
    ap.add_argument("--bounds-depth", type=int, default=12,
                    help="cycle length of the bounds check, beyond plain enumeration's reach (default 12)")
    ap.add_argument("--table-depth", type=int, default=14, help="max cycle length of the whole table (default 14)")
    ap.add_argument("--workers", type=int, default=2, help="joblib workers for the table (default 2)")
    ap.add_argument("--skip-table", action="store_true", help="only the head-to-head")
    bench = common.start(__file__, ap, argv, quick={"depth": 7, "bounds_depth": 10, "table_depth": 6})
    args = bench.args

    geom = load_geometry("coverage-room-v1")
    aset = geom.action_set
    a = aset.index(args.action)
    obj = tuple(float(v) for v in args.position.split(","))
    kw = dict(r_robot=geom.robot_radius, r_object=geom.object_radius)

    setup = common.repeat(lambda: CycleSearch(aset, max_len=args.depth, **kw), args.repeat)
    search, t_setup = setup.result, setup.best_wall
    timed = common.interleaved({"search": lambda: search.best(obj, a),
                                "plain": lambda: plain_enumeration(aset, obj, a, max_len=args.depth, **kw)}, args.repeat)
    got, t_search = timed["search"].result, timed["search"].best_wall
    ref, t_plain = timed["plain"].result, timed["plain"].best_wall
    same = (math.isnan(got.cost) and math.isnan(ref.cost)) or got.cost == ref.cost or abs(got.cost - ref.cost) < 1e-9
    names = aset.names
    print(f"head-to-head: object at {obj}, first action {args.action}, paths of <= {args.depth} actions")
    print(f"  plain enumeration: {ref.n_states:,} paths in {t_plain:.2f} s; best cost {ref.cost:.4f}"
          f" {''.join(names[i] for i in ref.path) or '-'}")
    print(f"  revtool search:    {got.n_states:,} states in {t_search:.3f} s (+ {t_setup:.3f} s table of returns);"
          f" best cost {got.cost:.4f} {''.join(names[i] for i in got.path) or '-'}")
    speedup = bench.ratio("speedup_with_setup", t_plain, t_search + t_setup)
    passed = bench.bar("speed-up over plain enumeration", speedup, same and speedup >= 100, ">= 100x")
    print(f"  same best cost: {same}; speed-up {bench.ratio('speedup', t_plain, t_search):.0f}x (with setup {speedup:.0f}x);"
          f" bar >= 100x: {'PASS' if passed else 'FAIL'}")
    if not same:
        return bench.finish(False)

    # Plain enumeration cannot reach the 12 actions that a cycle around the object needs
    # (6^11 paths); check the bounds there against the same DP with no bounds at all.
    kw12 = dict(kw, max_len=args.bounds_depth)
    fast, t_fast, _ = common.timed(lambda: CycleSearch(aset, **kw12).best((0.3, 0.3), 0))
    slow, t_slow, _ = common.timed(lambda: CycleSearch(aset, bounds="none", **kw12).best((0.3, 0.3), 0, upper=fast.cost + 1e-6))
    ok12 = (math.isinf(fast.cost) and math.isinf(slow.cost)) or abs(fast.cost - slow.cost) < 1e-9
    bench.ratio("bounds_speedup", t_slow, t_fast)
    print(f"bounds check: object at (0.3, 0.3), f, <= {args.bounds_depth} actions: with bounds {fast.cost:.4f}"
          f" ({fast.n_states:,} states, {t_fast:.2f} s), without {slow.cost:.4f} ({slow.n_states:,} states,"
          f" {t_slow:.1f} s): {'same' if ok12 else 'DIFFERENT'} {''.join(names[i] for i in fast.path)}")
    if not ok12:
        return bench.finish(False)
    if args.skip_table:
        return bench.finish()

    model = OutcomeModel.nominal(geom)
    table, wall, _ = common.timed(lambda: CycleTable.build(model, max_len=args.table_depth, workers=args.workers))
    s = table.summary()
    print(f"whole table: {s['points']} (position, action) pairs "
          f"({table.manifest['search']['canonical_problems']} searched after symmetry), cycles <= {args.table_depth}"
          f" actions, {args.workers} workers: {wall:.1f} s")
    print(f"  {s['with_cycle']} with a cycle, {s['super_reversible']} super-reversible;"
          f" states expanded: {int(table.n_states.sum()):,}")
    bench.ratio("thesis_table_s_over_this", 3600.0, wall)
    table_ok = bench.bar("whole table wall s", wall, wall <= 120, "<= 120 s")
    print(f"  bar <= 120 s: {'PASS' if table_ok else 'FAIL'} (thesis: ~3600 s on an i7-920 + Tesla C1060)")
    return bench.finish()


if __name__ == "__main__":
    sys.exit(main())
