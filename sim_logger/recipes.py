"""Dataset recipes: named collect jobs (scenario + pattern + steps + seeds) in TOML.

The recipes of the thesis experiments live in the checkout's ``datasets/recipes/`` (data,
not code); ``revtool collect --recipe NAME`` runs one. Format::

    name = "fig4.4-khepera-pairs"        # optional; defaults to the file name
    description = "..."
    thesis = "Fig. 4.4"
    scenario = "khepera-triangle-v1"     # id or path to a scenario .toml
    pattern = "pairs"
    steps = 5200
    seed = 1                             # run r of `runs` uses seed + r
    runs = 1
    [noise]                              # optional overrides of the scenario's [noise]
    range_std = 0.01

    [[parts]]                            # optional: several jobs in one recipe; each part
    name = "train"                       # takes the top-level keys as defaults, and its
    steps = 5200                         # files are named <part>-<scenario>-<pattern>-s<seed>.mcap

A recipe without ``[[parts]]`` is one part with an empty name (files
``<scenario>-<pattern>-s<seed>.mcap``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim_logger.errors import RecipeError
from sim_logger.patterns import PATTERNS

_PART_KEYS = {"name", "description", "scenario", "pattern", "steps", "seed", "runs", "noise", "model"}
_TOP_KEYS = _PART_KEYS | {"thesis", "parts"}


@dataclass(frozen=True)
class RecipePart:
    name: str
    scenario: str
    pattern: str
    steps: int
    seed: int
    runs: int = 1
    noise: dict[str, float] = field(default_factory=dict)
    model: str | None = None
    description: str = ""

    def filename(self, seed: int) -> str:
        base = f"{self.scenario_id}-{self.pattern}-s{seed}.mcap"
        return f"{self.name}-{base}" if self.name else base

    @property
    def scenario_id(self) -> str:
        return Path(self.scenario).stem if self.scenario.endswith(".toml") else self.scenario


@dataclass(frozen=True)
class Recipe:
    name: str
    description: str
    thesis: str
    parts: tuple[RecipePart, ...]
    path: str


def _int(d: dict[str, Any], key: str, where: str, *, minimum: int) -> int:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise RecipeError(f"{where}.{key}: must be an integer >= {minimum}, got {v!r}")
    return v


def _part(d: dict[str, Any], defaults: dict[str, Any], where: str, base_dir: Path) -> RecipePart:
    merged = {**defaults, **d}
    for k in d:
        if k not in _PART_KEYS:
            raise RecipeError(f"{where}.{k}: unknown key (known: {', '.join(sorted(_PART_KEYS))})")
    for k in ("scenario", "pattern"):
        if not isinstance(merged.get(k), str) or not merged[k]:
            raise RecipeError(f"{where}.{k}: missing or not a string")
    if merged["pattern"] not in PATTERNS:
        raise RecipeError(f"{where}.pattern: unknown pattern {merged['pattern']!r} (valid: {', '.join(PATTERNS)})")
    noise = merged.get("noise", {})
    if not isinstance(noise, dict) or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in noise.values()):
        raise RecipeError(f"{where}.noise: must be a table of numbers")
    scenario = merged["scenario"]
    if scenario.endswith(".toml") and not Path(scenario).is_absolute():
        scenario = str(base_dir / scenario)
    model = merged.get("model")
    if model is not None and not isinstance(model, str):
        raise RecipeError(f"{where}.model: must be a path string")
    name = d.get("name", "")
    if not isinstance(name, str):
        raise RecipeError(f"{where}.name: must be a string")
    return RecipePart(
        name=name,
        scenario=scenario,
        pattern=merged["pattern"],
        steps=_int(merged, "steps", where, minimum=1),
        seed=_int(merged, "seed", where, minimum=0) if "seed" in merged else 0,
        runs=_int(merged, "runs", where, minimum=1) if "runs" in merged else 1,
        noise={k: float(v) for k, v in noise.items()},
        model=model,
        description=str(merged.get("description", "")),
    )


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecipeError(f"{p}: no such recipe file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise RecipeError(f"{p}: cannot read recipe ({err})") from err
    except tomllib.TOMLDecodeError as err:
        raise RecipeError(f"{p}: not valid TOML ({err})") from err
    for k in data:
        if k not in _TOP_KEYS:
            raise RecipeError(f"{p}: {k}: unknown key (known: {', '.join(sorted(_TOP_KEYS))})")
    defaults = {k: v for k, v in data.items() if k in _PART_KEYS and k not in ("name", "description")}
    parts_raw = data.get("parts")
    parts: tuple[RecipePart, ...]
    if parts_raw is None:
        parts = (_part({}, defaults, f"{p}: recipe", p.parent),)
    else:
        if not isinstance(parts_raw, list) or not parts_raw or not all(isinstance(x, dict) for x in parts_raw):
            raise RecipeError(f"{p}: parts: must be a non-empty array of tables [[parts]]")
        parts = tuple(_part(x, defaults, f"{p}: parts[{i}]", p.parent) for i, x in enumerate(parts_raw))
        names = [x.name for x in parts]
        if any(not n for n in names) or len(set(names)) != len(names):
            raise RecipeError(f"{p}: parts: every part needs a distinct name, got {names}")
    name = data.get("name", p.stem)
    return Recipe(name=str(name), description=str(data.get("description", "")), thesis=str(data.get("thesis", "")),
                  parts=parts, path=str(p))


__all__ = ["Recipe", "RecipePart", "load_recipe"]
