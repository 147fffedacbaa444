"""`revtool learn` (being built; see its issue)."""

from __future__ import annotations

from revtool.errors import UsageError


def command() -> None:
    """Not built yet."""
    raise UsageError("revtool learn: not built yet")
