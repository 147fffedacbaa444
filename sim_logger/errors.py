"""Errors of the simulator and logger (this package must not import revtool)."""

from __future__ import annotations


class SimError(Exception):
    """Base class of simulator errors reported to a user (exit 1)."""

    exit_code = 1


class ScenarioError(SimError):
    """Unknown scenario id or a malformed scenario file (the message names the field)."""


class PatternError(SimError):
    """Unknown movement pattern or invalid pattern parameters."""

    exit_code = 2


class RecipeError(SimError):
    """Unknown or malformed dataset recipe (the message names the file and field)."""


__all__ = ["PatternError", "RecipeError", "ScenarioError", "SimError"]
