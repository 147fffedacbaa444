"""Vectorized robot–object dynamics of the RMM's internal simulation (thesis §4.2).

The robot is a disc of radius ``r_robot``; the movable object a disc of radius
``r_object``. One action displaces the robot by ``(dx, dy)`` in its own frame (a straight
translation along ``theta + atan2(dy, dx)``) and then turns it by ``dtheta``. The contact
model is analytic:

- when the swept robot disc (a stadium of radius ``r_robot`` around the travelled segment)
  meets the object disc, contact begins after ``t_c`` metres of travel, where
  ``|P + t_c u - O| = r_robot + r_object``;
- from then on the object is pushed along the motion direction ``u``: it moves by the
  remaining travel ``D - t_c`` plus ``slide`` (how far it keeps sliding on the floor after
  the robot stops; measured by data acquisition, 0 for the nominal model);
- rotations turn the disc about its centre and never touch the object.

Walls (online RMM only) are the inside of an axis-aligned rectangle: the robot stops when
its disc reaches a wall, or when it pushes the object against one (the object stops at
the wall and the robot at the object). Either counts as a wall collision (``R`` ×100).

Every function broadcasts over numpy arrays: one call advances many candidate paths and
many noisy outcomes at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CONTACT_TOL = 1e-9  # m


@dataclass(frozen=True)
class Room:
    """Axis-aligned rectangular room, inner wall faces in metres."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    def contains(self, x: np.ndarray | float, y: np.ndarray | float, margin: float) -> np.ndarray:
        x = np.asarray(x)
        y = np.asarray(y)
        return (x >= self.xmin + margin) & (x <= self.xmax - margin) & (y >= self.ymin + margin) & (y <= self.ymax - margin)


def _free_travel(px: np.ndarray, py: np.ndarray, ux: np.ndarray, uy: np.ndarray, room: Room, margin: float) -> np.ndarray:
    """Distance a disc of radius ``margin`` at ``p`` can travel along unit ``u`` inside ``room``."""
    big = np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(ux > 0, (room.xmax - margin - px) / ux, np.where(ux < 0, (room.xmin + margin - px) / ux, big))
        ty = np.where(uy > 0, (room.ymax - margin - py) / uy, np.where(uy < 0, (room.ymin + margin - py) / uy, big))
    return np.maximum(np.minimum(tx, ty), 0.0)


Num = np.ndarray | float


def step(
    x: Num,
    y: Num,
    th: Num,
    ox: Num,
    oy: Num,
    dx: Num,
    dy: Num,
    dth: Num,
    *,
    r_robot: float,
    r_object: float,
    slide: Num = 0.0,
    room: Room | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Advance robot pose ``(x, y, th)`` and object ``(ox, oy)`` by one action.

    ``(dx, dy, dth)`` is the robot's displacement in its own frame (nominal vector plus
    noise). Returns ``(x, y, th, ox, oy, travelled, collided)``: the new state, the metres
    the robot actually travelled and whether it hit a wall (or pushed the object into one).
    """
    x, y, th, ox, oy, dx, dy, dth = np.broadcast_arrays(
        *(np.asarray(v, dtype=np.float64) for v in (x, y, th, ox, oy, dx, dy, dth))
    )
    dist = np.hypot(dx, dy)
    phi = th + np.arctan2(dy, dx)
    ux = np.cos(phi)
    uy = np.sin(phi)
    wx = ox - x
    wy = oy - y
    along = wx * ux + wy * uy
    perp2 = wx * wx + wy * wy - along * along
    reach = r_robot + r_object
    with np.errstate(invalid="ignore"):
        t_c = along - np.sqrt(np.maximum(reach * reach - perp2, 0.0))
    # Contact when the object lies within the stadium swept by the robot disc, ahead of it.
    # Grazing by less than CONTACT_TOL is no contact: exactly tangent cases (common on the
    # 0.03 m grid) must not depend on float rounding.
    inner = reach - CONTACT_TOL
    contact = (perp2 < inner * inner) & (along > 0.0) & (t_c < dist - CONTACT_TOL)
    t_c = np.maximum(t_c, 0.0)
    travel = dist.copy()
    push = np.where(contact, dist - t_c + slide, 0.0)
    collided = np.zeros(dist.shape, dtype=bool)
    if room is not None:
        t_wall = _free_travel(x, y, ux, uy, room, r_robot)
        o_wall = _free_travel(ox, oy, ux, uy, room, r_object)
        pushed_to_wall = contact & (dist - t_c > o_wall)
        # The object stops at the wall; the robot stops against it.
        travel = np.where(pushed_to_wall, np.minimum(travel, t_c + o_wall), travel)
        push = np.where(contact, np.minimum(push, o_wall), push)
        hit_wall = t_wall < travel
        travel = np.minimum(travel, t_wall)
        # A robot stopped by the wall before reaching the object does not push it as far.
        push = np.where(contact & hit_wall, np.clip(travel - t_c, 0.0, None), push)
        collided = hit_wall | pushed_to_wall
    nx = x + travel * ux
    ny = y + travel * uy
    nox = ox + push * ux
    noy = oy + push * uy
    nth = th + dth
    return nx, ny, nth, nox, noy, travel, collided


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


__all__ = ["CONTACT_TOL", "Room", "step", "wrap_angle"]
