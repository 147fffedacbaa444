"""The wheel carries everything an installed revtool needs (SPEC §1: package data)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ["khepera-triangle-v1", "scitos-box-v1", "scitos-room-v1", "coverage-room-v1"]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    src = out / "src"
    # Build from a copy of the tracked sources so a dirty build/ folder cannot leak in.
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    cmd = [sys.executable, "-m", "build", "--wheel", "--outdir", str(out / "dist"), str(src)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (whl,) = (out / "dist").glob("revtool-*.whl")
    return whl


def test_wheel_has_packages_and_data(wheel: Path):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "revtool/cli/__init__.py" in names
    assert "sim_logger/__init__.py" in names
    assert "sim_logger/msg/revtool_msgs/msg/ActionStep.msg" in names
    for scenario in SCENARIOS:
        assert any(n.startswith("sim_logger/scenarios/") and scenario in n for n in names), scenario
    assert any(n.endswith(".data/data/share/revtool/recipes/fig4.4-khepera-pairs.toml") for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "revtool = revtool.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()
