"""A Foxglove layout for revtool's run logs (``revtool-layout.json``, shipped as package data).

Open a log in Foxglove (app or foxglove.dev: *Open local file*), then *Layouts → Import from
file…* and pick ``foxglove-layout.json`` (written next to the logs by ``revtool collect -o
DIR`` and ``revtool demo``). Panels: a 3D view in the ``map`` frame with ``/scan``, the
robot (``/ground_truth``, ``/tf``) and the movable object (``/revtool/object``); a plot of
``/revtool/action``'s ``collision``, ``stalled``, ``completed`` and ``action_id``; the raw
``/revtool/action`` messages. The file follows Foxglove's layout JSON (``configById``,
``layout`` — a mosaic tree of panel ids ``Type!id`` —, ``globalVariables``, ``userNodes``,
``playbackConfig``); ``tests/test_foxglove.py`` checks that every panel has a config and
every topic it names is in a revtool log.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

#: the name the layout is written under, next to the logs
LAYOUT_NAME = "foxglove-layout.json"


def layout_bytes() -> bytes:
    """The layout file's bytes, as shipped."""
    return resources.files("sim_logger").joinpath("foxglove", "revtool-layout.json").read_bytes()


def layout() -> dict[str, Any]:
    """The layout as a dict."""
    out: dict[str, Any] = json.loads(layout_bytes())
    return out


__all__ = ["LAYOUT_NAME", "layout", "layout_bytes"]
