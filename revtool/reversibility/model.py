"""ReversibilityModel: the learned set of reversibilities, its assessment and its file.

Model file (docs/design.md, 'Model file'): :mod:`revtool.files.modelfile` kind ``"reversibility"``. Manifest keys
besides the common ones: ``algorithm``, ``model_version`` (1), ``params`` (as given),
``distance`` (name; weights in the ``weights`` array), ``thresholds`` (resolved values and
how they were chosen), ``power``, ``actions`` (action set with reverse pairs),
``reverse_ids``, ``channels``, ``scale``, ``metrics``, ``provenance`` (source logs with
SHA-256). Arrays: ``s_init``, ``s_interim``, ``s_final`` (M, D) float64, ``a_fwd``, ``a_rev``,
``step`` (M,) int64, ``d_rev`` (M,) float64, ``weights`` (D,) float64.

Read back (:meth:`ReversibilityModel.load`) through :func:`revtool.runtime.read_reversibility`,
the numpy-only runtime's own reader: one validated record
(:class:`revtool.files.modelkinds.ReversibilityContent`) builds both, so they give one answer.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from revtool import runtime
from revtool.core import assess_core as core
from revtool.core.assessment import Assessments, ModelFreeAssessment, verdict
from revtool.core.distances import Distance
from revtool.core.errors import ModelError, ModelFileError, RevtoolError
from revtool.core.steptable import ActionSet, SourceFile, StepTable
from revtool.files import modelfile, modelkinds
from revtool.reversibility.engine import run_engine
from revtool.reversibility.memory import AssessmentMemory, Reversibilities
from revtool.reversibility.params import PER_ACTION_PREDICTORS, Resolved, ReversibilityParams
from revtool.reversibility.per_action import assess_per_action, with_per_action
from revtool.reversibility.prepare import Prepared, prepare, resolve_prepared

KIND = "reversibility"
ALGORITHM = "world-model-free reversibility model (Gavsin, Fig. 4.3 / App. B 3.5)"
MODEL_VERSION = modelkinds.REVERSIBILITY_MODEL_VERSION
FAR_FUTURE = np.iinfo(np.int64).max


class ReversibilityModel:
    """A set of reversibilities with the distance and thresholds that assess from them.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> model = ReversibilityModel.fit(table)
    >>> len(model.rev), round(model.eps_rev, 3)
    (144, 4.416)
    >>> a = model.assess(table.state_before[100], "F")
    >>> round(a.irreversibility, 3), a.irreversible, a.undo
    (2.729, False, ('B',))
    """

    def __init__(self, *, params: ReversibilityParams, action_set: ActionSet, reverse_ids: np.ndarray,
                 channels: tuple[str, ...], scale: float, rev: Reversibilities, resolved: Resolved,
                 sources: tuple[SourceFile, ...] = (), n_steps: int = 0, d_rev: np.ndarray | None = None) -> None:
        self.params = params
        self.action_set = action_set
        self.reverse_ids = np.asarray(reverse_ids, dtype=np.int64)
        self.channels = tuple(channels)
        self.scale = float(scale)
        self.rev = rev
        self.resolved = resolved
        self.sources = tuple(sources)
        for src in self.sources:  # the model keeps their SHA-256: taken now, while the logs are where they were read
            _ = src.sha256
        self.n_steps = int(n_steps)
        # d_rev given: a loaded file's, already checked to be this (revtool.files.modelkinds.reversibility_content)
        self.d_rev = d_rev if d_rev is not None else rev.reversal_distances(resolved.dist)

    # -- learning --------------------------------------------------------------------------
    @classmethod
    def fit(cls, table: StepTable, params: ReversibilityParams | None = None, *,
            reverse_ids: np.ndarray | None = None) -> ReversibilityModel:
        """Collect every reversibility of ``table`` and resolve the thresholds."""
        params = params or ReversibilityParams()
        prep = prepare(table, params, reverse_ids)
        resolved = resolve_prepared(prep, params)
        if params.predictor in PER_ACTION_PREDICTORS:
            resolved = with_per_action(prep.rev, resolved, prep.action_set.names, PER_ACTION_PREDICTORS[params.predictor])
        model = cls(params=params, action_set=prep.action_set, reverse_ids=prep.reverse_ids, channels=table.channels,
                    scale=prep.scale, rev=prep.rev, resolved=resolved, sources=table.sources, n_steps=len(table))
        model.prepared = prep
        return model

    prepared: Prepared | None = None
    """The prepared log of :meth:`fit` (None for a loaded model): ``online_assess(...,
    prepared=model.prepared, resolved=model.resolved)`` runs the online pass on the same
    reversibilities without extracting them again (``revtool learn`` does)."""

    # -- properties ------------------------------------------------------------------------
    @property
    def dist(self) -> Distance:
        return self.resolved.dist

    @property
    def eps_orig(self) -> float:
        return self.resolved.eps_orig

    @property
    def eps_rev(self) -> float:
        return self.resolved.eps_rev

    @property
    def n_channels(self) -> int:
        return len(self.channels)

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(self.action_set.names)

    def __len__(self) -> int:
        return len(self.rev)

    def memory(self) -> AssessmentMemory:
        """All reversibilities, available from time 0 (the model as pre-loaded experience)."""
        return AssessmentMemory(self.rev.s_init, self.rev.a_fwd, self.d_rev, np.zeros(len(self.rev), dtype=np.int64))

    def _action_id(self, action: str | int) -> int:
        return core.action_id(self.action_set.names, action)

    @property
    def per_action(self) -> bool:
        """The thresholds are per action (a predictor of :data:`.params.PER_ACTION_PREDICTORS`)."""
        return self.resolved.eps_rev_per_action is not None

    # -- assessment (revtool.core.assessment's contract) -----------------------------------------
    def _undo(self, a: int) -> tuple[str, ...]:
        r = int(self.reverse_ids[a]) if a >= 0 else -1
        return (self.action_set.names[r],) if r >= 0 else ()

    def assess(self, state: np.ndarray, action: str | int) -> ModelFreeAssessment:
        """Assess ``action`` in ``state`` from every reversibility of the model (exact).

        ``irreversibility`` = v_rev (NaN: nothing selected, no prediction), verdict
        ``v_rev > ε_rev``, ``undo`` = the reverse action, ``details``: ``n_selected``,
        ``reward`` = ε_rev − v_rev.
        """
        s = core.check_state(state, self.n_channels)
        a = self._action_id(action)
        eps_rev = self.resolved.eps_rev_of(a)
        v, n = core.select_vrev(self.rev.s_init, self.rev.a_fwd, self.d_rev, self.dist, s, a, self.resolved.eps_orig_of(a),
                                self.resolved.power)
        pred = int(core.decide(np.array([v]), eps_rev)[0])
        return ModelFreeAssessment(float(v), verdict(pred), self._undo(a), eps_rev,
                                   {"n_selected": int(n), "reward": eps_rev - float(v)})

    def assess_many(self, states: np.ndarray, actions: Sequence[str | int] | np.ndarray, *, exact: bool | None = None,
                    on_progress: Callable[[int, int], None] | None = None) -> Assessments:
        """Many (state, action) queries at once (action names or ids; id -1 = no action, no
        prediction). Without ``exact`` (the params' default) ``v_rev`` is certified within
        the fast pass's bound and every verdict is exact; ``details``: ``n_selected``,
        ``reward`` arrays."""
        s = core.check_states(states, self.n_channels)
        a = core.action_ids(self.action_set.names, actions, allow_none=True)
        if len(a) != len(s):
            raise ModelError(f"{len(s)} states but {len(a)} actions")
        times = np.full(len(a), FAR_FUTURE, dtype=np.int64)
        ex = self.params.exact if exact is None else exact
        undo_of = [self._undo(i) for i in range(len(self.action_set.actions))] + [()]  # index -1: no action
        if self.per_action:
            v, pred, nsel, _ = assess_per_action(self.memory(), s, a, times, self.resolved, self.params, exact=ex,
                                                 on_progress=on_progress)
            eps = np.array([self.resolved.eps_rev_of(i) for i in a.tolist()], dtype=np.float64)
            return Assessments(v, pred, tuple(undo_of[i] for i in a.tolist()), self.eps_rev,
                               {"n_selected": np.asarray(nsel, np.int64), "reward": eps - np.asarray(v, np.float64),
                                "eps_rev": eps})
        v, pred, nsel, _, _ = run_engine(self.memory(), s, a, times, self.resolved, self.params, exact=ex,
                                      on_progress=on_progress)
        return Assessments(v, pred, tuple(undo_of[i] for i in a.tolist()), self.eps_rev,
                           {"n_selected": np.asarray(nsel, np.int64), "reward": self.eps_rev - np.asarray(v, np.float64)})

    # -- reporting -------------------------------------------------------------------------
    def metrics(self) -> dict[str, Any]:
        names = self.action_set.names
        counts = self.rev.counts(len(names))
        eps = self.resolved.eps_rev_per_action
        cut = eps[self.rev.a_fwd] if eps is not None else self.eps_rev
        failed = np.bincount(self.rev.a_fwd[self.d_rev > cut], minlength=len(names))[: len(names)]
        return {
            "steps": self.n_steps,
            "reversibilities": len(self.rev),
            "reversibilities_per_action": {n: int(c) for n, c in zip(names, counts, strict=True)},
            "failed_per_action": {n: int(c) for n, c in zip(names, failed, strict=True)},
            "d_rev": ({"min": float(self.d_rev.min()), "median": float(np.median(self.d_rev)),
                       "max": float(self.d_rev.max())} if len(self.d_rev) else None),
        }

    def summary(self) -> dict[str, Any]:
        return {
            "kind": KIND,
            "predictor": self.params.predictor,
            "distance": self.dist.name,
            "eps_orig": self.eps_orig,
            "eps_rev": self.eps_rev,
            "thresholds": self.resolved.thresholds,
            "channels": list(self.channels),
            "scale": self.scale,
            "actions": self.action_set.to_dict(),
            "metrics": self.metrics(),
        }

    # -- files -----------------------------------------------------------------------------
    def manifest(self) -> dict[str, Any]:
        return {
            "algorithm": ALGORITHM,
            "model_version": MODEL_VERSION,
            "created_by": "revtool learn",
            "params": self.params.to_dict(),
            "predictor": self.params.predictor,
            "distance": self.dist.name,
            "thresholds": self.resolved.thresholds,
            "power": self.resolved.power,
            "actions": self.action_set.to_dict(),
            "reverse_ids": [int(x) for x in self.reverse_ids],
            "channels": list(self.channels),
            "scale": self.scale,
            "metrics": self.metrics(),
            "provenance": {"sources": [{"path": s.path, "sha256": s.sha256, "format": s.format} for s in self.sources]},
        }

    def arrays(self) -> dict[str, np.ndarray]:
        w = self.dist.weights if self.dist.weights is not None else np.ones(self.n_channels)
        return {
            "s_init": self.rev.s_init, "s_interim": self.rev.s_interim, "s_final": self.rev.s_final,
            "a_fwd": self.rev.a_fwd, "a_rev": self.rev.a_rev, "step": self.rev.step,
            "d_rev": self.d_rev, "weights": np.asarray(w, dtype=np.float64),
        }

    def save(self, path: Path | str, *, force: bool = False) -> Path:
        return modelfile.save(path, KIND, self._jsonable(self.manifest()), self.arrays(), force=force)

    @staticmethod
    def _jsonable(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {str(k): ReversibilityModel._jsonable(v) for k, v in obj.items()}
        if isinstance(obj, list | tuple):
            return [ReversibilityModel._jsonable(v) for v in obj]
        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, float) and not np.isfinite(obj):
            return None
        return obj

    @classmethod
    def load(cls, path: Path | str, *, allow_unsigned: bool = False) -> ReversibilityModel:
        """Read a model file or its export: verified and validated by the runtime's one reader,
        :func:`revtool.runtime.read_reversibility` (only ModelFileError for a file it cannot use).

        ``allow_unsigned``: also read a format without a checksum (model format 1.0.0, export
        version 1), with an :class:`~revtool.core.errors.UnsignedModelWarning`.
        """
        return cls.from_content(runtime.read_reversibility(path, allow_unsigned=allow_unsigned))

    @classmethod
    def from_manifest(cls, manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str) -> ReversibilityModel:
        """The model held by a verified file's ``(manifest, arrays)``; ModelFileError naming the field otherwise."""
        return cls.from_content(runtime.reversibility_content(manifest, arrays, source))

    @classmethod
    def from_content(cls, c: modelkinds.ReversibilityContent) -> ReversibilityModel:
        """The model of a validated content record (:func:`revtool.files.modelkinds.reversibility_content`)."""
        manifest = c.manifest
        try:
            params = ReversibilityParams.from_dict(dict(c.params))
            aset = ActionSet.from_dict(manifest["actions"])
            resolved = Resolved(c.dist, c.eps_orig, c.eps_rev, c.power, dict(manifest["thresholds"]),
                                c.eps_orig_per_action, c.eps_rev_per_action)
            rev = Reversibilities(c.s_init, c.s_interim, c.s_final, c.a_fwd, c.a_rev, c.step,
                                  np.zeros(len(c.a_fwd), dtype=np.int64))
            sources = tuple(SourceFile(str(s["path"]), str(s["sha256"]), str(s["format"]))
                            for s in (manifest.get("provenance") or {}).get("sources", []))
            model = cls(params=params, action_set=aset, reverse_ids=c.reverse_ids, channels=c.channels, scale=c.scale,
                        rev=rev, resolved=resolved, sources=sources,
                        n_steps=int((manifest.get("metrics") or {}).get("steps", 0)), d_rev=c.d_rev)
        except (KeyError, TypeError, ValueError, AttributeError, RevtoolError) as err:
            raise ModelFileError(f"{c.source}: malformed reversibility model ({type(err).__name__}: {err})") from err
        return model


__all__ = ["ALGORITHM", "KIND", "ReversibilityModel"]
