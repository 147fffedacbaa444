"""Data acquisition in the simulator (thesis §4.2 "Data acquisition"), without a log file.

The robot takes uniformly random actions of the coverage room; revtool records the
ground-truth pose and the object position before and after each, and
:meth:`revtool.rmm.OutcomeModel.from_samples` turns them into the outcome model. Pushes
are rare in a free random walk, so the encounters are staged: before each step the robot
is placed at a random pose inside the target area (clear of the walls) and the object,
with probability ``contact_fraction``, at a random spot in the zone that the action
sweeps (otherwise well away from the robot). Everything is seeded (the simulator is
deterministic for a seed).

This is the in-process twin of recording a ``random``-pattern log (recipe
``coverage-acquisition``) and reading it back, for when the reading layer does not
provide object positions.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from revtool.core.errors import ModelError
from revtool.rmm.geometry import Geometry, load_geometry
from revtool.rmm.outcomes import OutcomeModel


def acquire(
    scenario: str = "coverage-room-v1",
    *,
    steps: int = 2000,
    seed: int = 1,
    contact_fraction: float = 0.3,
    on_progress: Callable[[int, int], None] | None = None,
) -> OutcomeModel:
    """Run ``steps`` random actions in the simulator and return their outcome model."""
    from sim_logger.errors import SimError
    from sim_logger.world import World

    if steps < 1:
        raise ModelError(f"acquisition: steps must be >= 1, got {steps}")
    if not 0.0 <= contact_fraction <= 1.0:
        raise ModelError(f"acquisition: contact_fraction must be in [0, 1], got {contact_fraction}")
    geom: Geometry = load_geometry(scenario)
    try:
        world = World(scenario, seed=seed, record_cmd_vel=False)
    except SimError as err:
        raise ModelError(str(err)) from err
    rng = np.random.default_rng(seed)
    vec = geom.action_set.vectors()
    names = geom.action_set.names
    room = geom.room
    reach = geom.robot_radius + geom.object_radius
    # Keep the robot's whole body (rear compartment included) and the object off the walls.
    margin = float(np.abs(vec[:, 0]).max()) + 0.5 + 2 * geom.object_radius + 0.2
    if room.xmax - room.xmin <= 2 * margin or room.ymax - room.ymin <= 2 * margin:
        raise ModelError(f"scenario {geom.scenario}: room too small for staged acquisition")
    n = int(steps)
    aid = rng.integers(0, len(names), n)
    pb = np.zeros((n, 3))
    pa = np.zeros((n, 3))
    ob = np.zeros((n, 2))
    oa = np.zeros((n, 2))
    for i in range(n):
        a = int(aid[i])
        x = rng.uniform(room.xmin + margin, room.xmax - margin)
        y = rng.uniform(room.ymin + margin, room.ymax - margin)
        th = rng.uniform(-math.pi, math.pi)
        d = vec[a, 0]
        contact = bool(d != 0.0 and rng.random() < contact_fraction)
        # In the swept zone: ahead along the motion, laterally within reach.
        along = math.copysign(rng.uniform(reach, abs(d) + reach), d) if contact else 0.0
        side = rng.uniform(-reach, reach) if contact else 0.0
        c, s = math.cos(th), math.sin(th)
        ox, oy = x + c * along - s * side, y + s * along + c * side
        if not contact:
            # Anywhere in the room, out of the action's reach.
            r_o = geom.object_radius + 0.05
            while True:
                ox = rng.uniform(room.xmin + r_o, room.xmax - r_o)
                oy = rng.uniform(room.ymin + r_o, room.ymax - r_o)
                if math.hypot(ox - x, oy - y) > abs(d) + reach + 0.6:
                    break
        try:
            world.set_pose(x, y, th)
            world.place_object(ox, oy)
            r = world.execute(names[a])
        except SimError as err:
            raise ModelError(f"acquisition step {i}: {err}") from err
        pb[i] = r.pose_before
        pa[i] = r.pose_after
        ob[i] = r.object_before
        oa[i] = r.object_after
        if on_progress and (i % 100 == 99 or i == n - 1):
            on_progress(i + 1, n)
    prov = ({"acquisition": f"sim_logger World({geom.scenario!r}, seed={seed}), {n} staged random steps, "
                            f"contact_fraction={contact_fraction}"},)
    return OutcomeModel.from_samples(geom, aid, pb, pa, ob, oa, provenance=prov, source="acquisition")


__all__ = ["acquire"]
