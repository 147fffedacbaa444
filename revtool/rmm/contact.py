"""A push model fitted to logged pushes (thesis App. E §V.D, the sample-based RMM).

"Experienced pushes of the object are compared with the simulated ones using different
parameters; the best parameters are chosen." Here the simulated ones come from
:func:`revtool.rmm.dynamics.step` fed the robot's *actual* motion of each logged step (so
actuation noise is not counted against the contact model), and the parameters are those
of the :class:`~revtool.rmm.dynamics.Contact` family plus a slide per action:

- the direction rule — the contact friction angle ``β`` (0°: along the line of centres,
  90°: along the robot's motion, the nominal model);
- the transfer ratio — how far the object slides on after the push, per translation
  (``slide``, metres at full speed);
- the rear compartment — a pusher disc ``rear_radius`` around a point ``rear_offset``
  behind the robot centre that backward motions push with.

:func:`fit_contact` picks them by coordinate search on a training share of the pushes
(deterministic: fixed grids, refined twice) and reports the end-point error
``|Δ_logged − Δ_model|`` on the held-out rest beside the nominal (``"motion"``) and the
line-of-centres (``"centres"``) models. :func:`fitted_outcome_model` turns the fit into the
outcome model the RMM and the cycle table use (its ``contact`` and ``slide_mean``).

The samples (:class:`PushData`) come from a step table of simulator logs — the reading
layer gives ground-truth poses and ``/revtool/object`` positions at step boundaries
(``table.meta``) — or from arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from revtool.core.angles import wrap_angle
from revtool.core.errors import ModelError
from revtool.core.steptable import StepTable
from revtool.rmm.dynamics import CENTRES, MOTION, Contact, step
from revtool.rmm.geometry import Geometry
from revtool.rmm.outcomes import CONTACT_EPS, OutcomeModel

# Grids of the coordinate search (refined around the best value twice).
FRICTION_GRID = np.linspace(0.0, 90.0, 19)
SLIDE_GRID = np.linspace(0.0, 0.3, 16)
REAR_OFFSET_GRID = np.linspace(0.0, 0.4, 17)
REAR_RADIUS_GRID = np.linspace(0.1, 0.45, 15)


@dataclass(frozen=True)
class PushData:
    """Logged translation steps near the object: world poses and object positions."""

    action: np.ndarray  # (N,) action ids
    pose_before: np.ndarray  # (N, 3)
    pose_after: np.ndarray
    object_before: np.ndarray  # (N, 2)
    object_after: np.ndarray

    def __len__(self) -> int:
        return len(self.action)

    @classmethod
    def from_arrays(cls, geometry: Geometry, action: np.ndarray, pose_before: np.ndarray, pose_after: np.ndarray,
                    object_before: np.ndarray, object_after: np.ndarray) -> PushData:
        """Keep the translations whose swept robot could reach the object, away from the walls.

        (A log's collision flag also marks every push — the object resisted the motion — so
        wall contacts are told by the geometry: robot or object ending within 2 cm of one.)
        """
        aid = np.asarray(action, dtype=np.int64).reshape(-1)
        n = len(aid)
        arrs = [np.asarray(a, dtype=np.float64) for a in (pose_before, pose_after, object_before, object_after)]
        for a, w in zip(arrs, (3, 3, 2, 2), strict=True):
            if a.shape != (n, w):
                raise ModelError(f"push data: expected ({n}, {w}) arrays, got {a.shape}")
        pb, pa, ob, oa = arrs
        vec = geometry.action_set.vectors()
        ok = (aid >= 0) & (aid < len(vec))
        trans = ok & (vec[np.where(ok, aid, 0), 0] != 0.0)
        finite = np.isfinite(pb).all(1) & np.isfinite(pa).all(1) & np.isfinite(ob).all(1) & np.isfinite(oa).all(1)
        near_d = np.abs(vec[np.where(ok, aid, 0), 0]) + 1.0 + geometry.robot_radius + geometry.object_radius
        near = np.hypot(ob[:, 0] - pb[:, 0], ob[:, 1] - pb[:, 1]) < near_d
        room = geometry.room
        off_walls = room.contains(pa[:, 0], pa[:, 1], geometry.robot_radius + 0.02) & room.contains(
            oa[:, 0], oa[:, 1], geometry.object_radius + 0.02)
        keep = trans & finite & near & off_walls
        return cls(aid[keep], pb[keep], pa[keep], ob[keep], oa[keep])

    @classmethod
    def from_table(cls, geometry: Geometry, table: StepTable) -> PushData:
        """From a step table of simulator logs (``table.meta`` poses and object positions)."""
        missing = [k for k in ("pose_before", "pose_after", "object_before", "object_after") if k not in table.meta]
        if missing:
            src = ", ".join(s.path for s in table.sources) or "step table"
            raise ModelError(f"{src}: no {', '.join(missing)} in the step table: fitting a contact model needs "
                             "ground-truth poses and /revtool/object positions (coverage-room simulator logs)")
        if table.action_set is None or tuple(table.action_set.names) != tuple(geometry.action_set.names):
            raise ModelError(f"step table actions differ from scenario {geometry.scenario}'s")
        m = table.meta
        return cls.from_arrays(geometry, table.action_id, m["pose_before"], m["pose_after"], m["object_before"],
                               m["object_after"])

    def subset(self, mask: np.ndarray) -> PushData:
        return PushData(self.action[mask], self.pose_before[mask], self.pose_after[mask], self.object_before[mask],
                        self.object_after[mask])

    def split(self, train_fraction: float = 0.7, seed: int = 0) -> tuple[PushData, PushData]:
        """A seeded random split into training and held-out samples."""
        order = np.random.default_rng(seed).permutation(len(self))
        k = round(train_fraction * len(self))
        train = np.zeros(len(self), bool)
        train[order[:k]] = True
        return self.subset(train), self.subset(~train)

    @property
    def pushed(self) -> np.ndarray:
        """(N,) bool: the logged object moved (more than sensor noise)."""
        moved: np.ndarray = np.hypot(*(self.object_after - self.object_before).T) > CONTACT_EPS
        return moved

    def predict(self, geometry: Geometry, contact: Contact, slide: np.ndarray) -> np.ndarray:
        """(N, 2) the model's object displacement for each step's actual robot motion."""
        pb, pa, ob = self.pose_before, self.pose_after, self.object_before
        c, s = np.cos(pb[:, 2]), np.sin(pb[:, 2])
        wx, wy = pa[:, 0] - pb[:, 0], pa[:, 1] - pb[:, 1]
        dx, dy = c * wx + s * wy, -s * wx + c * wy
        dth = wrap_angle(pa[:, 2] - pb[:, 2])
        # The translation phase only (rotations never push in the model).
        _, _, _, ox, oy, _, _ = step(pb[:, 0], pb[:, 1], pb[:, 2], ob[:, 0], ob[:, 1], dx, dy, 0.0 * dth,
                                     r_robot=geometry.robot_radius, r_object=geometry.object_radius,
                                     slide=np.asarray(slide, dtype=np.float64)[self.action], push=contact)
        disp: np.ndarray = np.stack([ox, oy], axis=1) - ob
        return disp

    def endpoint_error(self, geometry: Geometry, contact: Contact, slide: np.ndarray) -> np.ndarray:
        """(N,) |Δ_logged − Δ_model| in metres."""
        d = (self.object_after - self.object_before) - self.predict(geometry, contact, slide)
        err: np.ndarray = np.hypot(d[:, 0], d[:, 1])
        return err


@dataclass(frozen=True)
class ContactFit:
    """The chosen contact model and slides, with the errors it was chosen by."""

    contact: Contact
    slide: np.ndarray  # (A,) m per action
    train_error: float  # mean end-point error over the training steps (m)
    n_train: int
    n_pushes: int  # training steps where the logged object moved

    def to_dict(self, names: tuple[str, ...]) -> dict[str, Any]:
        return {"contact": self.contact.to_dict(), "slide": {n: float(v) for n, v in zip(names, self.slide, strict=True)},
                "train_error_m": self.train_error, "n_train": self.n_train, "n_pushes": self.n_pushes}


def _refine(grid: np.ndarray, best: float, lo: float, hi: float) -> np.ndarray:
    step_ = float(grid[1] - grid[0]) if len(grid) > 1 else 0.0
    return np.clip(np.linspace(best - step_, best + step_, 9), lo, hi)


def fit_contact(geometry: Geometry, data: PushData, *, rear: bool = True, rounds: int = 3) -> ContactFit:
    """Fit the contact model's parameters to ``data`` by coordinate search (module docstring).

    ``rear=False`` leaves the rear pusher out (backward pushes use the round body).
    """
    if len(data) == 0 or not data.pushed.any():
        raise ModelError("contact fit: no logged pushes of the object (translations that moved it)")
    vec = geometry.action_set.vectors()
    n_a = len(vec)
    back = vec[:, 0] < 0.0
    sample_back = back[data.action]
    fwd_data, back_data = data.subset(~sample_back), data.subset(sample_back)

    def err(d: PushData, c: Contact, sl: np.ndarray) -> float:
        return float(d.endpoint_error(geometry, c, sl).mean()) if len(d) else 0.0

    contact = Contact(friction_deg=45.0, name="fitted")
    slide = np.zeros(n_a)
    g_friction, g_offset, g_radius = FRICTION_GRID, REAR_OFFSET_GRID, REAR_RADIUS_GRID
    g_slide = {a: SLIDE_GRID for a in range(n_a)}
    for _ in range(rounds):
        # Direction rule on every push; the rear disc on backward pushes; the slides per action.
        vals = [(err(data, replace(contact, friction_deg=float(b)), slide), float(b)) for b in g_friction]
        best_b = min(vals)[1]
        contact = replace(contact, friction_deg=best_b)
        g_friction = _refine(g_friction, best_b, 0.0, 90.0)
        if rear and len(back_data):
            cand = [(err(back_data, replace(contact, rear_offset=float(o), rear_radius=float(r)), slide), float(o), float(r))
                    for o in g_offset for r in g_radius]
            _, bo, br = min(cand)
            contact = replace(contact, rear_offset=bo, rear_radius=br)
            g_offset = _refine(g_offset, bo, 0.0, 0.6)
            g_radius = _refine(g_radius, br, 0.05, 0.6)
        for a in range(n_a):
            if vec[a, 0] == 0.0:
                continue
            sub = (back_data if back[a] else fwd_data)
            sub = sub.subset(sub.action == a)
            if not len(sub):
                continue
            best = min((err(sub, contact, np.where(np.arange(n_a) == a, float(v), slide)), float(v)) for v in g_slide[a])
            slide[a] = best[1]
            g_slide[a] = _refine(g_slide[a], best[1], 0.0, 0.5)
    return ContactFit(contact, slide.copy(), err(data, contact, slide), len(data), int(data.pushed.sum()))


def reference_models(geometry: Geometry) -> dict[str, tuple[Contact, np.ndarray]]:
    """The two unfitted models the fit is compared with: nominal (motion) and line of centres."""
    zero = np.zeros(len(geometry.action_set.actions))
    return {"motion": (MOTION, zero), "centres": (CENTRES, zero)}


def fitted_outcome_model(base: OutcomeModel, fit: ContactFit) -> OutcomeModel:
    """``base`` (its robot statistics) with the fitted contact model and slides."""
    return replace(base, contact=fit.contact, slide_mean=np.asarray(fit.slide, dtype=np.float64),
                   slide_std=np.zeros_like(base.slide_std), source=f"{base.source}+fitted-contact")


def held_out_table(geometry: Geometry, test: PushData, models: dict[str, tuple[Contact, np.ndarray]]
                   ) -> list[dict[str, Any]]:
    """Per model and action (and all): pushes, mean direction / distance / end-point error."""
    names = geometry.action_set.names
    sim = test.object_after - test.object_before
    rows = []
    for label, (contact, slide) in models.items():
        pred = test.predict(geometry, contact, slide)
        for a in [*sorted(set(test.action.tolist())), None]:
            m = np.ones(len(test), bool) if a is None else test.action == a
            pushed = m & test.pushed
            s_, p_ = sim[pushed], pred[pushed]
            ns, npd = np.hypot(*s_.T), np.hypot(*p_.T)
            both = (ns > 0.01) & (npd > 0.01)
            ang = np.abs(wrap_angle(np.arctan2(s_[:, 1], s_[:, 0]) - np.arctan2(p_[:, 1], p_[:, 0])))
            end = np.hypot(*(s_ - p_).T)
            end_all = np.hypot(*(sim[m] - pred[m]).T)
            rows.append({
                "model": label, "action": "all" if a is None else names[a], "n": int(m.sum()), "pushes": int(pushed.sum()),
                "dir_err_deg": float(np.degrees(ang[both]).mean()) if both.any() else math.nan,
                "dist_err_m": float(np.abs(ns - npd).mean()) if len(ns) else math.nan,
                "end_err_m": float(end.mean()) if len(end) else math.nan,
                "within_5cm": float((end < 0.05).mean()) if len(end) else math.nan,
                "end_err_all_m": float(end_all.mean()) if len(end_all) else math.nan,
            })
    return rows


__all__ = ["ContactFit", "PushData", "fit_contact", "fitted_outcome_model", "held_out_table", "reference_models"]
