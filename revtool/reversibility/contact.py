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
from the bumper topic or from stalls, never the simulator's flag in a robot log; on a
simulator log, which has no other label, its ground-truth flag — the rule of ``revtool
evaluate``'s ``contact`` method), and from logs on the command line (:func:`learn_contact`,
``revtool learn --assessor contact``). It is saved as a model file of kind ``contact``
(:meth:`save`, :meth:`load`; docs/export.md) that the numpy-only runtime runs
(:class:`revtool.runtime.RuntimeContactModel`, whose rule and learning this class inherits, so
the two cannot answer differently), and to / from a JSON-able dict (:meth:`to_dict`, :meth:`from_dict`).

>>> ca = ContactAssessor(("F", "B"), {"F": "B", "B": "F"}, n_channels=3, near=10.0)
>>> ca.observe([50.0, 20.0, 90.0], 0, {"bumper": True})
>>> ca.assess([99.0, 15.0, 99.0], "F").prediction, ca.assess([5.0, 25.0, 5.0], "F").prediction  # channel 1 near
(1, 0)
>>> ca.assess([40.0, 15.0, 5.0], "B").prediction  # B never executed: no prediction
-1
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.errors import ModelError
from revtool.files import modelfile, modelkinds
from revtool.runtime import RuntimeContactModel, read_contact, units_of

SOURCES = modelkinds.CONTACT_SOURCES
KIND = modelkinds.CONTACT
ALGORITHM = ("contact assessor (revtool.reversibility.contact): per action, the remembered contacts' near channels; "
             "contact predicted when some remembered contact has every near channel at least as close (within tol)")


class ContactAssessor(RuntimeContactModel):
    """Online contact prediction from bumper or stall signals (module docstring).

    ``vectors`` (one ``(m_trans, m_rot)`` per action) and ``channels`` (names) are what the
    model file records beside the names; ``for_env`` and ``for_table`` fill them in.
    """

    def __init__(self, action_names: Sequence[str], reverse: Mapping[str, str] | None = None, *, n_channels: int,
                 near: float, tol: float = 0.0, source: str = "auto", scale: float | None = None,
                 vectors: Sequence[Sequence[float]] | None = None, channels: Sequence[str] | None = None) -> None:
        if source not in SOURCES:
            raise ModelError(f"ContactAssessor: source {source!r} is not one of {', '.join(SOURCES)}")
        if not math.isfinite(near) or near < 0 or not math.isfinite(tol) or tol < 0:
            raise ModelError(f"ContactAssessor: near and tol must be finite numbers >= 0, got {near!r}, {tol!r}")
        names = tuple(action_names)
        rev = dict(reverse or {})
        bad = sorted({k for k, v in rev.items() if k not in names or v not in names})
        if bad:
            raise ModelError(f"ContactAssessor: reverse pairs of unknown actions {bad} (actions: {', '.join(names)})")
        if vectors is not None and len(vectors) != len(names):
            raise ModelError(f"ContactAssessor: {len(vectors)} action vectors for {len(names)} actions")
        chans = tuple(channels) if channels is not None else tuple(f"beam{i}" for i in range(int(n_channels)))
        if len(chans) != int(n_channels):
            raise ModelError(f"ContactAssessor: {len(chans)} channel names for {n_channels} channels")
        self.provenance: list[dict[str, str]] = []  # the logs it learned from (fit)
        self.labels: dict[str, Any] = {}  # what the logs' contact labels were (fit)
        self.steps = 0  # labelled steps learned from logs (fit)
        self._setup(names, rev, chans, near=near, tol=tol, source=source, scale=scale, vectors=vectors)

    @classmethod
    def for_env(cls, env: Any, **kwargs: Any) -> ContactAssessor:
        """One for a :mod:`sim_logger.gym` env (its action set, channels, units; ``near`` from its actions)."""
        sc = env.unwrapped.scenario
        longest = max(abs(float(a.vec[0])) for a in sc.actions)
        kwargs.setdefault("near", 2.0 * longest * float(sc.sensors.scale))
        kwargs.setdefault("scale", float(sc.sensors.scale))
        kwargs.setdefault("vectors", [tuple(a.vec) for a in sc.actions])
        shape = env.observation_space.shape or (0,)
        return cls(sc.action_names, dict(sc.reverse), n_channels=int(np.prod(shape)), **kwargs)

    @classmethod
    def for_table(cls, table: Any, **kwargs: Any) -> ContactAssessor:
        """A fresh one for a step table's actions, channels and units (``near``: twice the longest
        translation, in the table's units — as ``revtool evaluate``'s ``contact`` method)."""
        if table.action_set is None:
            raise ModelError("the contact assessor needs the log's discrete action set")
        aset = table.action_set
        longest = max(abs(float(a.vec[0])) for a in aset.actions)
        if kwargs.get("near") is None:
            kwargs["near"] = 2.0 * longest * float(table.scale)
        kwargs.setdefault("scale", float(table.scale))
        return cls(aset.names, dict(aset.reverse), n_channels=table.n_channels, vectors=[a.vec for a in aset.actions],
                   channels=tuple(table.channels), **kwargs)

    @classmethod
    def from_content(cls, content: modelkinds.ContactContent) -> ContactAssessor:
        """The assessor of a validated contact model file (:func:`revtool.runtime.read_contact`)."""
        c = content
        ca = cls(c.names, c.reverse, n_channels=len(c.channels), near=c.near, tol=c.tol, source=c.signal,
                 scale=c.scale, vectors=c.vectors, channels=c.channels)
        ca.contacts = [np.array(x, dtype=np.float64) for x in c.contacts]
        ca.executed = np.array(c.executed, dtype=np.int64)
        ca.felt = np.array(c.felt, dtype=np.int64)
        ca.provenance = [dict(s) for s in (c.manifest.get("provenance") or {}).get("sources", [])]
        ca.labels = dict(c.manifest.get("labels") or {})
        ca.steps = int((c.manifest.get("metrics") or {}).get("steps", 0))
        return ca

    # -- learning from logs ----------------------------------------------------------------
    def fit(self, table: Any, on_progress: Callable[[int, int], None] | None = None) -> ContactAssessor:
        """Learn from a step table's labelled steps (the collision labels of a log: bumper or stalls)."""
        known = np.asarray(table.collision_known, bool)
        rows = np.flatnonzero(known & (np.asarray(table.action_id) >= 0))
        for k, i in enumerate(rows.tolist()):
            self.add(table.state_before[i], int(table.action_id[i]), bool(table.collision[i]))
            if on_progress is not None and (k + 1) % 500 == 0:
                on_progress(k + 1, len(rows))
        self.steps += len(rows)
        self.provenance += [{"path": s.path, "sha256": s.sha256, "format": s.format} for s in getattr(table, "sources", ())]
        meta = getattr(table, "meta", {}) or {}
        if meta.get("collision_labels") is not None:
            self.labels = {"source": str(meta.get("collision_source", "unknown")),
                           "description": str(meta["collision_labels"])}
        return self

    def run_online(self, table: Any) -> np.ndarray:
        """(N,) int8: the prediction at every step of ``table`` before its label is learned
        (assess, then learn the step: ``revtool evaluate``'s ``contact`` method); the assessor
        learns the table on the way."""
        n = len(table)
        pred = np.full(n, -1, np.int8)
        known = np.asarray(table.collision_known, bool)
        for t in range(n):
            a = int(table.action_id[t])
            if a >= 0:
                pred[t] = self.assess(table.state_before[t], a).prediction
                if known[t]:
                    self.add(table.state_before[t], a, bool(table.collision[t]))
        return pred

    # -- reporting ---------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        return {"kind": KIND, "source": self.source, "near": self.near, "tol": self.tol,
                "executed": dict(zip(self._names, self.executed.tolist(), strict=True)),
                "contacts_felt": dict(zip(self._names, self.felt.tolist(), strict=True)),
                "contacts_remembered": {n: len(c) for n, c in zip(self._names, self.contacts, strict=True)},
                "signals": dict(self.sources)}

    # -- files -------------------------------------------------------------------------------
    def manifest(self) -> dict[str, Any]:
        """The model file's manifest (docs/export.md, "A contact model's content")."""
        if self.vectors is None or self.scale is None:
            missing = " and ".join(w for w, v in (("action vectors", self.vectors), ("scale", self.scale)) if v is None)
            raise ModelError(f"ContactAssessor: a model file records the {missing}; build the assessor with "
                             "for_env / for_table, or pass vectors= and scale=")
        return {
            "algorithm": ALGORITHM,
            "model_version": modelkinds.CONTACT_MODEL_VERSION,
            "created_by": "revtool learn --assessor contact",
            "params": {"near": self.near, "tol": self.tol, "source": self.source},
            "actions": {"actions": [{"name": n, "vec": list(v)} for n, v in zip(self._names, self.vectors, strict=True)],
                        "reverse": dict(self.reverse)},
            "reverse_ids": [int(x) for x in self.reverse_ids],
            "channels": list(self.channels),
            "scale": float(self.scale),
            "units": units_of(self.scale),
            "labels": dict(self.labels),
            "metrics": {"steps": int(self.steps), **{k: v for k, v in self.summary().items()
                                                     if k in ("executed", "contacts_felt", "contacts_remembered")}},
            "provenance": {"sources": list(self.provenance)},
        }

    def arrays(self) -> dict[str, np.ndarray]:
        """``contact_value`` (M, D) float64 (0 where not near), ``contact_near`` (M, D) bool,
        ``contact_action`` (M,) int64: the remembered contacts, action by action in the order
        learned; ``executed`` and ``felt`` (n_actions,) int64."""
        rows = np.vstack([np.zeros((0, self.n_channels)), *self.contacts])
        near = np.isfinite(rows)
        return {
            "contact_value": np.where(near, rows, 0.0).astype(np.float64),
            "contact_near": near,
            "contact_action": np.repeat(np.arange(len(self._names), dtype=np.int64), [len(c) for c in self.contacts]),
            "executed": np.asarray(self.executed, dtype=np.int64),
            "felt": np.asarray(self.felt, dtype=np.int64),
        }

    def save(self, path: Path | str, *, force: bool = False) -> Path:
        """Write the model file (kind ``contact``); the same assessor gives the same bytes."""
        return modelfile.save(path, KIND, self.manifest(), self.arrays(), force=force)

    @classmethod
    def load(cls, path: Path | str, *, allow_unsigned: bool = False) -> ContactAssessor:
        """Read a contact model file or its export (only ModelFileError for a file it cannot use)."""
        return cls.from_content(read_contact(path, allow_unsigned=allow_unsigned))

    @classmethod
    def from_manifest(cls, manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str) -> ContactAssessor:
        from revtool.runtime import contact_content

        return cls.from_content(contact_content(manifest, arrays, source))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (inf as None)."""
        return {"kind": KIND, "action_names": list(self._names), "reverse": self.reverse,
                "n_channels": self.n_channels, "near": self.near, "tol": self.tol, "source": self.source,
                "scale": self.scale, "executed": self.executed.tolist(), "felt": self.felt.tolist(),
                "vectors": None if self.vectors is None else [list(v) for v in self.vectors],
                "channels": list(self.channels),
                "contacts": [[[None if math.isinf(v) else float(v) for v in row] for row in c.tolist()]
                             for c in self.contacts]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ContactAssessor:
        if d.get("kind") != KIND:
            raise ModelError(f"not a contact model (kind {d.get('kind')!r})")
        ca = cls(d["action_names"], d["reverse"], n_channels=d["n_channels"], near=d["near"], tol=d["tol"],
                 source=d["source"], scale=d.get("scale"), vectors=d.get("vectors"), channels=d.get("channels"))
        ca.executed = np.asarray(d["executed"], dtype=np.int64)
        ca.felt = np.asarray(d["felt"], dtype=np.int64)
        ca.contacts = [np.array([[math.inf if v is None else v for v in row] for row in c],
                                dtype=np.float64).reshape(-1, ca.n_channels) for c in d["contacts"]]
        return ca


def learn_contact(table: Any, *, near: float | None = None, tol: float = 0.0,
                  on_progress: Callable[[int, int], None] | None = None) -> tuple[ContactAssessor, dict[str, Any]]:
    """The contact assessor of a step table (``revtool learn --assessor contact``) and a summary.

    Labels: the table's collision labels (``collision_known`` steps) — on a robot's log the
    bumper/hazard topic, else the stalls (:mod:`revtool.logs.labels`); on a simulator log,
    which has no other label, its ground-truth flag — the rule of ``revtool evaluate``'s
    ``contact`` method. A log without a labelled step is refused (ModelError). The summary's
    ``online`` is the assessor run online over the same log (predict, then learn each step):
    its predictions, recall of the labelled contacts and false alarms.

    >>> import tempfile, pathlib, sim_logger
    >>> from revtool.logs import read_steps
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "s.mcap"
    >>> _ = sim_logger.run("scitos-box-v1", "random", 300, 1, log)
    >>> ca, summary = learn_contact(read_steps([log]))
    >>> summary["labels"]["source"], summary["metrics"]["steps"], sum(summary["metrics"]["contacts_remembered"].values()) > 0
    ('simulator', 300, True)
    """
    known = np.asarray(table.collision_known, bool) & (np.asarray(table.action_id) >= 0)
    if not known.any():
        from revtool.reversibility.prepare import source_name

        raise ModelError(f"{source_name(table)}: cannot learn a contact model: no step has a contact label "
                         f"({table.meta.get('collision_labels') or 'no bumper/hazard topic and no stall labels'})")
    ca = ContactAssessor.for_table(table, near=near, tol=tol).fit(table, on_progress=on_progress)
    pred = ContactAssessor.for_table(table, near=near, tol=tol).run_online(table)
    labelled = np.flatnonzero(known)
    contact = np.asarray(table.collision, bool)[labelled]
    p = pred[labelled]
    online = {"predictions": int((pred >= 0).sum()), "predicted_contact": int((pred == 1).sum()),
              "labelled_steps": len(labelled), "contacts": int(contact.sum()),
              "recall": float(np.mean(p[contact] == 1)) if contact.any() else None,
              "false_alarms": int(np.sum((p == 1) & ~contact))}
    summary = {"kind": KIND, "near": ca.near, "tol": ca.tol, "channels": list(ca.channels), "scale": ca.scale,
               "units": units_of(float(table.scale)), "labels": dict(ca.labels),
               "metrics": ca.manifest()["metrics"], "online": online, "sources": list(ca.provenance)}
    return ca, summary


def learn_contact_logs(logs: Sequence[Path | str], *, topic_map: Any = None, pairs: Path | str | None = None,
                       near: float | None = None, tol: float = 0.0, on_progress: Callable[[int, int], None] | None = None,
                       workers: int = 1, executor: str = "local", scheduler: str | None = None,
                       ) -> tuple[ContactAssessor, dict[str, Any]]:
    """Read ``logs`` as ``revtool learn`` reads them (a robot bag's automatic actions derived;
    ``workers``/``executor``/``scheduler`` as in :func:`revtool.logs.read_steps`), apply a
    reverse-pair table (``pairs``: the undo actions), :func:`learn_contact`."""
    from dataclasses import replace

    from revtool.core.steptable import ActionSet
    from revtool.pairs.auto_actions import read_with_actions

    table = read_with_actions(list(logs), topic_map, on_progress=on_progress, workers=workers, executor=executor,
                              scheduler=scheduler)
    if table.action_set is None:
        from revtool.reversibility.prepare import source_name

        raise ModelError(f"{source_name(table)}: cannot learn a contact model: the log has no discrete action set")
    if pairs is not None:
        from revtool.reversibility.learn import reverse_ids_from_pairs

        rev_ids = reverse_ids_from_pairs(table, pairs)
        names = table.action_set.names
        table = replace(table, action_set=ActionSet(table.action_set.actions, {
            names[i]: names[j] for i, j in enumerate(rev_ids.tolist()) if j >= 0}))
    ca, summary = learn_contact(table, near=near, tol=tol, on_progress=on_progress)
    if "auto_actions" in table.meta:  # a robot bag: say where the actions and pairs came from
        summary["auto_actions"] = {k: table.meta["auto_actions"].get(k) for k in ("method", "actions", "reverse", "unpaired")}
    return ca, summary


__all__ = ["KIND", "SOURCES", "ContactAssessor", "learn_contact", "learn_contact_logs"]
