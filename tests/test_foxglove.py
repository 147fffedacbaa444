"""The Foxglove layout for revtool logs (issue 30 item 2): Foxglove's layout format, every
panel configured, every topic and field it names present in a revtool log; collect writes it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from sim_logger.foxglove import LAYOUT_NAME, layout, layout_bytes

PANEL_ID = re.compile(r"^(3D|Plot|RawMessages)![A-Za-z0-9_-]+$")


def _leaves(node) -> list[str]:
    """The panel ids of a mosaic tree (react-mosaic: a leaf is a panel id, a split is
    {direction, first, second, splitPercentage})."""
    if isinstance(node, str):
        return [node]
    assert set(node) <= {"direction", "first", "second", "splitPercentage"}, node
    assert node["direction"] in ("row", "column")
    assert 0 < node.get("splitPercentage", 50) < 100
    return _leaves(node["first"]) + _leaves(node["second"])


# Foxglove Studio's layout type (``LayoutData`` in packages/studio-base/src/context/
# CurrentLayoutContext/actions.ts of foxglove/studio): ``configById`` (panel id -> config),
# ``globalVariables`` and ``userNodes`` required; ``layout`` (a react-mosaic tree of panel ids)
# and ``version`` optional; exported layouts also carry ``playbackConfig`` ({"speed": ...}).
LAYOUT_REQUIRED = {"configById", "globalVariables", "userNodes"}
LAYOUT_OPTIONAL = {"layout", "version", "playbackConfig"}


def test_the_layout_has_foxglove_layout_keys_and_every_panel_a_config():
    doc = layout()
    assert LAYOUT_REQUIRED <= set(doc) <= LAYOUT_REQUIRED | LAYOUT_OPTIONAL
    assert set(doc) == {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    assert isinstance(doc["globalVariables"], dict) and isinstance(doc["userNodes"], dict)
    assert doc["playbackConfig"]["speed"] > 0
    panels = _leaves(doc["layout"])
    assert len(panels) == len(set(panels)) == 3
    assert all(PANEL_ID.match(p) for p in panels), panels
    assert set(panels) == set(doc["configById"])  # every panel configured, no orphan config
    assert {p.split("!")[0] for p in panels} == {"3D", "Plot", "RawMessages"}


def _topics(doc) -> dict[str, set[str]]:
    """Topic -> message fields the layout reads."""
    cfg = doc["configById"]
    out: dict[str, set[str]] = {}
    for pid, c in cfg.items():
        kind = pid.split("!")[0]
        if kind == "3D":
            for t in c["topics"]:
                out.setdefault(t, set())
        elif kind == "Plot":
            for path in c["paths"]:
                topic, _, fld = path["value"].partition(".")
                out.setdefault(topic, set()).add(fld)
        elif kind == "RawMessages":
            out.setdefault(c["topicPath"], set())
    return out


@pytest.fixture(scope="module")
def coverage_room_log(tmp_path_factory) -> Path:
    """A revtool log with the movable object (coverage-room-v1), collected into a folder."""
    from revtool.app.collect import collect, plan_jobs

    out = tmp_path_factory.mktemp("fox") / "runs"
    jobs = plan_jobs(out, scenario="coverage-room-v1", pattern="pairs", steps=12, seed=1, runs=2, recipe=None, model=None)
    collect(jobs, into=out)
    return out


def test_every_topic_and_field_the_layout_names_is_in_a_revtool_log(coverage_room_log: Path):
    from mcap.reader import make_reader

    from sim_logger.mcap_log import ACTION_STEP_MSG, WORLD_FRAME

    log = sorted(coverage_room_log.glob("*.mcap"))[0]
    with log.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    channels = {c.topic for c in summary.channels.values()}
    doc = layout()
    wanted = _topics(doc)
    assert {"/scan", "/ground_truth", "/revtool/object", "/revtool/action"} <= set(wanted)
    assert set(wanted) <= channels, set(wanted) - channels
    fields = {line.split()[1] for line in ACTION_STEP_MSG.read_text().splitlines() if line.strip() and not line.startswith("#")}
    assert wanted["/revtool/action"] and wanted["/revtool/action"] <= fields
    three_d = next(c for p, c in doc["configById"].items() if p.startswith("3D!"))
    assert three_d["followTf"] == WORLD_FRAME == "map"


def test_collect_writes_the_layout_next_to_the_logs(coverage_room_log: Path):
    written = coverage_room_log / LAYOUT_NAME
    assert written.read_bytes() == layout_bytes()
    json.loads(written.read_text())
    mark = json.loads((coverage_room_log / ".revtool-output.json").read_text())
    assert LAYOUT_NAME in mark["files"]  # revtool's own: --force replaces it, never a foreign file
