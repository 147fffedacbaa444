"""The one ε parser: ``"auto"`` or a positive finite number (learn, evaluate, identify-pairs,
``ReversibilityParams``, ``PairParams``)."""

from __future__ import annotations

import numpy as np

from revtool.core.errors import RevtoolError, UsageError


def parse_eps(value: float | str, name: str, error: type[RevtoolError] = UsageError) -> float | str:
    """The one ε parser (``--eps-orig``, ``--eps-rev`` of learn/evaluate, ``--eps-t``/``--eps-r``
    of identify-pairs, ``ReversibilityParams``): ``"auto"`` or a positive finite number;
    anything else raises ``error`` naming ``name``.

    >>> parse_eps("auto", "--eps-rev"), parse_eps("10000", "--eps-rev"), parse_eps(2, "--eps-t")
    ('auto', 10000.0, 2.0)
    >>> parse_eps("-3", "--eps-rev")
    Traceback (most recent call last):
    ...
    revtool.core.errors.UsageError: --eps-rev: expected 'auto' or a positive number, got '-3'
    """
    shown = repr(value)
    if isinstance(value, str):
        if value.strip() == "auto":
            return "auto"
        try:
            value = float(value)
        except ValueError:
            raise error(f"{name}: expected 'auto' or a positive number, got {shown}") from None
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise error(f"{name}: expected 'auto' or a positive number, got {shown}")
    x = float(value)
    if not np.isfinite(x) or x <= 0:
        raise error(f"{name}: expected 'auto' or a positive number, got {shown}")
    return x


__all__ = ["parse_eps"]
