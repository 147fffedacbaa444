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

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from revtool.errors import PairsError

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


def parse(data: Any, source: str = "pairs file") -> ReversePairs:
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise PairsError(f"{source}: not a revtool reverse-pairs file (expected format {FORMAT!r})")
    if int(data.get("version", 0)) > VERSION:
        raise PairsError(f"{source}: reverse-pairs version {data.get('version')} is newer than this revtool reads ({VERSION})")
    kind = data.get("kind")
    if kind == "discrete":
        rev = data.get("reverse")
        if not isinstance(rev, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in rev.items()):
            raise PairsError(f"{source}: field 'reverse' must map action names to action names")
        return ReversePairs("discrete", reverse=dict(rev))
    if kind == "continuous":
        rules = {}
        try:
            for key, r in dict(data["rule"]).items():
                if key not in ("translation", "rotation"):
                    raise PairsError(f"{source}: field 'rule' has unknown key {key!r} (translation, rotation)")
                tol = float(dict(data.get("tolerance", {})).get(key, 0.05))
                rules[key] = LinearRule(float(r["slope"]), float(r["intercept"]), tol)
        except (KeyError, TypeError, ValueError) as err:
            raise PairsError(f"{source}: malformed field 'rule' ({err})") from err
        return ReversePairs("continuous", rules=rules)
    raise PairsError(f"{source}: field 'kind' must be 'discrete' or 'continuous', got {kind!r}")


def read(path: Path | str) -> ReversePairs:
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PairsError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise PairsError(f"{path}: not a readable JSON reverse-pairs file ({err})") from err
    return parse(data, str(path))


__all__ = ["FORMAT", "LinearRule", "ReversePairs", "parse", "read"]
