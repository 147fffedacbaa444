"""How well the RMM's contact model predicts the physics simulator's object pushes.

Samples contact geometries in ``coverage-room-v1`` (robot in the middle of the room, the
object placed so that the commanded translation reaches it: lateral offset uniform in
(-R, R), gap to first contact uniform in (0, |D|), ``R = r_robot + r_object``), executes
f/F/b/B in ``sim_logger.World`` and compares the object's displacement with
``revtool.rmm.dynamics.step`` for the robot's *actual* motion (so actuation noise is not
counted against the contact model), for ``push="motion"`` (the default) and
``push="centres"`` (line of centres). Printed per action and overall: the mean
direction error (degrees, between simulated and predicted displacement, pushes where both
moved > 1 cm), the mean distance error | |Δsim| − |Δpred| | and the mean end-point error
|Δsim − Δpred| (m), and how often each model puts the object within 0.05 m of the simulator.

    .venv/bin/python benchmarks/bench_rmm_contact.py [--samples 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from revtool.rmm import load_geometry
from revtool.rmm.dynamics import step
from sim_logger import World

SCENARIO = "coverage-room-v1"


def sample(n: int, seed: int) -> dict[str, np.ndarray]:
    geom = load_geometry(SCENARIO)
    reach = geom.robot_radius + geom.object_radius
    names = geom.action_set.names
    vec = geom.action_set.vectors()
    trans = [i for i, v in enumerate(vec) if v[0] != 0.0]
    rng = np.random.default_rng(seed)
    world = World(SCENARIO, seed=seed)
    rows = []
    for k in range(n):
        a = trans[k % len(trans)]
        d = float(vec[a, 0])
        th = float(rng.uniform(-math.pi, math.pi))
        x, y = 3.5 + float(rng.uniform(-0.2, 0.2)), 3.0 + float(rng.uniform(-0.2, 0.2))
        lat = float(rng.uniform(-1.0, 1.0)) * reach * 0.98
        gap = float(rng.uniform(0.0, abs(d)))
        along = math.copysign(math.sqrt(reach * reach - lat * lat) + gap, d)
        c, s = math.cos(th), math.sin(th)
        ox, oy = x + c * along - s * lat, y + s * along + c * lat
        world.set_pose(x, y, th)
        world.place_object(ox, oy)
        r = world.execute(names[a])
        rows.append((a, *r.pose_before, *r.object_before, *r.pose_after, *r.object_after))
    arr = np.array(rows)
    return {"a": arr[:, 0].astype(int), "pb": arr[:, 1:4], "ob": arr[:, 4:6], "pa": arr[:, 6:9], "oa": arr[:, 9:11],
            "reach": np.array(reach), "r_robot": np.array(geom.robot_radius), "r_object": np.array(geom.object_radius)}


def predict(d: dict[str, np.ndarray], push: str) -> np.ndarray:
    pb, pa, ob = d["pb"], d["pa"], d["ob"]
    c, s = np.cos(pb[:, 2]), np.sin(pb[:, 2])
    wx, wy = pa[:, 0] - pb[:, 0], pa[:, 1] - pb[:, 1]
    dx, dy = c * wx + s * wy, -s * wx + c * wy
    dth = (pa[:, 2] - pb[:, 2] + np.pi) % (2 * np.pi) - np.pi
    _, _, _, ox, oy, _, _ = step(pb[:, 0], pb[:, 1], pb[:, 2], ob[:, 0], ob[:, 1], dx, dy, dth,
                                 r_robot=float(d["r_robot"]), r_object=float(d["r_object"]), push=push)
    return np.stack([ox, oy], axis=1) - ob


def errors(sim: np.ndarray, pred: np.ndarray) -> tuple[float, float, float, float]:
    ns, npd = np.hypot(*sim.T), np.hypot(*pred.T)
    both = (ns > 0.01) & (npd > 0.01)
    ang = np.abs((np.arctan2(sim[:, 1], sim[:, 0]) - np.arctan2(pred[:, 1], pred[:, 0]) + np.pi) % (2 * np.pi) - np.pi)
    end = np.hypot(*(sim - pred).T)
    return (float(np.degrees(ang[both]).mean()) if both.any() else math.nan, float(np.abs(ns - npd).mean()),
            float(end.mean()), float((end < 0.05).mean()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    d = sample(args.samples, args.seed)
    sim = d["oa"] - d["ob"]
    names = load_geometry(SCENARIO).action_set.names
    print(f"{SCENARIO}: {args.samples} pushes (seed {args.seed}); errors vs the pymunk simulator")
    print(f"{'model':8} {'action':6} {'n':>4} {'dir err (deg)':>14} {'dist err (m)':>13} {'end err (m)':>12} {'<0.05 m':>8}")
    for push in ("motion", "centres"):
        pred = predict(d, push)
        for a in [*sorted(set(d["a"].tolist())), None]:
            m = np.ones(len(sim), bool) if a is None else d["a"] == a
            e = errors(sim[m], pred[m])
            label = "all" if a is None else names[a]
            print(f"{push:8} {label:6} {int(m.sum()):4d} {e[0]:14.1f} {e[1]:13.3f} {e[2]:12.3f} {e[3]:8.0%}")


if __name__ == "__main__":
    main()
