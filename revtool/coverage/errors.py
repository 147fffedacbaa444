"""The coverage benchmark's error class (one per subpackage, as in revtool/core/errors.py)."""

from __future__ import annotations

from revtool.core.errors import RevtoolError


class CoverageError(RevtoolError):
    """The coverage benchmark cannot run with the given input (governor, runs, cycle table)."""


__all__ = ["CoverageError"]
