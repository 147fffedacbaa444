"""The coverage benchmark's error class (one per subpackage, as in revtool/errors.py)."""

from __future__ import annotations

from revtool.errors import RevtoolError


class CoverageError(RevtoolError):
    """The coverage benchmark cannot run with the given input (governor, runs, cycle table)."""


__all__ = ["CoverageError"]
