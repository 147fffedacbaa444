"""`revtool export` (being built; see its issue)."""

from __future__ import annotations

from revtool.errors import UsageError


def command() -> None:
    """Not built yet."""
    raise UsageError("revtool export: not built yet")
