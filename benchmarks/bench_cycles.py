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
    taskset -c 0,1 .venv/bin/python benchmarks/bench_cycles.py   # pin to 2 cores
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from revtool.rmm import CycleSearch, CycleTable, OutcomeModel, load_geometry, plain_enumeration


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--depth", type=int, default=10, help="path length for the head-to-head (default 10)")
    ap.add_argument("--position", default="0.45,0.3", help="object position in the robot frame, m (default 0.45,0.3)")
    ap.add_argument("--action", default="F", help="first action (default F)")
    ap.add_argument("--table-depth", type=int, default=14, help="max cycle length of the whole table (default 14)")
    ap.add_argument("--workers", type=int, default=2, help="joblib workers for the table (default 2)")
    ap.add_argument("--skip-table", action="store_true", help="only the head-to-head")
    args = ap.parse_args(argv)

    geom = load_geometry("coverage-room-v1")
    aset = geom.action_set
    a = aset.index(args.action)
    obj = tuple(float(v) for v in args.position.split(","))
    kw = dict(r_robot=geom.robot_radius, r_object=geom.object_radius)
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"machine: {cpus} usable cores, load average {os.getloadavg()[0]:.1f}")

    t0 = time.perf_counter()
    search = CycleSearch(aset, max_len=args.depth, **kw)
    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    got = search.best(obj, a)
    t_search = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = plain_enumeration(aset, obj, a, max_len=args.depth, **kw)
    t_plain = time.perf_counter() - t0
    same = (math.isnan(got.cost) and math.isnan(ref.cost)) or got.cost == ref.cost or abs(got.cost - ref.cost) < 1e-9
    names = aset.names
    print(f"head-to-head: object at {obj}, first action {args.action}, paths of <= {args.depth} actions")
    print(f"  plain enumeration: {ref.n_states:,} paths in {t_plain:.2f} s; best cost {ref.cost:.4f}"
          f" {''.join(names[i] for i in ref.path) or '-'}")
    print(f"  revtool search:    {got.n_states:,} states in {t_search:.3f} s (+ {t_setup:.3f} s table of returns);"
          f" best cost {got.cost:.4f} {''.join(names[i] for i in got.path) or '-'}")
    print(f"  same best cost: {same}; speed-up {t_plain / t_search:.0f}x (with setup {t_plain / (t_search + t_setup):.0f}x);"
          f" bar >= 100x: {'PASS' if same and t_plain / (t_search + t_setup) >= 100 else 'FAIL'}")
    if not same:
        return 1

    # Plain enumeration cannot reach the 12 actions that a cycle around the object needs
    # (6^11 paths); check the bounds there against the same DP with no bounds at all.
    kw12 = dict(kw, max_len=12)
    t0 = time.perf_counter()
    fast = CycleSearch(aset, **kw12).best((0.3, 0.3), 0)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    slow = CycleSearch(aset, bounds="none", **kw12).best((0.3, 0.3), 0, upper=fast.cost + 1e-6)
    t_slow = time.perf_counter() - t0
    ok12 = abs(fast.cost - slow.cost) < 1e-9
    print(f"bounds check: object at (0.3, 0.3), f, <= 12 actions: with bounds {fast.cost:.4f}"
          f" ({fast.n_states:,} states, {t_fast:.2f} s), without {slow.cost:.4f} ({slow.n_states:,} states,"
          f" {t_slow:.1f} s): {'same' if ok12 else 'DIFFERENT'} {''.join(names[i] for i in fast.path)}")
    if not ok12:
        return 1
    if args.skip_table:
        return 0

    model = OutcomeModel.nominal(geom)
    t0 = time.perf_counter()
    table = CycleTable.build(model, max_len=args.table_depth, workers=args.workers)
    wall = time.perf_counter() - t0
    s = table.summary()
    print(f"whole table: {s['points']} (position, action) pairs "
          f"({table.manifest['search']['canonical_problems']} searched after symmetry), cycles <= {args.table_depth}"
          f" actions, {args.workers} workers: {wall:.1f} s")
    print(f"  {s['with_cycle']} with a cycle, {s['super_reversible']} super-reversible;"
          f" states expanded: {int(table.n_states.sum()):,}")
    print(f"  bar <= 120 s: {'PASS' if wall <= 120 else 'FAIL'} (thesis: ~3600 s on an i7-920 + Tesla C1060)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
