"""How well the RMM's contact models predict the physics simulator's object pushes (held out).

The thesis' sample-based RMM (App. E §V.D): "experienced pushes of the object are compared
with the simulated ones using different parameters; the best parameters are chosen".
This script records a staged random-pattern acquisition run in ``coverage-room-v1``
(:func:`revtool.coverage.acquisition.acquire_pushes`: before each action the robot is put at
a random pose, and for a translation the object in the zone it sweeps) as one MCAP log,
reads it back through ``revtool.logs``, fits the push model on a training share of the
steps (:func:`revtool.rmm.contact.fit_contact`: friction angle, rear pusher disc, slide per
action) and prints, on the held-out steps, per action and overall, side by side for the
nominal model (``motion``: pushed along the robot's motion), the line of centres
(``centres``) and the fitted one: the mean end-point error |Δsim − Δmodel| over the pushes
(m), the share within 0.05 m, the mean direction error (degrees, pushes where both moved
> 1 cm) and the mean distance error | |Δsim| − |Δmodel| |. Each model is fed the robot's
*actual* motion, so actuation noise is not counted against the contact model.

    .venv/bin/python benchmarks/bench_rmm_contact.py [--encounters 600] [--seed 0] [--log PATH]
    .venv/bin/python benchmarks/bench_rmm_contact.py --quick     # 60 encounters

The acquisition log is ``--log`` (reused when it exists), else ``OUT/acquisition-pushes.mcap``
with ``--out`` (likewise), else a temporary file.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import common

from revtool.coverage.acquisition import acquire_pushes, learn_contact
from revtool.coverage.setup import coverage_setup

SCENARIO = "coverage-room-v1"
MODELS = ("motion", "centres", "fitted")


def main(argv: Sequence[str] | None = None) -> int:
    ap = common.parser(__doc__, repeat=None)
    ap.add_argument("--encounters", type=int, default=600)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log", type=Path, default=None, help="reuse (or keep) the acquisition log at this path")
    bench = common.start(__file__, ap, argv, quick={"encounters": 60})
    args = bench.args
    setup = coverage_setup(SCENARIO)
    with bench.folder(prefix="revtool-contact-") as tmp:
        log = args.log or tmp / "acquisition-pushes.mcap"
        t_acq = 0.0
        if not log.exists():
            _, t_acq, _ = common.timed(lambda: acquire_pushes(setup, log, encounters=args.encounters, seed=args.seed))
        res, t_fit, _ = common.timed(lambda: learn_contact(setup, log, seed=args.seed))
    fit = res["fit"]
    c = fit.contact
    names = res["model"].action_set.names
    print(f"{SCENARIO}: {args.encounters} staged encounters (seed {args.seed}), {res['train']} training / "
          f"{res['test']} held-out translation steps near the object; acquisition {t_acq:.1f} s, fit {t_fit:.1f} s")
    print(f"fitted: friction angle {c.friction_deg:.1f} deg, rear pusher disc r {c.rear_radius:.3f} m at "
          f"{c.rear_offset:.3f} m behind the centre, slide "
          + json.dumps({n: round(float(v), 3) for n, v in zip(names, fit.slide, strict=True) if v}))
    rows = {(r["model"], r["action"]): r for r in res["held_out"]}
    actions = [a for a in (*names, "all") if ("fitted", a) in rows]
    head = "".join(f"{m:>10}" for m in MODELS)
    print("\nheld-out pushes: end-point error (m)      within 0.05 m               direction error (deg)")
    print(f"{'action':6} {'pushes':>6} {head}  {head}  {head}")
    for a in actions:
        n = rows[("fitted", a)]["pushes"]
        cells = ["".join(f"{rows[(m, a)][k]:10.3f}" for m in MODELS) for k in ("end_err_m",)]
        cells.append("".join(f"{rows[(m, a)]['within_5cm']:10.0%}" for m in MODELS))
        cells.append("".join(f"{rows[(m, a)]['dir_err_deg']:10.1f}" for m in MODELS))
        print(f"{a:6} {n:6d} " + "  ".join(cells))
    best = min(MODELS, key=lambda m: rows[(m, "all")]["end_err_m"])
    print(f"\nlowest held-out end-point error: {best} ({rows[(best, 'all')]['end_err_m']:.3f} m; "
          + ", ".join(f"{m} {rows[(m, 'all')]['end_err_m']:.3f} m" for m in MODELS if m != best) + ")")
    print("fitted end-point error over each nominal model's (all held-out pushes): "
          + ", ".join(f"{m} {bench.ratio(f'fitted / {m} end-point error', rows[('fitted', 'all')]['end_err_m'], rows[(m, 'all')]['end_err_m']):.2f}"
                      for m in MODELS if m != "fitted"))
    bench.record("held_out", res["held_out"])
    return bench.finish()


if __name__ == "__main__":
    raise SystemExit(main())
