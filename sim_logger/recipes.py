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

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from pydantic import Field

from revtool.core.schema import NonNegativeInt, PositiveInt, Table, check, loads
from sim_logger.errors import RecipeError
from sim_logger.patterns import PATTERNS
from sim_logger.scenario import NoiseTable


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


class PartTable(Table):
    """One job; a key left out takes the recipe's top-level value."""

    name: str = ""
    description: str | None = None
    scenario: Annotated[str, Field(min_length=1)] | None = None
    pattern: str | None = None
    steps: PositiveInt | None = None
    seed: NonNegativeInt | None = None
    runs: PositiveInt | None = None
    noise: NoiseTable | None = None
    model: str | None = None


class RecipeFile(PartTable):
    """The whole file: the part keys as defaults, plus the recipe's own."""

    name: str | None = None  # type: ignore[assignment]  # the recipe's name (default: the file name)
    thesis: str = ""
    parts: Annotated[list[PartTable], Field(min_length=1)] | None = None


_PART_KEYS = tuple(PartTable.model_fields)


def _part(part: PartTable, top: RecipeFile, where: str, base_dir: Path) -> RecipePart:
    merged = {k: getattr(part, k) if getattr(part, k) is not None else getattr(top, k)
              for k in _PART_KEYS if k not in ("name", "description")}
    for k in ("scenario", "pattern", "steps"):
        if merged[k] is None:
            raise RecipeError(f"{where}.{k}: missing")
    if merged["pattern"] not in PATTERNS:
        raise RecipeError(f"{where}.pattern: unknown pattern {merged['pattern']!r} (valid: {', '.join(PATTERNS)})")
    scenario = merged["scenario"]
    if scenario.endswith(".toml") and not Path(scenario).is_absolute():
        scenario = str(base_dir / scenario)
    noise = merged["noise"]
    return RecipePart(
        name=part.name,
        scenario=scenario,
        pattern=merged["pattern"],
        steps=merged["steps"],
        seed=merged["seed"] if merged["seed"] is not None else 0,
        runs=merged["runs"] if merged["runs"] is not None else 1,
        # only the keys the recipe sets override the scenario's noise
        noise={k: float(v) for k, v in noise.model_dump(exclude_unset=True).items()} if noise is not None else {},
        model=merged["model"],
        description=part.description or "",  # a part's own (the recipe's is Recipe.description)
    )


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file (unknown keys and wrong types are errors naming the key)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RecipeError(f"{p}: no such recipe file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise RecipeError(f"{p}: cannot read recipe ({err})") from err
    data = loads(text, str(p), RecipeError)
    top = check(RecipeFile, data, str(p), RecipeError)
    parts: tuple[RecipePart, ...]
    if top.parts is None:
        parts = (_part(PartTable(), top, f"{p}: recipe", p.parent),)
    else:
        parts = tuple(_part(x, top, f"{p}: parts[{i}]", p.parent) for i, x in enumerate(top.parts))
        names = [x.name for x in parts]
        if any(not n for n in names) or len(set(names)) != len(names):
            raise RecipeError(f"{p}: parts: every part needs a distinct name, got {names}")
    return Recipe(name=top.name if top.name is not None else p.stem, description=top.description or "",
                  thesis=top.thesis, parts=parts, path=str(p))


__all__ = ["Recipe", "RecipePart", "load_recipe"]
