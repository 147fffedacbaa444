"""Speed of every registered evaluation method on a 10^5-step, 8-channel log (docs/benchmarks.md; issue 14).

The log is ``bench_evaluate``'s synthetic Khepera-like `pairs` run (8 range sensors, stalls
at the walls of a 196 × 125 mm box). Each method of the registry (``revtool.evaluation.names()``,
the default set and the rest) runs online over the same log, one after the other in this
process (best of ``--repeat``); the table gives its CPU time, steps per CPU second and the ratio of its CPU time
to the faithful ``reversibility`` method's in the same run (CPU time, because the shared
machine's other load makes wall time noisy), beside its balanced accuracy and AUROC.

    .venv/bin/python benchmarks/bench_methods.py              # 10^5 steps
    .venv/bin/python benchmarks/bench_methods.py --steps 20000
    .venv/bin/python benchmarks/bench_methods.py --quick       # 5000 steps

Prints ratios and steps per second; no absolute claims are tested anywhere.
"""

from __future__ import annotations

from collections.abc import Sequence

import common
from bench_evaluate import synthetic_khepera

from revtool import evaluation as ev
from revtool.evaluation.registry import MethodContext


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat_help="runs of each method (best CPU time of N; default 1)")
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--methods", default="all", help="comma-separated names, or all (default)")
    bench = common.start(__file__, ap, argv, quick={"steps": 5000})
    args = bench.args
    table = synthetic_khepera(args.steps, seed=1)
    print(f"synthetic Khepera pairs log: {len(table)} steps, {table.n_channels} channels, "
          f"{table.collision.mean() * 100:.1f} % collisions")
    names = ev.check_methods([args.methods])
    if "reversibility" not in names:
        names = ("reversibility", *names)
    cpu: dict[str, float] = {}
    wall: dict[str, float] = {}
    rows = []
    for name in names:
        times = common.repeat(lambda n=name: ev.run_methods([n], table, MethodContext()), args.repeat)
        runs, failed = times.result
        cpu[name], wall[name] = times.best_cpu, times.best_wall
        if failed:
            rows.append((name, f"failed: {failed[name]}"))
            continue
        e = ev.Evaluation(100, table.collision, table.action_id, table.action_set.names if table.action_set else (),
                          runs, known=table.collision_known)
        m = e.metrics(name)
        rows.append((name, f"balanced accuracy {m['balanced_accuracy']:.3f}  AUROC {m['auroc']:.3f}"))
    ref = cpu["reversibility"]
    print(f"{'method':26s} {'CPU s':>8s} {'wall s':>8s} {'steps/CPU s':>12s} {'CPU ratio':>10s}")
    for name, quality in rows:
        ratio = bench.ratio(f"cpu {name} / reversibility", cpu[name], ref, wall_s=wall[name], quality=quality)
        print(f"{name:26s} {cpu[name]:8.1f} {wall[name]:8.1f} {len(table) / max(cpu[name], 1e-9):12,.0f} "
              f"{ratio:9.2f}x  {quality}")
    print("CPU ratio: the method's CPU time over the faithful reversibility method's, measured in this run")
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
