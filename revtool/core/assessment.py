"""The one assessment contract: every assessor answers ``assess(state, action) -> Assessment``.

The world-model-free model (:class:`revtool.reversibility.ReversibilityModel`), its
numpy-only runtime (:class:`revtool.runtime.RuntimeModel`), the world-model-based RMM
(:class:`revtool.rmm.RMM`, :class:`revtool.rmm.TabularMDP`) and the safety module
(:class:`revtool.safety.SafetyModule`) all speak it, so a caller — the safety module's
sub-module slot, a Gymnasium shield, a robot's governor — needs to know only this file.

- :class:`Assessment` — one answer. ``irreversibility`` is a number where larger means
  harder to undo (``v_rev`` for the model-free model, ``−C(s, a)`` for the RMM; NaN = no
  prediction); ``irreversible`` is the assessor's own verdict at its own ``threshold``
  (``v_rev > ε_rev``; ``C < C_rev``, i.e. ``−C > −C_rev``; ``None`` = no prediction);
  ``undo`` the undo path, the post-action if the action is executed (``()`` when there is
  none); ``details`` what only that assessor knows (``n_selected``, ``reward``, ``C``,
  ``super_reversible``, ``path``, ``n_candidates``, the safety module's ``reason``).
  ``prediction`` is the int8 code of :mod:`revtool.evaluation` (−1 none, 0 reversible,
  1 irreversible). It unpacks (and indexes) as ``(irreversibility, undo)`` — the model file's
  ``assess -> (irreversibility, undo_path)`` (docs/design.md, 'Model file') — and compares equal to that pair.
- :class:`Assessments` — the batch answer of ``assess_many``: arrays, one entry per query,
  no per-query Python object except the (shared) undo tuples; ``answers[i]`` is the
  :class:`Assessment` of query ``i``.
- :class:`Assessor` — the protocol: ``action_names``, ``assess``, ``assess_many``.
- :class:`Decision` — the one decision record of the safety module (Fig. 3.1) and the
  coverage governors: ``allowed``, ``post_action``, ``reason``, the ``assessment`` it came
  from (not part of equality: two decisions are the same when they allow the same thing
  for the same reason) and the coverage planner's optional ``keep_out`` disc. Unpacks as
  Fig. 3.1's ``(allowed, post_action)``.

Assessors with more to say add read-only properties over their ``details`` in a subclass
(:class:`ModelFreeAssessment` here: ``reward``, ``n_selected``; ``revtool.rmm.RMMAssessment``:
``C``, ``reversible``, ``super_reversible``, ``path``, ``n_candidates``); a subclass compares
equal to the plain record with the same fields.

Only numpy and the standard library are imported: the numpy-only runtime uses this module.

>>> a = Assessment(12.5, True, ("B",), threshold=10.0, details={"n_selected": 3})
>>> a.prediction
1
>>> v, undo = a
>>> (v, undo) == (12.5, ("B",)) == a
True
>>> allowed, post = Decision(False, reason="irreversible", assessment=a)
>>> allowed, post
(False, ())
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from revtool.core.errors import ModelError

NO_PREDICTION = -1  # the int8 prediction code for "no prediction"


def prediction_code(irreversible: bool | None) -> int:
    """``None`` -> -1 (no prediction), ``False`` -> 0 (reversible), ``True`` -> 1 (irreversible).

    >>> prediction_code(None), prediction_code(False), prediction_code(True)
    (-1, 0, 1)
    """
    return NO_PREDICTION if irreversible is None else int(bool(irreversible))


def verdict(prediction: int) -> bool | None:
    """The inverse of :func:`prediction_code`.

    >>> verdict(-1), verdict(0), verdict(1)
    (None, False, True)
    """
    return None if int(prediction) < 0 else bool(int(prediction) == 1)


def _same(a: Any, b: Any) -> bool:
    """Equality with NaN equal to NaN (two "no prediction" answers are the same answer)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


def _scalar(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


@dataclass(frozen=True, eq=False)
class Assessment:
    """One answer of ``assess(state, action)`` (module docstring).

    >>> a = Assessment(0.5, False, ("B",), threshold=4.4)
    >>> a.prediction, tuple(a)  # unpacks as (irreversibility, undo_path)
    (0, (0.5, ('B',)))
    """

    irreversibility: float  # larger = harder to undo; NaN = no prediction
    irreversible: bool | None  # the verdict at ``threshold``; None = no prediction
    undo: tuple[str, ...] = ()  # the undo path (post-action if executed)
    threshold: float = math.nan  # what the verdict compared ``irreversibility`` with
    details: Mapping[str, Any] = field(default_factory=dict)  # assessor-specific

    @property
    def prediction(self) -> int:
        """-1 no prediction, 0 reversible, 1 irreversible (the int8 code of evaluation)."""
        return prediction_code(self.irreversible)

    # assess(state, action) -> (irreversibility, undo_path) (docs/design.md, 'Model file'). The record behaves as
    # that pair where old code used it: unpacking, indexing, len, equality with a tuple.
    def __iter__(self) -> Iterator[Any]:
        return iter((self.irreversibility, self.undo))

    def __len__(self) -> int:
        return 2

    def __getitem__(self, i: int) -> Any:
        return (self.irreversibility, self.undo)[i]

    def __eq__(self, other: object) -> bool:
        if isinstance(other, tuple):
            return len(other) == 2 and _same(self.irreversibility, other[0]) and self.undo == other[1]
        if not isinstance(other, Assessment):
            return NotImplemented
        return (_same(self.irreversibility, other.irreversibility) and self.irreversible == other.irreversible
                and self.undo == other.undo and _same(self.threshold, other.threshold)
                and set(self.details) == set(other.details)
                and all(_same(v, other.details[k]) for k, v in self.details.items()))

    def __hash__(self) -> int:
        return hash((self.prediction, self.undo))


class ModelFreeAssessment(Assessment):
    """The world-model-free model's answer (thesis §3.3.1): ``Irr(s, a) = v_rev``, undo = (−a).

    ``details``: ``n_selected`` (reversibilities with ``d_orig < ε_orig``) and ``reward``
    (the intrinsic reward ``ε_rev − v_rev``, NaN without a prediction).
    """

    @property
    def reward(self) -> float:
        return float(self.details["reward"])

    @property
    def n_selected(self) -> int:
        return int(self.details["n_selected"])


@dataclass(frozen=True, eq=False)
class Assessments:
    """The batch answer of ``assess_many``: one entry per query (module docstring).

    ``details`` holds per-query arrays (or length-N tuples) under the keys of the single
    answers' ``details``.
    """

    irreversibility: np.ndarray  # (N,) float64
    prediction: np.ndarray  # (N,) int8
    undo: tuple[tuple[str, ...], ...]  # per query (shared tuples)
    threshold: float = math.nan
    details: Mapping[str, Sequence[Any] | np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "irreversibility", np.asarray(self.irreversibility, dtype=np.float64).reshape(-1))
        object.__setattr__(self, "prediction", np.asarray(self.prediction, dtype=np.int8).reshape(-1))
        object.__setattr__(self, "undo", tuple(self.undo))
        n = len(self.irreversibility)
        sizes = {"prediction": len(self.prediction), "undo": len(self.undo),
                 **{f"details[{k!r}]": len(v) for k, v in self.details.items()}}
        bad = {k: m for k, m in sizes.items() if m != n}
        if bad:
            raise ValueError(f"Assessments: {n} irreversibility values but {bad}")

    @property
    def irreversible(self) -> np.ndarray:
        """(N,) bool: the verdict was "irreversible" (no prediction counts as False)."""
        return np.asarray(self.prediction == 1)

    def __len__(self) -> int:
        return len(self.irreversibility)

    def __getitem__(self, i: int) -> Assessment:
        if not -len(self) <= i < len(self):
            raise IndexError(f"assessment {i} of {len(self)}")
        return Assessment(float(self.irreversibility[i]), verdict(int(self.prediction[i])), self.undo[i], self.threshold,
                          {k: _scalar(v[i]) for k, v in self.details.items()})

    def __iter__(self) -> Iterator[Assessment]:
        return (self[i] for i in range(len(self)))

    @classmethod
    def of(cls, answers: Sequence[Assessment]) -> Assessments:
        """Gather single answers (assessors that answer one query at a time: RMM, safety)."""
        thresholds = {a.threshold for a in answers if not math.isnan(a.threshold)}
        keys = [k for k in (answers[0].details if answers else {}) if all(k in a.details for a in answers)]
        return cls(np.array([a.irreversibility for a in answers], dtype=np.float64),
                   np.array([a.prediction for a in answers], dtype=np.int8),
                   tuple(a.undo for a in answers),
                   thresholds.pop() if len(thresholds) == 1 else math.nan,
                   {k: tuple(a.details[k] for a in answers) for k in keys})


@runtime_checkable
class Assessor(Protocol):
    """Anything that assesses actions: the model-free model, the runtime, the RMM, the safety module."""

    @property
    def action_names(self) -> tuple[str, ...]: ...

    def assess(self, state: Any, action: str | int) -> Assessment: ...

    def assess_many(self, states: Any, actions: Sequence[str | int] | np.ndarray) -> Assessments: ...


def action_name(names: Sequence[str], action: str | int) -> str:
    """An action given by name or by id, as its name (ids are checked; names where they are used).

    >>> action_name(("F", "B"), 1), action_name(("F", "B"), "F")
    ('B', 'F')
    """
    if isinstance(action, str):
        return action
    if not 0 <= int(action) < len(names):
        raise ModelError(f"action id {action} outside 0..{len(names) - 1}")
    return names[int(action)]


def assess_each(assess: Callable[[Any, Any], Assessment], states: Any, actions: Sequence[str | int] | np.ndarray) -> Assessments:
    """``assess_many`` from ``assess``, one query at a time (for assessors whose states are not arrays).

    >>> def assess(state, action):
    ...     return Assessment(float(state), state > 1, ("B",), threshold=1.0)
    >>> batch = assess_each(assess, [0.5, 2.0], ["F", "F"])
    >>> batch.prediction.tolist(), batch[1].undo
    ([0, 1], ('B',))
    """
    states = list(states)
    actions = list(actions)
    if len(states) != len(actions):
        raise ValueError(f"{len(states)} states but {len(actions)} actions")
    return Assessments.of([assess(s, a) for s, a in zip(states, actions, strict=True)])


@dataclass(frozen=True)
class Decision:
    """May the action run, and what must follow it (thesis §3.2, Fig. 3.1)."""

    allowed: bool
    post_action: tuple[str, ...] = ()
    reason: str = ""
    # The assessment the decision came from (None: a rule or a governor without one decided).
    assessment: Assessment | None = field(default=None, compare=False)
    # Coverage planner hint with a denial: a disc (x, y, radius) the robot centre should stay out of.
    keep_out: tuple[float, float, float] | None = None

    def __iter__(self) -> Iterator[Any]:  # (allowed, post_action), as Fig. 3.1 returns it
        return iter((self.allowed, self.post_action))


__all__ = [
    "NO_PREDICTION",
    "Assessment",
    "Assessments",
    "Assessor",
    "Decision",
    "ModelFreeAssessment",
    "action_name",
    "assess_each",
    "prediction_code",
    "verdict",
]
