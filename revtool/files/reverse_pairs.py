"""The reverse-pair table: which action undoes which (written by identify-pairs, read by learn).

File format ``revtool-reverse-pairs`` version 1 (JSON):

    {"format": "revtool-reverse-pairs", "version": 1, "kind": "discrete",
     "reverse": {"F": "B", "B": "F", "L": "R", "R": "L"}}

or, for continuous actions, the fitted rule ``q = slope * p + intercept`` per component:

    {"format": "revtool-reverse-pairs", "version": 1, "kind": "continuous",
     "rule": {"translation": {"slope": -1.0, "intercept": 0.0},
              "rotation": {"slope": -1.0, "intercept": 0.0}},
     "tolerance": {"translation": 0.05, "rotation": 0.05}}

A continuous rule says step q reverses step p when both are of the same kind (translation
or rotation) and ``|q - (slope*p + intercept)| <= tolerance`` for that component.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.digests import parse_json, versioned
from revtool.core.errors import PairsError

FORMAT = "revtool-reverse-pairs"
VERSION = 1


@dataclass(frozen=True)
class LinearRule:
    slope: float
    intercept: float
    tolerance: float


@dataclass(frozen=True)
class ReversePairs:
    """Either a discrete mapping ``reverse`` or continuous ``rules`` (keys translation/rotation)."""

    kind: str
    reverse: Mapping[str, str] = field(default_factory=dict)
    rules: Mapping[str, LinearRule] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "discrete":
            return {"format": FORMAT, "version": VERSION, "kind": "discrete", "reverse": dict(self.reverse)}
        return {
            "format": FORMAT,
            "version": VERSION,
            "kind": "continuous",
            "rule": {k: {"slope": r.slope, "intercept": r.intercept} for k, r in self.rules.items()},
            "tolerance": {k: r.tolerance for k, r in self.rules.items()},
        }

    def check_actions(self, names: tuple[str, ...] | list[str], source: str = "pairs file") -> None:
        """Raise if a discrete table names an action outside ``names``."""
        unknown = sorted({a for kv in self.reverse.items() for a in kv} - set(names))
        if unknown:
            raise PairsError(f"{source}: unknown action(s) {', '.join(unknown)} (actions: {', '.join(names)})")

    def is_reverse(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Vectorized continuous test: does step q (N×2) reverse step p (N×2)?"""
        p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
        q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        out = np.zeros(len(p), dtype=bool)
        for col, key in ((0, "translation"), (1, "rotation")):
            rule = self.rules.get(key)
            if rule is None:
                continue
            other = 1 - col
            same_kind = (np.abs(p[:, other]) < 1e-9) & (np.abs(q[:, other]) < 1e-9) & (np.abs(p[:, col]) > 0)
            out |= same_kind & (np.abs(q[:, col] - (rule.slope * p[:, col] + rule.intercept)) <= rule.tolerance)
        return out


_KEYS = {"discrete": {"format", "version", "kind", "reverse"},
         "continuous": {"format", "version", "kind", "rule", "tolerance"}}
MAX_BYTES = 1 << 20


def _finite(value: Any, where: str, source: str, *, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or (
            minimum is not None and value < minimum):
        want = f"a finite number >= {minimum:g}" if minimum is not None else "a finite number"
        raise PairsError(f"{source}: field '{where}' must be {want}, got {value!r}")
    return float(value)


def parse(data: Any, source: str = "pairs file") -> ReversePairs:
    """A checked reverse-pair table: unknown keys, wrong types and non-finite numbers are errors."""
    versioned(data, source, name=FORMAT, newest=VERSION, what="revtool reverse-pairs file", error=PairsError)
    kind = data.get("kind")
    if kind not in _KEYS:
        raise PairsError(f"{source}: field 'kind' must be 'discrete' or 'continuous', got {kind!r}")
    unknown = sorted(set(data) - _KEYS[kind])
    if unknown:
        raise PairsError(f"{source}: unknown field(s) {', '.join(map(repr, unknown))} in a {kind} table "
                         f"(known: {', '.join(sorted(_KEYS[kind]))})")
    if kind == "discrete":
        rev = data.get("reverse")
        if not isinstance(rev, dict) or not all(isinstance(k, str) and k and isinstance(v, str) and v for k, v in rev.items()):
            raise PairsError(f"{source}: field 'reverse' must map action names to action names")
        return ReversePairs("discrete", reverse=dict(rev))
    rule, tol = data.get("rule"), data.get("tolerance", {})
    if not isinstance(rule, dict) or not rule or not isinstance(tol, dict):
        raise PairsError(f"{source}: fields 'rule' (non-empty) and 'tolerance' must be objects")
    for key in (*rule, *tol):
        if key not in ("translation", "rotation") or (key in tol and key not in rule):
            raise PairsError(f"{source}: field 'rule'/'tolerance' has unknown key {key!r} (translation, rotation; "
                             "a tolerance needs its rule)")
    rules = {}
    for key, r in rule.items():
        if not isinstance(r, dict) or set(r) != {"slope", "intercept"}:
            raise PairsError(f"{source}: field 'rule.{key}' must be {{\"slope\": x, \"intercept\": y}}, got {r!r}")
        rules[key] = LinearRule(_finite(r["slope"], f"rule.{key}.slope", source),
                                _finite(r["intercept"], f"rule.{key}.intercept", source),
                                _finite(tol.get(key, 0.05), f"tolerance.{key}", source, minimum=0.0))
    return ReversePairs("continuous", rules=rules)


def read(path: Path | str) -> ReversePairs:
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise PairsError(f"{path}: {size} bytes, too large for a reverse-pairs file (at most {MAX_BYTES})")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise PairsError(f"{path}: no such file") from None
    except OSError as err:
        raise PairsError(f"{path}: not a readable JSON reverse-pairs file ({err.strerror or err})") from err
    return parse(parse_json(raw, str(path), "not a readable JSON reverse-pairs file", PairsError), str(path))


__all__ = ["FORMAT", "LinearRule", "ReversePairs", "parse", "read"]
