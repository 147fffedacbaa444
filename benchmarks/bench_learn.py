"""Speed and memory of the reversibility model (docs/benchmarks.md; issue 4 item 9, issue 31 item 1).

In one run:
1. naive (per-step brute force, revtool/reversibility/naive.py) and fast (online.py /
   fast.py) on the same 10⁵-step prefix of an 8-channel Khepera-like log; asserts
   identical decisions (and identical "no prediction" steps) and prints the speed-up;
2. fast on 10⁶ steps (8 channels): learn (extract + auto thresholds) + assess every step
   online, as ``revtool learn`` runs them (``ReversibilityModel.fit``, then
   ``online_assess`` on the reversibilities fit extracted), seconds and peak memory, with
   the per-stage profile;
3. (hook) ``revtool.evaluation.evaluate`` of both reversibility predictors and
   Q-learning on the 10⁶-step log, when revtool.evaluation is present; the 10⁶ log is
   then dropped;
4. fast on 10⁵ steps of 421 laser beams, likewise;
5. with ``--big-steps N`` (e.g. 10⁷), fast on N steps × 8 channels, likewise.

Logs come from revtool.reversibility.synthetic (a circular robot in the thesis' 196/125/
233 mm triangle, 8 sensors of 100 mm, readings ×1000; a 5 × 4 m room with furniture and
a 421-beam laser over ±105°), pattern `pairs`, seeds fixed. Generation is not timed.
Peak memory: the process's peak RSS during each timed call (Linux VmHWM, reset before
the call; it includes the step table and the interpreter), printed beside the size of
the step table (its state, action, collision, time and episode arrays) as a ratio, and
as the increase over the RSS before the call. The per-stage profile gives each stage's
peak where the run calls it (VmHWM reset on entry, the enclosing stage keeping the peak
before): reversibility extraction (``prepare``), thresholds (``resolve_prepared``: d_rev,
auto ε), the model (its d_rev), the search structures of the fast pass (per action: the
action's memory, projections; the k-d trees) and the whole online pass (``fast_assess``,
which writes the result arrays); "left" is what a stage leaves in RSS.

    .venv/bin/python benchmarks/bench_learn.py                   # the bars
    .venv/bin/python benchmarks/bench_learn.py --big-steps 10000000 --no-evaluate   # + 10⁷ x 8 channels
    .venv/bin/python benchmarks/bench_learn.py --steps 200000 --prefix 20000 --beam-steps 20000
    taskset -c 0,1 .venv/bin/python benchmarks/bench_learn.py   # pin to 2 cores
    .venv/bin/python benchmarks/bench_learn.py --quick           # 20 000 steps, prefix 5000, 2000 x 421
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import resource
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import partial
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


def distinct_bytes(t: StepTable) -> int:
    """Bytes of the distinct buffers under all the table's arrays: what it occupies. The
    readers (revtool.logs) and revtool.reversibility.synthetic give ``state_before`` and
    ``state_after`` as two views of one (N + 1, D) array of boundary states, which
    :func:`table_bytes` counts twice."""
    roots: dict[int, int] = {}
    for f in dataclasses.fields(t):
        a = getattr(t, f.name)
        if isinstance(a, np.ndarray):
            while isinstance(a.base, np.ndarray):
                a = a.base
            roots[id(a)] = a.nbytes
    return sum(roots.values())


def peak_rss() -> int:
    """Peak resident memory of this process in bytes (Linux VmHWM; else ru_maxrss)."""
    peak = common.proc_status(("VmHWM",)).get("VmHWM")
    return peak if peak is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def reset_peak_rss() -> bool:
    try:  # Linux >= 4.0: writing 5 resets the peak RSS to the current RSS
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def rss() -> int:
    """Resident memory of this process now, in bytes (Linux VmRSS; 0 where unknown)."""
    return common.proc_status(("VmRSS",)).get("VmRSS", 0)


def timed(fn: Callable[[], Any]) -> tuple[Any, float, int]:
    """(result, wall seconds, peak RSS during the call in bytes). No tracemalloc: it slows numpy."""
    reset_peak_rss()
    out, dt, _ = common.timed(fn)
    return out, dt, peak_rss()


@dataclass
class _Frame:
    key: str
    rss0: int
    carry: int = 0  # the highest peak seen so far in this stage, before a nested stage reset VmHWM


@dataclass
class StagePeaks:
    """Peak RSS per stage of one call, measured where the run calls each stage's function.

    Entering a stage reads the peak so far (kept for the enclosing stage) and resets VmHWM;
    leaving it reads the stage's own peak, which the enclosing stage inherits. So every
    stage's peak is exact and the outermost one (:meth:`measure`) is the call's peak, as an
    unwrapped :func:`timed` would give (the resets only split it).
    """

    peak: dict[str, int] = field(default_factory=dict)  # highest RSS while the stage ran
    start: dict[str, int] = field(default_factory=dict)  # RSS when the stage was first entered
    kept: dict[str, int] = field(default_factory=dict)  # RSS left after it - before it (summed over calls)
    calls: dict[str, int] = field(default_factory=dict)
    stack: list[_Frame] = field(default_factory=list)

    def enter(self, key: str) -> None:
        hwm = peak_rss()
        if self.stack:
            self.stack[-1].carry = max(self.stack[-1].carry, hwm)
        reset_peak_rss()
        now = rss()
        self.start.setdefault(key, now)
        self.stack.append(_Frame(key, now))

    def leave(self) -> int:
        f = self.stack.pop()
        p = max(peak_rss(), f.carry)
        self.peak[f.key] = max(self.peak.get(f.key, 0), p)
        self.kept[f.key] = self.kept.get(f.key, 0) + rss() - f.rss0
        self.calls[f.key] = self.calls.get(f.key, 0) + 1
        if self.stack:
            self.stack[-1].carry = max(self.stack[-1].carry, p)
        return p

    def measure(self, key: str, fn: Callable[[], Any]) -> tuple[Any, float, int]:
        """(result, wall seconds, peak RSS of the whole call) with the stages of :func:`stages` inside."""
        self.enter(key)
        try:
            out, dt, _ = common.timed(fn)
        finally:
            total = self.leave()
        return out, dt, total

    @contextlib.contextmanager
    def wrapped(self, parts: Sequence[tuple[Any, str, str]]) -> Iterator[StagePeaks]:
        """Within the block each ``(owner, attribute, stage)`` function is measured as that stage."""
        originals = [(owner, name, getattr(owner, name)) for owner, name, _ in parts]
        for (owner, name, fn), (_, _, key) in zip(originals, parts, strict=True):

            def call(*a: Any, _fn: Any = fn, _key: str = key, **k: Any) -> Any:
                self.enter(_key)
                try:
                    return _fn(*a, **k)
                finally:
                    self.leave()

            setattr(owner, name, call)
        try:
            yield self
        finally:
            for owner, name, fn in originals:
                setattr(owner, name, fn)

    def report(self, total_key: str, before: int, table: int, baseline: int) -> dict[str, Any]:
        """Print one line per stage (peak, above the RSS before the call, left after it); the record."""
        out: dict[str, Any] = {"rss_before": before, "table": table, "interpreter": baseline}
        print(f"    before the call: RSS {mb(before)} = interpreter + libraries {mb(baseline)} + the step table "
              f"{mb(table)} (+ {mb(before - baseline - table)} else)")
        for key in self.peak:
            row = {"peak_rss": self.peak[key], "above_before": self.peak[key] - before,
                   "above_own_start": self.peak[key] - self.start[key], "kept": self.kept[key], "calls": self.calls[key]}
            out[key] = row
            name = "learn + assess (all)" if key == total_key else key
            print(f"    {name:<36} peak {mb(self.peak[key]):>9}: +{mb(row['above_before']):>8} over the call's start, "
                  f"+{mb(row['above_own_start']):>8} over its own; left {mb(self.kept[key]):>8} ({self.calls[key]} call(s))")
        return out


def stages() -> list[tuple[Any, str, str]]:
    """The stages of learn + assess: (owner, function name, stage), where the run calls them."""
    from revtool.reversibility import engine, fast, model, online

    return [
        (model, "prepare", "reversibility extraction (fit)"),
        (online, "prepare", "reversibility extraction (online)"),
        (model, "resolve_prepared", "thresholds (d_rev, auto eps)"),
        (model.ReversibilityModel, "__init__", "model (d_rev)"),
        (fast._ActionPass, "__init__", "search structures (per action)"),
        (fast._ActionPass, "_tree_for", "search structures (k-d trees)"),
        (engine, "fast_assess", "online pass (all of fast_assess)"),
    ]


def profiled(key: str, fn: Callable[[], Any], table: int, baseline: int) -> tuple[Any, float, int, dict[str, Any]]:
    """``fn()`` timed with its per-stage peaks printed: (result, seconds, peak RSS, the record)."""
    before = rss()
    sp = StagePeaks()
    with sp.wrapped(stages()):
        out, dt, peak = sp.measure(key, fn)
    return out, dt, peak, sp.report(key, before, table, baseline)


def learn_and_assess(tab: StepTable, params: ReversibilityParams) -> tuple[ReversibilityModel, Any]:
    """What ``revtool learn`` runs on a read log: fit, then the online pass on the reversibilities fit extracted."""
    model = ReversibilityModel.fit(tab, params)
    return model, online_assess(tab, params, resolved=model.resolved, prepared=model.prepared)


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=3, repeat_help="best of N for the fast prefix timing (default 3)")
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--prefix", type=int, default=100_000)
    ap.add_argument("--beam-steps", type=int, default=100_000)
    ap.add_argument("--paper-prefix", type=int, default=0,
                    help="also compare naive/fast with the paper's thresholds on this many steps")
    ap.add_argument("--no-evaluate", action="store_true")
    ap.add_argument("--big-steps", type=int, default=0, metavar="N",
                    help="also learn + assess N Khepera-like steps x 8 channels at the end, e.g. 10000000 "
                         "(minutes, a few GiB; default 0: skipped)")
    bench = common.start(__file__, ap, argv, quick={"steps": 20_000, "prefix": 5000, "beam_steps": 2000, "repeat": 1})
    args = bench.args
    baseline = rss()  # the interpreter and the imported libraries, before any log exists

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
        naive_params = ReversibilityParams(**{**params.to_dict(), "method": "naive"})
        naive, t_naive, _ = timed(partial(online_assess, prefix, naive_params))
        # the fast pass takes seconds: best of --repeat runs (the naive minute-long run is one)
        runs = [timed(partial(online_assess, prefix, params)) for _ in range(args.repeat)]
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
        del prefix, naive, fast, runs, has, diff  # not in the RSS the learn + assess calls below start from
    gc.collect()

    # 2. 10^6 steps, 8 channels
    def learn_line(label: str, tab: StepTable, dt: float, peak: int, prof: dict[str, Any], extra: str = "") -> str:
        size, held = table_bytes(tab), distinct_bytes(tab)
        return (f"[{label}] learn + assess every step: {dt:.1f} s ({len(tab) / dt:,.0f} steps/s){extra}; peak RSS "
                f"{mb(peak)} = {peak / size:.2f}x the step table ({mb(size)}; {peak / held:.2f}x the {mb(held)} its "
                f"arrays occupy, the before/after states being views of one array); {mb(peak - prof['rss_before'])} "
                f"over the RSS before the call ({mb(prof['rss_before'])}: interpreter and libraries {mb(baseline)})")

    def record(key: str, tab: StepTable, dt: float, peak: int, prof: dict[str, Any]) -> None:
        size = table_bytes(tab)
        bench.record(key, {"steps": len(tab), "channels": tab.n_channels, "wall_s": dt, "peak_rss": peak,
                           "table_bytes": size, "peak_over_table": peak / size, "table_distinct_bytes": distinct_bytes(tab),
                           "peak_over_distinct": peak / distinct_bytes(tab), "rss_before": prof["rss_before"],
                           "increase": peak - prof["rss_before"], "stages": prof})
        bench.bar(f"{key}: peak RSS <= 2x the step table", peak / size, peak <= 2 * size, "<= 2.0")

    print(f"[{len(big)} steps x 8 channels] per-stage peak RSS:")
    (model, res), dt, peak, prof = profiled("learn + assess", partial(learn_and_assess, big, ReversibilityParams()),
                                            table_bytes(big), baseline)
    record("learn + assess, 8 channels", big, dt, peak, prof)
    print(learn_line(f"{len(big)} steps x 8 channels", big, dt, peak, prof,
                     f"; {len(model)} reversibilities; predictions {int((res.prediction >= 0).sum())}; trees "
                     f"{res.stats['trees']}, escalated {res.stats['escalated']}"))
    del model, res

    # 3. hook: the evaluation of the default methods (revtool.evaluation)
    if not args.no_evaluate:
        try:
            from revtool import evaluation
        except ImportError:
            print("[evaluate] revtool.evaluation not present: skipped")
        else:
            out, dt, peak = timed(partial(evaluation.evaluate, big))
            print(f"[{len(big)} steps] evaluation.evaluate of {', '.join(out.runs)}: {dt:.1f} s; peak RSS {mb(peak)}")
    del big  # the beam run's peak is measured without the 8-channel table beside it

    # 4. 421 beams
    beams, t_gen, _ = common.timed(lambda: scan_room(args.beam_steps, seed=2))
    print(f"generated {args.beam_steps} steps x 421 beams in {t_gen:.1f} s (step table {mb(table_bytes(beams))})")
    print(f"[{len(beams)} steps x 421 beams] per-stage peak RSS:")
    (model_b, res_b), dt, peak, prof = profiled("learn + assess", partial(learn_and_assess, beams, ReversibilityParams()),
                                                table_bytes(beams), baseline)
    record("learn + assess, 421 beams", beams, dt, peak, prof)
    print(learn_line(f"{len(beams)} steps x 421 beams", beams, dt, peak, prof,
                     f"; {len(model_b)} reversibilities; escalated {res_b.stats['escalated']}"))
    del beams, model_b, res_b

    # 5. 10^7 steps, 8 channels (--big-steps)
    if args.big_steps:
        huge, t_gen, _ = common.timed(lambda: khepera_like(args.big_steps, seed=1))
        print(f"generated {args.big_steps} Khepera-like steps in {t_gen:.1f} s (step table {mb(table_bytes(huge))})")
        print(f"[{len(huge)} steps x 8 channels] per-stage peak RSS:")
        (model_h, res_h), dt, peak, prof = profiled("learn + assess", partial(learn_and_assess, huge, ReversibilityParams()),
                                                    table_bytes(huge), baseline)
        record("learn + assess, 8 channels, --big-steps", huge, dt, peak, prof)
        print(learn_line(f"{len(huge)} steps x 8 channels", huge, dt, peak, prof,
                         f"; {len(model_h)} reversibilities; predictions {int((res_h.prediction >= 0).sum())}; "
                         f"escalated {res_h.stats['escalated']}"))
        del huge, model_h, res_h

    # (ru_maxrss is no use here: resetting VmHWM resets the high-water mark it reports)
    peaks = [r["peak_rss"] for r in bench.results.values() if isinstance(r, dict) and "peak_rss" in r]
    if peaks:
        print(f"highest peak RSS of the learn + assess calls: {mb(max(peaks))}")
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
