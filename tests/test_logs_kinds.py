"""The reader's message-kind seam (revtool/logs/kinds/, docs/logs.md 'Message kinds')."""

from __future__ import annotations

import ast
from pathlib import Path

from revtool.logs import decode, kinds

ROOT = Path(__file__).resolve().parents[1]


def test_every_kind_is_found_once_with_its_type_names():
    ks = kinds.kinds()
    names = [k.name for k in ks]
    assert len(set(names)) == len(names)
    assert {"scan", "pointcloud2", "odom", "twist", "action", "hazard", "bool", "point"} <= set(names)
    seen: dict[str, str] = {}
    for k in ks:
        assert k.types and all("/msg/" in t for t in k.types) and all("/msg/" not in t for t in k.ros1_types)
        assert callable(k.fast) and callable(k.objects) and k.label and k.role
        for t in (*k.types, *k.ros1_types):
            assert seen.setdefault(t, k.name) == k.name, t
            assert kinds.of_type(t) is k
    assert kinds.of_type("sensor_msgs/LaserScan") is kinds.get("scan")
    assert kinds.of_type("std_msgs/msg/String") is None


def test_state_kinds_laserscan_first():
    assert [k.name for k in kinds.state_kinds()][:2] == ["scan", "pointcloud2"]
    assert kinds.state_types()[:2] == ("sensor_msgs/msg/LaserScan", "sensor_msgs/msg/PointCloud2")
    assert all(k.state is not None for k in kinds.with_role("state"))
    assert kinds.types_of("bumper") == ("irobot_create_msgs/msg/HazardDetectionVector", "std_msgs/msg/Bool")


def test_no_kind_table_outside_the_kinds():
    """decode.py is the cursor machinery only; the reader names no message type but through the kinds."""
    assert not hasattr(decode, "FAST") and not hasattr(decode, "from_objects")
    for name in ("logs/messages.py", "logs/steps.py", "logs/segmented.py", "app/inspect.py"):
        text = (ROOT / "revtool" / name).read_text(encoding="utf-8")
        assert "sensor_msgs/msg/LaserScan" not in text and "T_SCAN" not in text, name


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_logs_import_nothing_from_modelfile():
    for p in (ROOT / "revtool" / "logs").rglob("*.py"):
        assert "revtool.files.modelfile" not in _imports(p), p
    assert "revtool.files.modelfile" not in _imports(ROOT / "revtool" / "core" / "steptable.py")
