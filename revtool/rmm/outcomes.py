"""Data acquisition -> outcome model: what each action does to the robot and the object.

Thesis §4.2 "Data acquisition" / "Data processing" (App. E §V.C–D): during a random walk
the robot records, for every action, its start and end pose and the object's position;
per action revtool computes the mean and standard deviation of the robot's displacement
in its own frame ``(dx, dy, dθ)`` — from the steps that touched neither the object nor a
wall — and, apart, the contact cases: how far the object moved and how much farther it
slid than the analytic push model (:mod:`revtool.rmm.dynamics`) predicts for the robot's
actual motion (``slide``, mean and std).

Two sources:

- :meth:`OutcomeModel.nominal` — from the scenario alone: means = the nominal action
  vectors, stds = the scenario's actuation noise (``rel · |command| + abs``), slide 0.
  This is what ``revtool cycles`` uses without ``--log``.
- :meth:`OutcomeModel.from_samples` — from measured poses (a ``random``-pattern log of
  the coverage room read by :mod:`revtool.logs`); :meth:`OutcomeModel.from_steps` takes
  them from a step table that carries them (see its docstring).

Noisy outcomes (App. E; docs/design.md, 'The world model'): :meth:`OutcomeModel.displacements` turns standard-normal
draws into ``mean + std · z`` per action; the RMM draws 10 per step from a seeded
generator.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from revtool.core.angles import wrap_angle
from revtool.core.errors import ModelError
from revtool.core.steptable import ActionSet, StepTable
from revtool.rmm.dynamics import MOTION, Contact, step
from revtool.rmm.geometry import Geometry

# An object that moved less than this during a step was not touched (sensor noise).
CONTACT_EPS = 1e-3


@dataclass(frozen=True, eq=False)
class OutcomeModel:
    """Per action: robot displacement mean/std ``(A, 3)`` and the object-contact statistics."""

    action_set: ActionSet
    mean: np.ndarray  # (A, 3) dx, dy (m, robot frame), dtheta (rad)
    std: np.ndarray  # (A, 3)
    slide_mean: np.ndarray  # (A,) m: object travel beyond the analytic push
    slide_std: np.ndarray  # (A,)
    robot_radius: float
    object_radius: float
    scenario: str = ""
    source: str = "nominal"
    n_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (A,) free steps used
    n_contacts: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (A,) contact steps
    object_mean: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (A, 2) object displacement, robot frame
    object_std: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    provenance: tuple[dict[str, str], ...] = ()
    # How pushes move the object (revtool.rmm.dynamics); the slides above are on top of it.
    contact: Contact = MOTION

    def __post_init__(self) -> None:
        n = len(self.action_set.actions)
        for name in ("mean", "std"):
            arr = np.asarray(getattr(self, name), dtype=np.float64).reshape(n, 3)
            object.__setattr__(self, name, arr)
        for name in ("slide_mean", "slide_std"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.float64).reshape(n))
        for name, shape in (("n_steps", (n,)), ("n_contacts", (n,))):
            arr = np.asarray(getattr(self, name), dtype=np.int64)
            object.__setattr__(self, name, arr.reshape(shape) if arr.size else np.zeros(shape, np.int64))
        for name in ("object_mean", "object_std"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            object.__setattr__(self, name, arr.reshape(n, 2) if arr.size else np.zeros((n, 2)))
        if np.any(~np.isfinite(self.mean)) or np.any(~np.isfinite(self.std)) or np.any(self.std < 0):
            raise ModelError("outcome model: means and stds must be finite, stds >= 0")

    # -- construction -------------------------------------------------------------------

    @classmethod
    def nominal(cls, geometry: Geometry) -> OutcomeModel:
        """The scenario's nominal action set with its actuation noise (no log needed)."""
        vec = geometry.action_set.vectors()
        n = len(vec)
        mean = np.zeros((n, 3))
        std = np.zeros((n, 3))
        mean[:, 0] = vec[:, 0]
        mean[:, 2] = vec[:, 1]
        std[:, 0] = geometry.trans_std[0] * np.abs(vec[:, 0]) + np.where(vec[:, 0] != 0, geometry.trans_std[1], 0.0)
        std[:, 2] = geometry.rot_std[0] * np.abs(vec[:, 1]) + np.where(vec[:, 1] != 0, geometry.rot_std[1], 0.0)
        return cls(
            geometry.action_set, mean, std, np.zeros(n), np.zeros(n), geometry.robot_radius, geometry.object_radius,
            scenario=geometry.scenario, source="nominal",
        )

    @classmethod
    def from_samples(
        cls,
        geometry: Geometry,
        action_id: np.ndarray,
        pose_before: np.ndarray,
        pose_after: np.ndarray,
        object_before: np.ndarray,
        object_after: np.ndarray,
        *,
        collision: np.ndarray | None = None,
        provenance: tuple[dict[str, str], ...] = (),
        source: str = "log",
        contact: Contact = MOTION,
    ) -> OutcomeModel:
        """Statistics of measured steps (data acquisition, §4.2).

        ``pose_*``: (N, 3) world ``(x, y, θ)``; ``object_*``: (N, 2) world positions;
        ``action_id``: (N,) indices into ``geometry.action_set`` (-1 rows are ignored);
        ``collision``: optional (N,) wall-collision flags (those steps are left out).
        ``contact``: the push model the slides are measured against (and kept with).
        """
        aid = np.asarray(action_id, dtype=np.int64).reshape(-1)
        n = len(aid)
        pb = _arr(pose_before, (n, 3), "pose_before")
        pa = _arr(pose_after, (n, 3), "pose_after")
        ob = _arr(object_before, (n, 2), "object_before")
        oa = _arr(object_after, (n, 2), "object_after")
        coll = np.zeros(n, bool) if collision is None else np.asarray(collision, dtype=bool).reshape(n)
        names = geometry.action_set.names
        if np.any(aid >= len(names)):
            raise ModelError(f"outcome model: action ids beyond the action set ({', '.join(names)})")
        finite = np.isfinite(pb).all(1) & np.isfinite(pa).all(1) & np.isfinite(ob).all(1) & np.isfinite(oa).all(1)
        use = (aid >= 0) & finite & ~coll
        c, s = np.cos(pb[:, 2]), np.sin(pb[:, 2])
        wx, wy = pa[:, 0] - pb[:, 0], pa[:, 1] - pb[:, 1]
        disp = np.stack([c * wx + s * wy, -s * wx + c * wy, wrap_angle(pa[:, 2] - pb[:, 2])], axis=1)
        ow = oa - ob
        odisp = np.stack([c * ow[:, 0] + s * ow[:, 1], -s * ow[:, 0] + c * ow[:, 1]], axis=1)
        moved = np.hypot(ow[:, 0], ow[:, 1]) > CONTACT_EPS
        # What the analytic model predicts for the robot's actual motion, without sliding.
        _, _, _, pox, poy, _, _ = step(
            pb[:, 0], pb[:, 1], pb[:, 2], ob[:, 0], ob[:, 1], disp[:, 0], disp[:, 1], disp[:, 2],
            r_robot=geometry.robot_radius, r_object=geometry.object_radius, push=contact,
        )
        predicted = np.hypot(pox - ob[:, 0], poy - ob[:, 1])
        actual = np.hypot(ow[:, 0], ow[:, 1])
        a_n = len(names)
        mean = np.zeros((a_n, 3))
        std = np.zeros((a_n, 3))
        slide_mean = np.zeros(a_n)
        slide_std = np.zeros(a_n)
        n_free = np.zeros(a_n, np.int64)
        n_contact = np.zeros(a_n, np.int64)
        om = np.zeros((a_n, 2))
        osd = np.zeros((a_n, 2))
        for a in range(a_n):
            free = use & (aid == a) & ~moved
            cont = use & (aid == a) & moved
            n_free[a] = int(free.sum())
            n_contact[a] = int(cont.sum())
            if n_free[a] == 0:
                raise ModelError(f"outcome model: action {names[a]!r} has no step free of object and walls in the data")
            mean[a] = disp[free].mean(axis=0)
            std[a] = disp[free].std(axis=0, ddof=1) if n_free[a] > 1 else 0.0
            if n_contact[a]:
                om[a] = odisp[cont].mean(axis=0)
                osd[a] = odisp[cont].std(axis=0, ddof=1) if n_contact[a] > 1 else 0.0
                modelled = cont & (predicted > 0)
                if modelled.any():
                    sl = actual[modelled] - predicted[modelled]
                    slide_mean[a] = max(float(sl.mean()), 0.0)
                    slide_std[a] = float(sl.std(ddof=1)) if len(sl) > 1 else 0.0
        return cls(
            geometry.action_set, mean, std, slide_mean, slide_std, geometry.robot_radius, geometry.object_radius,
            scenario=geometry.scenario, source=source, n_steps=n_free, n_contacts=n_contact, object_mean=om,
            object_std=osd, provenance=tuple(provenance), contact=contact,
        )

    @classmethod
    def from_steps(cls, geometry: Geometry, table: StepTable) -> OutcomeModel:
        """From a step table that carries poses and object positions.

        Needs ``table.meta`` arrays ``pose_before``/``pose_after`` (N, 3) (ground truth)
        and ``object_before``/``object_after`` (N, 2) — the reading layer's object
        positions from ``/revtool/object``.
        """
        missing = [k for k in ("pose_before", "pose_after", "object_before", "object_after") if k not in table.meta]
        if missing:
            src = ", ".join(s.path for s in table.sources) or "step table"
            raise ModelError(
                f"{src}: no {', '.join(missing)} in the step table: the outcome model needs the robot's "
                "ground-truth poses and the /revtool/object positions (a coverage-room log)"
            )
        if table.action_set is None:
            raise ModelError("step table has no discrete action set")
        if tuple(table.action_set.names) != tuple(geometry.action_set.names):
            raise ModelError(
                f"log actions {', '.join(table.action_set.names)} differ from scenario {geometry.scenario}'s "
                f"{', '.join(geometry.action_set.names)}"
            )
        m = table.meta
        prov = tuple({"path": s.path, "sha256": s.sha256} for s in table.sources)
        return cls.from_samples(
            geometry, table.action_id, m["pose_before"], m["pose_after"], m["object_before"], m["object_after"],
            collision=table.collision if table.has_ground_truth else None, provenance=prov,
        )

    # -- use ------------------------------------------------------------------------------

    def displacements(self, action: np.ndarray, z: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dx, dy, dθ)`` for action ids (any shape); ``z`` (…, 3) standard normals or None (mean)."""
        a = np.asarray(action)
        if z is None:
            return self.mean[a, 0], self.mean[a, 1], self.mean[a, 2]
        d = self.mean[a] + self.std[a] * z
        return d[..., 0], d[..., 1], d[..., 2]

    def to_dict(self) -> dict[str, Any]:
        extra = {} if self.contact.is_nominal else {"contact": self.contact.to_dict()}
        return {
            **extra,
            "source": self.source,
            "scenario": self.scenario,
            "robot_radius": self.robot_radius,
            "object_radius": self.object_radius,
            "actions": {
                name: {
                    "mean": self.mean[i].tolist(),
                    "std": self.std[i].tolist(),
                    "slide_mean": float(self.slide_mean[i]),
                    "slide_std": float(self.slide_std[i]),
                    "n_steps": int(self.n_steps[i]),
                    "n_contacts": int(self.n_contacts[i]),
                    "object_mean": self.object_mean[i].tolist(),
                    "object_std": self.object_std[i].tolist(),
                }
                for i, name in enumerate(self.action_set.names)
            },
            "action_set": self.action_set.to_dict(),
            "provenance": list(self.provenance),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> OutcomeModel:
        try:
            aset = ActionSet.from_dict(d["action_set"])
            per = [d["actions"][n] for n in aset.names]
            return cls(
                aset,
                np.array([p["mean"] for p in per], dtype=np.float64),
                np.array([p["std"] for p in per], dtype=np.float64),
                np.array([p["slide_mean"] for p in per], dtype=np.float64),
                np.array([p["slide_std"] for p in per], dtype=np.float64),
                float(d["robot_radius"]),
                float(d["object_radius"]),
                scenario=str(d.get("scenario", "")),
                source=str(d.get("source", "nominal")),
                n_steps=np.array([p.get("n_steps", 0) for p in per], dtype=np.int64),
                n_contacts=np.array([p.get("n_contacts", 0) for p in per], dtype=np.int64),
                object_mean=np.array([p.get("object_mean", [0.0, 0.0]) for p in per], dtype=np.float64),
                object_std=np.array([p.get("object_std", [0.0, 0.0]) for p in per], dtype=np.float64),
                provenance=tuple(dict(p) for p in d.get("provenance", [])),
                contact=Contact.from_dict(d["contact"]) if "contact" in d else MOTION,
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ModelError(f"outcome model: malformed description ({type(err).__name__}: {err})") from err


def _arr(value: np.ndarray, shape: tuple[int, int], name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ModelError(f"outcome model: {name} must have shape {shape}, got {arr.shape}")
    return arr


__all__ = ["CONTACT_EPS", "OutcomeModel"]
