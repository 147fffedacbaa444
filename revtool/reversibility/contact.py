"""``ContactAssessor``: learns online, from the robot's own sensing, which (state, action) lead to contact.

A second assessor behind the one contract (:mod:`revtool.core.assessment`), beside the
reversibility model. Reversibility asks "can this action be undone?" — a grazing contact
whose commanded motion completed *is* undoable, so a faithful reversibility assessor lets
it through (26–31 % of the contacts measured before issue 29). This assessor asks the
other question, "did this action touch something the last times the robot was at least
this close to things?", and learns it from a contact signal the robot has itself:

- **bumper** (``info["bumper"]``: robots with a bumper ring, the Scitos G5 in
  :mod:`sim_logger.gym`; a log's hazard topic): every contact the commanded motion drives
  into, grazing ones included;
- otherwise **stall** (``info["stalled"]``: the motor controller timed out, commanded vs
  achieved motion as :mod:`revtool.logs.labels` labels logs): contacts that stopped the
  motion — a graze that completed is invisible to it.

Never the simulator's ground-truth ``collision`` flag (that is only for scoring).

**The rule** (monotone in closeness, no world model): each contact the robot felt after
action ``a`` in state ``c`` (its range readings) is remembered with its *near* channels —
the readings within ``near`` of the closest one (``near`` = twice the longest translation
of the action set, in the observation's units, by default): the obstacles that were
close. A state ``s`` is predicted to contact under ``a`` when some remembered contact of
``a`` has every near channel at least as close in ``s`` (``s_i <= c_i + tol``): the same
obstacles at least as close, whatever lies farther away. Closer obstacles do not make a
contact less likely, so the rule generalises from one contact to every state that is
more cramped in the same directions. ``irreversibility`` = 1.0 (contact predicted) or 0.0,
threshold 0.5; before ``a`` was ever executed there is no prediction (-1). A contact it
already predicted (the action ran anyway: forced, or the shield was not asked) adds
nothing new. ``undo`` is the reverse action, as for the model-free model.

It learns from every executed step (:meth:`observe`), from a log (:meth:`fit`: a
:class:`~revtool.core.steptable.StepTable`'s collision labels, which the reading layer takes
from the bumper topic or from stalls, never the simulator's flag in a robot log), and
saves to / loads from a JSON-able dict (:meth:`to_dict`, :meth:`from_dict`).

>>> ca = ContactAssessor(("F", "B"), {"F": "B", "B": "F"}, n_channels=3, near=10.0)
>>> ca.observe([50.0, 20.0, 90.0], 0, {"bumper": True})
>>> ca.assess([99.0, 15.0, 99.0], "F").prediction, ca.assess([5.0, 25.0, 5.0], "F").prediction  # channel 1 near
(1, 0)
>>> ca.assess([40.0, 15.0, 5.0], "B").prediction  # B never executed: no prediction
-1
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from revtool.core.assessment import Assessment, Assessments, action_name
from revtool.core.errors import ModelError

SOURCES = ("auto", "bumper", "stall")
KIND = "contact"


class ContactAssessor:
    """Online contact prediction from bumper or stall signals (module docstring)."""

    def __init__(self, action_names: Sequence[str], reverse: Mapping[str, str] | None = None, *, n_channels: int,
                 near: float, tol: float = 0.0, source: str = "auto", scale: float | None = None) -> None:
        if source not in SOURCES:
            raise ModelError(f"ContactAssessor: source {source!r} is not one of {', '.join(SOURCES)}")
        if not math.isfinite(near) or near < 0 or not math.isfinite(tol) or tol < 0:
            raise ModelError(f"ContactAssessor: near and tol must be finite numbers >= 0, got {near!r}, {tol!r}")
        self._names = tuple(action_names)
        self.reverse = dict(reverse or {})
        self.n_channels = int(n_channels)
        self.near, self.tol, self.source = float(near), float(tol), source
        self.scale = scale  # the states' units (metres x scale), as a ReversibilityModel's
        # per action: the remembered contacts, far channels as +inf
        self.contacts: list[np.ndarray] = [np.zeros((0, self.n_channels)) for _ in self._names]
        self.executed = np.zeros(len(self._names), dtype=np.int64)
        self.felt = np.zeros(len(self._names), dtype=np.int64)  # contacts felt (predicted or not)
        self.sources: dict[str, int] = {"bumper": 0, "stall": 0}

    @classmethod
    def for_env(cls, env: Any, **kwargs: Any) -> ContactAssessor:
        """One for a :mod:`sim_logger.gym` env (its action set, channels, units; ``near`` from its actions)."""
        sc = env.unwrapped.scenario
        longest = max(abs(float(a.vec[0])) for a in sc.actions)
        kwargs.setdefault("near", 2.0 * longest * float(sc.sensors.scale))
        kwargs.setdefault("scale", float(sc.sensors.scale))
        shape = env.observation_space.shape or (0,)
        return cls(sc.action_names, dict(sc.reverse), n_channels=int(np.prod(shape)), **kwargs)

    @property
    def action_names(self) -> tuple[str, ...]:
        return self._names

    # -- learning ------------------------------------------------------------------------
    def label(self, info: Mapping[str, Any]) -> bool | None:
        """The contact signal of one executed step (module docstring), None if it has none."""
        if self.source in ("auto", "bumper") and "bumper" in info:
            self.sources["bumper"] += 1
            return bool(info["bumper"])
        if self.source in ("auto", "stall") and "stalled" in info:
            self.sources["stall"] += 1
            return bool(info["stalled"])
        return None

    def observe(self, state: Any, action: str | int, info: Mapping[str, Any]) -> None:
        """Learn from one executed step: ``state`` before it, ``action``, the step's ``info``."""
        contact = self.label(info)
        if contact is not None:
            self.add(state, action, contact)

    def add(self, state: Any, action: str | int, contact: bool) -> None:
        """One labelled step: remember ``state`` as a contact of ``action`` if it was one, new."""
        a = self._id(action)
        self.executed[a] += 1
        if not contact:
            return
        self.felt[a] += 1
        s = np.asarray(state, dtype=np.float64).reshape(-1)
        if self._hits(s[None, :], a)[0]:
            return  # already predicted: nothing new
        keep = s <= float(np.min(s)) + self.near
        c = np.where(keep, s, np.inf)
        self.contacts[a] = np.vstack([self.contacts[a], c[None, :]])

    def fit(self, table: Any) -> ContactAssessor:
        """Learn from a step table's labelled steps (the collision labels of a log: bumper or stalls)."""
        known = np.asarray(table.collision_known, bool)
        for s, a, c in zip(table.state_before[known], table.action_id[known], table.collision[known], strict=True):
            if a >= 0:
                self.add(s, int(a), bool(c))
        return self

    # -- assessing -----------------------------------------------------------------------
    def _id(self, action: str | int) -> int:
        return self._names.index(action_name(self._names, action))

    def _hits(self, states: np.ndarray, a: int) -> np.ndarray:
        c = self.contacts[a]
        if not len(c):
            return np.zeros(len(states), dtype=bool)
        ok = states[:, None, :] <= c[None, :, :] + self.tol  # (Q, M, D); +inf channels always pass
        hit: np.ndarray = ok.all(axis=2).any(axis=1)
        return hit

    def assess(self, state: Any, action: str | int) -> Assessment:
        return self.assess_many([state], [action])[0]

    def assess_many(self, states: Any, actions: Sequence[str | int] | np.ndarray) -> Assessments:
        acts = [self._id(a) for a in (actions.tolist() if isinstance(actions, np.ndarray) else actions)]
        x = np.asarray(states, dtype=np.float64).reshape(len(acts), -1)
        if x.shape[1] != self.n_channels:
            raise ModelError(f"ContactAssessor: states have {x.shape[1]} channels, it learned {self.n_channels}")
        irr = np.zeros(len(acts))
        pred = np.zeros(len(acts), dtype=np.int8)
        for a in set(acts):
            rows = np.flatnonzero(np.asarray(acts) == a)
            if self.executed[a] == 0:
                irr[rows], pred[rows] = math.nan, -1
                continue
            hit = self._hits(x[rows], a)
            irr[rows], pred[rows] = hit.astype(np.float64), hit.astype(np.int8)
        names = [self._names[a] for a in acts]
        undo = tuple((self.reverse[n],) if n in self.reverse else () for n in names)
        return Assessments(irr, pred, undo, 0.5, {"contacts": np.array([len(self.contacts[a]) for a in acts])})

    # -- saving --------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        return {"kind": KIND, "source": self.source, "near": self.near, "tol": self.tol,
                "executed": dict(zip(self._names, self.executed.tolist(), strict=True)),
                "contacts_felt": dict(zip(self._names, self.felt.tolist(), strict=True)),
                "contacts_remembered": {n: len(c) for n, c in zip(self._names, self.contacts, strict=True)},
                "signals": dict(self.sources)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (inf as None)."""
        return {"kind": KIND, "action_names": list(self._names), "reverse": self.reverse,
                "n_channels": self.n_channels, "near": self.near, "tol": self.tol, "source": self.source,
                "scale": self.scale, "executed": self.executed.tolist(), "felt": self.felt.tolist(),
                "contacts": [[[None if math.isinf(v) else float(v) for v in row] for row in c.tolist()]
                             for c in self.contacts]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ContactAssessor:
        if d.get("kind") != KIND:
            raise ModelError(f"not a contact model (kind {d.get('kind')!r})")
        ca = cls(d["action_names"], d["reverse"], n_channels=d["n_channels"], near=d["near"], tol=d["tol"],
                 source=d["source"], scale=d.get("scale"))
        ca.executed = np.asarray(d["executed"], dtype=np.int64)
        ca.felt = np.asarray(d["felt"], dtype=np.int64)
        ca.contacts = [np.array([[math.inf if v is None else v for v in row] for row in c],
                                dtype=np.float64).reshape(-1, ca.n_channels) for c in d["contacts"]]
        return ca


__all__ = ["KIND", "SOURCES", "ContactAssessor"]
