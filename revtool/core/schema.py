"""One schema mechanism for every TOML file a user writes (scenarios, recipes, topic maps).

Each file kind declares its tables once as :class:`Table` models (pydantic, which typer
already depends on): unknown keys and wrong types are errors, integers are accepted where
a float is asked for (TOML writes ``1`` for ``1.0``) but a float is never accepted for an
integer, and ``inf``/``nan`` (which TOML allows) are refused wherever a number is
declared. :func:`check` validates a parsed TOML document and turns every problem into one
line naming the file, the table and the key::

    scenario.toml: robot.radiu: unknown key (known: compartment, friction, mass, ...)
    scenario.toml: physics.iterations: expected an integer, got 10.5

Used by :mod:`sim_logger.scenario`, :mod:`sim_logger.recipes` and
:mod:`revtool.logs.topicmap` (pydantic only: with :mod:`revtool.core.publish`, one of the two
revtool modules sim_logger may import).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Annotated, Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

T = TypeVar("T", bound=BaseModel)

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
PositiveInt = Annotated[int, Field(ge=1)]
NonNegativeInt = Annotated[int, Field(ge=0)]
Point = Annotated[list[float], Field(min_length=2, max_length=2)]


class Table(BaseModel):
    """A TOML table: keys as declared, strict types, finite numbers."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


def _where(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _fields_at(model: type[BaseModel], loc: Sequence[int | str]) -> list[str]:
    """The declared keys of the table at ``loc`` (for an unknown key's message)."""
    current: Any = model
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        field = current.model_fields.get(part) if isinstance(current, type) and issubclass(current, BaseModel) else None
        if field is None:
            return []
        current = _table_type(field.annotation)
    if isinstance(current, type) and issubclass(current, BaseModel):
        return sorted(current.model_fields)
    return []


def _table_type(annotation: Any) -> Any:
    """The Table class inside ``X``, ``X | None``, ``list[X]`` or ``dict[str, X]``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _table_type(arg)
        if found is not None:
            return found
    return None


_EXPECT = {
    "float_type": "expected a number",
    "int_type": "expected an integer",
    "int_from_float": "expected an integer",
    "string_type": "expected a string",
    "bool_type": "expected true or false",
    "list_type": "expected an array",
    "dict_type": "expected a table",
    "model_type": "expected a table",
    "model_attributes_type": "expected a table",
    "finite_number": "expected a finite number",
}


def describe(err: ValidationError, model: type[BaseModel]) -> str:
    """Every problem of ``err`` as ``key: what is wrong``, joined on one line."""
    parts = []
    for e in err.errors():
        loc, kind = e["loc"], e["type"]
        if kind == "extra_forbidden":
            known = _fields_at(model, loc)
            what = "unknown key" + (f" (known: {', '.join(known)})" if known else "")
        elif kind == "missing":
            what = "missing"
        else:
            what = _EXPECT.get(kind, e["msg"][:1].lower() + e["msg"][1:])
            if "input" in e and kind != "model_type":
                shown = repr(e["input"])
                what += f", got {shown if len(shown) <= 40 else shown[:37] + '...'}"
        parts.append(f"{_where(loc)}: {what}")
    return "; ".join(parts)


PARSE_DEPTH = 2000
"""Arrays and tables nested this deep still parse (:func:`loads`); deeper is one error line."""


def loads(text: str, source: str, error: type[Exception]) -> dict[str, Any]:
    """``tomllib.loads(text)``; invalid TOML, or nesting deeper than :data:`PARSE_DEPTH`, is
    ``error("<source>: ...")`` (tomllib parses nested arrays recursively: a 500-deep array in an
    unknown table would otherwise end in a RecursionError before its key is looked at)."""
    import sys
    import tomllib

    old = sys.getrecursionlimit()
    sys.setrecursionlimit(old + 3 * PARSE_DEPTH)  # the parser's Python frames, not the C stack (3.11+)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{source}: not valid TOML ({err})") from err
    except RecursionError:
        raise error(f"{source}: arrays or tables nested too deeply (more than about {PARSE_DEPTH} levels)") from None
    finally:
        sys.setrecursionlimit(old)


def check(model: type[T], data: Mapping[str, Any], source: str, error: type[Exception]) -> T:
    """``model`` validated from ``data``; ``error("<source>: <key>: <problem>")`` otherwise.

    Unknown top-level keys are reported first, before their values are looked at (however
    deeply nested those are); a value nested too deeply for the validator is one error too.
    """
    if model.model_config.get("extra") == "forbid":
        for key in data:
            if key not in model.model_fields:
                raise error(f"{source}: {key}: unknown key (known: {', '.join(sorted(model.model_fields))})")
    try:
        return model.model_validate(dict(data))
    except ValidationError as err:
        raise error(f"{source}: {describe(err, model)}") from None
    except RecursionError:
        raise error(f"{source}: arrays or tables nested too deeply to validate") from None


__all__ = ["PARSE_DEPTH", "NonNegative", "NonNegativeInt", "Point", "Positive", "PositiveInt", "Table", "check", "describe",
           "loads"]
