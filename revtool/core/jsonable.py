"""Plain JSON values from revtool's summaries (numpy scalars and arrays, paths, non-finite floats).

Every ``--json`` summary and every ``summary.json`` a command writes goes through
:func:`to_jsonable`: NaN becomes ``null`` and ±inf the strings ``"inf"``/``"-inf"`` (JSON has
neither), numpy types become Python numbers, paths become strings.

>>> import numpy as np
>>> to_jsonable({"rate": np.float64(0.5), "v": np.array([1.0, np.nan, np.inf]), 3: (True,)})
{'rate': 0.5, 'v': [1.0, None, 'inf'], '3': [True]}
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def to_jsonable(value: Any) -> Any:
    """``value`` with every container, number and path turned into plain JSON types."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating | float):
        f = float(value)
        return f if np.isfinite(f) else (None if np.isnan(f) else ("inf" if f > 0 else "-inf"))
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(value: Any) -> str:
    """``value`` as indented JSON text with a final newline (the form of every summary revtool writes)."""
    return json.dumps(to_jsonable(value), indent=2) + "\n"


__all__ = ["dumps", "to_jsonable"]
