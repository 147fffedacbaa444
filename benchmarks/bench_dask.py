"""Reading many small logs on a Dask cluster: 2 workers against 1 (issue 31 item 3).

Simulates ``--logs`` Khepera runs (``khepera-triangle-v1``, pattern ``pairs``, ``--steps``
actions each, seeds 0..N-1; ~24 KB each at 20 actions), starts two ``LocalCluster`` s on this
machine — 1 worker process and 2 worker processes, one thread each, started in another
working directory (the paths go to them absolute) — and times the read phase of ``revtool
learn --executor dask``: ``read_steps(paths, executor="dask", scheduler=...)`` with relative
paths, from the call to the joined table, on each cluster, interleaved, best of
``--repeat``. It prints both, the ratio, and whether the tables are the same as the local
executor's (in this process, one file after the other; its time is printed too). Where the
time goes is printed beside: this process's CPU seconds per read (the client, and the
LocalCluster's scheduler, which runs in it: sending the calls, receiving and joining the
tables) and each worker process's. ``--sent`` also times the 2-worker read with workers
that cannot see the files (a preload module makes them blind): every log sent as bytes.

Bar (issue 31): >= 1.7x with 2 workers over 1, on 2 cores that nothing else uses: the load
average (1 min) before and after is printed, the bar only means something near 0 (the
client shares the 2 cores with the workers).

    .venv/bin/python benchmarks/bench_dask.py [--logs 200] [--steps 20] [--repeat 5] [--sent]
    .venv/bin/python benchmarks/bench_dask.py --quick      # 40 logs, best of 1
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import common
import numpy as np

from revtool.logs import read_steps

BAR = 1.7
BLIND = """
import revtool.core.parallel as par

par._worker_sees = lambda path, stamp: False
"""


def simulate(folder: Path, n: int, steps: int) -> list[Path]:
    """``n`` Khepera logs of ``steps`` actions under ``folder`` (kept there and used again)."""
    from joblib import Parallel, delayed

    from sim_logger import run

    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"k{steps}-s{seed:04d}.mcap" for seed in range(n)]
    todo = [(seed, p) for seed, p in enumerate(paths) if not p.exists()]
    Parallel(n_jobs=2)(delayed(run)("khepera-triangle-v1", "pairs", steps, seed, p) for seed, p in todo)
    return paths


@contextlib.contextmanager
def cluster(n_workers: int, cwd: Path, preload: Path | None = None) -> Iterator[Any]:
    """A LocalCluster of ``n_workers`` worker processes (one thread each) whose working
    directory is ``cwd``, and a client of it (the benchmark's reads connect on their own)."""
    from distributed import Client, LocalCluster

    here = os.getcwd()
    os.chdir(cwd)  # the worker processes start here
    try:
        kw = {"preload": [str(preload)]} if preload is not None else {}
        lc = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                          worker_dashboard_address=None, host="127.0.0.1", **kw)  # type: ignore[no-untyped-call]
    finally:
        os.chdir(here)
    with lc, Client(lc) as client:  # type: ignore[no-untyped-call]  # dask.distributed is unannotated
        client.wait_for_workers(n_workers, timeout=120)
        assert set(client.run(os.getcwd).values()) == {str(cwd)}
        yield client


def cpu_seconds(client: Any) -> dict[str, float]:
    """Each worker process's CPU seconds so far."""
    return dict(client.run(time.process_time))


def busy(before: dict[str, float], client: Any) -> list[float]:
    """Each worker's CPU seconds since ``before`` (:func:`cpu_seconds`)."""
    after = cpu_seconds(client)
    return sorted(after[w] - before.get(w, 0.0) for w in after)


def same(a: Any, b: Any) -> bool:
    fields = ("state_before", "state_after", "action_id", "t", "episode", "collision")
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields) and \
        [(s.path, s.sha256) for s in a.sources] == [(s.path, s.sha256) for s in b.sources]


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=5, repeat_help="best of N interleaved timings (default 5)")
    ap.add_argument("--logs", type=int, default=200, help="number of simulated logs (default 200)")
    ap.add_argument("--steps", type=int, default=20, help="actions per log (default 20)")
    ap.add_argument("--sent", action="store_true", help="also 2 workers that cannot see the logs (sent as bytes)")
    bench = common.start(__file__, ap, argv, quick={"logs": 40, "repeat": 1})
    args = bench.args
    with bench.folder() as tmp:
        paths, t_sim, _ = common.timed(lambda: simulate(tmp / "project" / "logs", args.logs, args.steps))
        size = sum(p.stat().st_size for p in paths) / 2**20
        elsewhere = tmp / "elsewhere"
        elsewhere.mkdir(exist_ok=True)
        (tmp / "blind_preload.py").write_text(BLIND)
        os.chdir(tmp / "project")
        rel = [Path(os.path.relpath(p)) for p in paths]
        print(f"simulated {len(paths)} x {args.steps} Khepera actions ({size:.1f} MiB) in {t_sim:.1f} s")
        local, t_local, cpu_local = common.timed(lambda: read_steps(rel))
        print(f"local executor, this process: {t_local:.2f} s ({cpu_local:.2f} s CPU), {len(local)} steps")
        notes: list[str] = []
        with contextlib.ExitStack() as stack:
            c1 = stack.enter_context(cluster(1, elsewhere))
            c2 = stack.enter_context(cluster(2, elsewhere))
            clients = {"1": c1, "2": c2}
            if args.sent:
                clients["2 sent"] = stack.enter_context(cluster(2, elsewhere, tmp / "blind_preload.py"))
            addr = {k: c.scheduler.address for k, c in clients.items()}
            from revtool.core.parallel import notes_to

            with notes_to(notes.append):
                for k in clients:  # warm: imports and parse caches on every worker
                    read_steps(rel, executor="dask", scheduler=addr[k])
                before = {k: cpu_seconds(c) for k, c in clients.items()}
                t = common.interleaved({k: (lambda k=k: read_steps(rel, executor="dask", scheduler=addr[k]))
                                        for k in clients}, args.repeat)
                work = {k: busy(before[k], c) for k, c in clients.items()}
        for line in dict.fromkeys(notes):
            print(f"  note: {line}")
        for k in clients:
            per = ", ".join(f"{s / args.repeat:.2f}" for s in work[k])
            print(f"  {k} worker(s): best {t[k].best_wall:.2f} s, median {t[k].median_wall:.2f} s; CPU s per read: client "
                  f"{t[k].median_cpu:.2f}, worker(s) {per}; same table as local: {same(t[k].result, local)}")
            bench.record(f"{k} workers", {"best_s": t[k].best_wall, "median_s": t[k].median_wall,
                                          "client_cpu_s": t[k].median_cpu, "worker_cpu_s": [s / args.repeat for s in work[k]]})
        one, two = t["1"].best_wall, t["2"].best_wall
        speedup = bench.ratio("speed-up 2 workers / 1", one, two)
        print(f"  speed-up 2 workers / 1: {speedup:.2f}x (medians {t['1'].median_wall / t['2'].median_wall:.2f}x)")
        if args.sent:
            print(f"  2 workers, logs sent / shared: {t['2 sent'].best_wall / two:.2f}x the time")
        os.chdir(tmp)
    ok = bench.bar("2 workers / 1", speedup, speedup >= BAR, f">= {BAR}x")
    print(f"bar: 2 workers >= {BAR}x over 1: {speedup:.2f}x -> {'PASS' if ok else 'FAIL'}")
    return bench.finish(ok)


if __name__ == "__main__":
    sys.exit(main())
