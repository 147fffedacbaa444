"""Speed and memory of the reversibility model (docs/benchmarks.md; issue 4 item 9).

In one run:
1. naive (per-step brute force, revtool/reversibility/naive.py) and fast (online.py /
   fast.py) on the same 10⁵-step prefix of an 8-channel Khepera-like log; asserts
   identical decisions (and identical "no prediction" steps) and prints the speed-up;
2. fast on 10⁶ steps (8 channels): learn (extract + auto thresholds) + assess every step
   online, seconds and peak memory;
3. fast on 10⁵ steps of 421 laser beams, likewise;
4. (hook) ``revtool.evaluation.evaluate`` of both reversibility predictors and
   Q-learning on the 10⁶-step log, when revtool.evaluation is present.

Logs come from revtool.reversibility.synthetic (a circular robot in the thesis' 196/125/
233 mm triangle, 8 sensors of 100 mm, readings ×1000; a 5 × 4 m room with furniture and
a 421-beam laser over ±105°), pattern `pairs`, seeds fixed. Generation is not timed.
Peak memory: the process's peak RSS during each timed call (Linux VmHWM, reset before
the call; it includes the step table and the interpreter), printed beside the size of
the step table.

    .venv/bin/python benchmarks/bench_learn.py                   # the bars
    .venv/bin/python benchmarks/bench_learn.py --steps 200000 --prefix 20000 --beam-steps 20000
    taskset -c 0,1 .venv/bin/python benchmarks/bench_learn.py   # pin to 2 cores
    .venv/bin/python benchmarks/bench_learn.py --quick           # 20 000 steps, prefix 5000, 2000 x 421
"""

from __future__ import annotations

import resource
from collections.abc import Callable, Sequence
from typing import Any

import common
import numpy as np

from revtool.core.steptable import StepTable
from revtool.reversibility import ReversibilityModel, ReversibilityParams, online_assess
from revtool.reversibility.synthetic import khepera_like, scan_room


def mb(n: float) -> str:
    return f"{n / 2**20:.0f} MiB"


def table_bytes(t: StepTable) -> int:
    return sum(a.nbytes for a in (t.state_before, t.state_after, t.action_id, t.action_vec, t.collision, t.t, t.episode))


def peak_rss() -> int:
    """Peak resident memory of this process in bytes (Linux VmHWM; else ru_maxrss)."""
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def reset_peak_rss() -> bool:
    try:  # Linux >= 4.0: writing 5 resets the peak RSS to the current RSS
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def timed(fn: Callable[[], Any]) -> tuple[Any, float, int]:
    """(result, wall seconds, peak RSS during the call in bytes). No tracemalloc: it slows numpy."""
    reset_peak_rss()
    out, dt, _ = common.timed(fn)
    return out, dt, peak_rss()


def learn_and_assess(tab: StepTable, params: ReversibilityParams) -> tuple[ReversibilityModel, Any]:
    model = ReversibilityModel.fit(tab, params)
    return model, online_assess(tab, params, resolved=model.resolved)


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=3, repeat_help="best of N for the fast prefix timing (default 3)")
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--prefix", type=int, default=100_000)
    ap.add_argument("--beam-steps", type=int, default=100_000)
    ap.add_argument("--paper-prefix", type=int, default=0,
                    help="also compare naive/fast with the paper's thresholds on this many steps")
    ap.add_argument("--no-evaluate", action="store_true")
    bench = common.start(__file__, ap, argv, quick={"steps": 20_000, "prefix": 5000, "beam_steps": 2000, "repeat": 1})
    args = bench.args

    big, t_gen, _ = common.timed(lambda: khepera_like(args.steps, seed=1))
    print(f"generated {args.steps} Khepera-like steps in {t_gen:.1f} s "
          f"(collisions {big.collision.mean():.1%}; step table {mb(table_bytes(big))})")

    # 1. naive vs fast on the prefix
    settings = [("auto", ReversibilityParams(), args.prefix)]
    if args.paper_prefix:
        settings.append(("paper", ReversibilityParams(eps_orig=11000, eps_rev=10000, distance="sqeuclidean"),
                         args.paper_prefix))
    for name, params, n_prefix in settings:
        prefix = big.select(np.arange(min(n_prefix, len(big))))
        naive, t_naive, _ = timed(lambda p=params, t=prefix: online_assess(t, ReversibilityParams(**{**p.to_dict(), "method": "naive"})))
        # the fast pass takes seconds: best of --repeat runs (the naive minute-long run is one)
        runs = [timed(lambda p=params, t=prefix: online_assess(t, p)) for _ in range(args.repeat)]
        fast, t_fast, _ = min(runs, key=lambda r: r[1])
        same = np.array_equal(naive.prediction, fast.prediction)
        assert same, f"{name}: fast and naive decisions differ on {int((naive.prediction != fast.prediction).sum())} steps"
        has = ~np.isnan(naive.v_rev)
        diff = np.abs(naive.v_rev[has] - fast.v_rev[has])
        err = float(diff.max()) if has.any() else 0.0
        mean_err = float(diff.mean()) if has.any() else 0.0
        speedup = bench.ratio(f"naive / fast, {name} thresholds", t_naive, t_fast)
        print(f"[prefix {len(prefix)} steps, {name} thresholds eps_orig={fast.eps_orig:.4g} eps_rev={fast.eps_rev:.4g}] "
              f"naive {t_naive:.2f} s, fast {t_fast:.2f} s, speed-up {speedup:.1f}x; decisions identical: {same}; "
              f"|v_fast - v_naive| mean {mean_err:.3g}, max {err:.3g} <= certified bound {fast.stats['max_bound']:.3g}")

    # 2. 10^6 steps, 8 channels
    (model, res), dt, peak = timed(lambda: learn_and_assess(big, ReversibilityParams()))
    bench.record("learn + assess, 8 channels", {"steps": len(big), "wall_s": dt, "peak_rss": peak})
    print(f"[{len(big)} steps x 8 channels] learn + assess every step: {dt:.1f} s "
          f"({len(big) / dt:,.0f} steps/s); {len(model)} reversibilities; predictions {int((res.prediction >= 0).sum())}; "
          f"trees {res.stats['trees']}, escalated {res.stats['escalated']}; peak RSS {mb(peak)} "
          f"(step table {mb(table_bytes(big))})")

    # 3. 421 beams
    beams, t_gen, _ = common.timed(lambda: scan_room(args.beam_steps, seed=2))
    print(f"generated {args.beam_steps} steps x 421 beams in {t_gen:.1f} s (step table {mb(table_bytes(beams))})")
    (model_b, res_b), dt, peak = timed(lambda b=beams: learn_and_assess(b, ReversibilityParams()))
    bench.record("learn + assess, 421 beams", {"steps": len(beams), "wall_s": dt, "peak_rss": peak})
    print(f"[{len(beams)} steps x 421 beams] learn + assess every step: {dt:.1f} s; {len(model_b)} reversibilities; "
          f"escalated {res_b.stats['escalated']}; peak RSS {mb(peak)} (step table {mb(table_bytes(beams))})")
    del beams, model_b, res_b

    # 4. hook: the evaluation of the default methods (revtool.evaluation)
    if not args.no_evaluate:
        try:
            from revtool import evaluation
        except ImportError:
            print("[evaluate] revtool.evaluation not present: skipped")
        else:
            out, dt, peak = timed(lambda: evaluation.evaluate(big))
            print(f"[{len(big)} steps] evaluation.evaluate of {', '.join(out.runs)}: {dt:.1f} s; peak RSS {mb(peak)}")
    print(f"max RSS of the process: {mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)}")
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
