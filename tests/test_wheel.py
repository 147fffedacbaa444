"""The wheel carries everything an installed revtool needs (package data: scenarios, recipes, message definitions)."""

from __future__ import annotations

import email
import re
import shutil
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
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


@pytest.mark.slow
def test_wheel_has_packages_and_data(wheel: Path):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "revtool/cli/__init__.py" in names
    assert "sim_logger/__init__.py" in names
    for rel in ("msg/ActionStep.msg", "package.xml", "CMakeLists.txt"):  # the ROS 2 interface package, whole
        assert f"sim_logger/msg/revtool_msgs/{rel}" in names, rel
    for scenario in SCENARIOS:
        assert any(n.startswith("sim_logger/scenarios/") and scenario in n for n in names), scenario
    assert any(n.endswith(".data/data/share/revtool/recipes/fig4.4-khepera-pairs.toml") for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "revtool = revtool.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()


@pytest.mark.slow
def test_wheel_is_pure_python(wheel: Path):
    """No compiled part: one py3-none-any wheel installs on every platform."""
    assert wheel.name.endswith("-py3-none-any.whl"), wheel.name
    names = zipfile.ZipFile(wheel).namelist()
    assert not any(n.endswith((".so", ".pyd", ".c")) for n in names)
    with zipfile.ZipFile(wheel) as zf:
        wheel_meta = zf.read(next(n for n in zf.namelist() if n.endswith(".dist-info/WHEEL"))).decode()
    assert "Root-Is-Purelib: true" in wheel_meta


def _metadata(wheel: Path) -> email.message.Message:
    with zipfile.ZipFile(wheel) as zf:
        name = next(n for n in zf.namelist() if n.endswith(".dist-info/METADATA"))
        return email.message_from_bytes(zf.read(name))


@pytest.mark.slow
def test_wheel_metadata(wheel: Path):
    """PEP 639 license expression with the license file inside, authors, classifiers, project URLs."""
    meta = _metadata(wheel)
    assert meta["License-Expression"] == "BSD-3-Clause"
    assert meta.get_all("License-File") == ["LICENSE"]
    assert meta["License"] is None  # the expression replaces the free-text field
    with zipfile.ZipFile(wheel) as zf:
        licence = next(n for n in zf.namelist() if n.endswith(".dist-info/licenses/LICENSE"))
        assert zf.read(licence) == (ROOT / "LICENSE").read_bytes()
    assert b"BSD 3-Clause License" in (ROOT / "LICENSE").read_bytes()
    assert "revtool developers" in meta["Author"]
    classifiers = meta.get_all("Classifier")
    assert "Programming Language :: Python :: 3.11" in classifiers and "Typing :: Typed" in classifiers
    assert not any(c.startswith("License ::") for c in classifiers)  # PEP 639: the expression, not a classifier
    urls = dict(u.split(", ", 1) for u in meta.get_all("Project-URL"))
    assert set(urls) >= {"Repository", "Documentation", "Issues"}
    assert all(u.startswith("https://") for u in urls.values())


def _raw_base() -> str:
    repo = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["urls"]["Repository"]
    m = re.fullmatch(r"https://github\.com/([^/]+)/([^/]+)", repo)
    assert m, repo
    return f"https://raw.githubusercontent.com/{m[1]}/{m[2]}/main/"


def test_readme_images_work_on_a_package_index_page():
    """A package index shows the README without the repository: every image is an absolute URL,
    under the Repository URL of pyproject, of a PNG tracked at that path."""
    images = re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)|<img[^>]*src=\"([^\"]+)\"", (ROOT / "README.md").read_text(encoding="utf-8"))
    urls = [a or b for a, b in images]
    assert urls
    base = _raw_base()
    tracked = set(subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split())
    for url in urls:
        assert url.startswith(base), url
        rel = url.removeprefix(base)
        assert rel in tracked, rel
        assert (ROOT / rel).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", rel


def test_message_package_builds_as_a_ros2_interface_package():
    """sim_logger/msg/revtool_msgs as shipped is what colcon builds: CMakeLists.txt (not .txt.txt)
    generating every .msg with rosidl, package.xml declaring the rosidl build/exec dependencies and
    every package the messages use."""
    pkg = ROOT / "sim_logger" / "msg" / "revtool_msgs"
    assert sorted(p.name for p in pkg.iterdir()) == ["CMakeLists.txt", "msg", "package.xml"]
    xml = ET.parse(pkg / "package.xml").getroot()
    assert xml.get("format") == "3" and xml.findtext("name") == "revtool_msgs"
    assert xml.findtext("license") == tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["license"]
    deps = {tag: {e.text for e in xml.findall(tag)} for tag in ("buildtool_depend", "depend", "exec_depend", "member_of_group")}
    assert {"ament_cmake", "rosidl_default_generators"} <= deps["buildtool_depend"]
    assert "rosidl_default_runtime" in deps["exec_depend"]
    assert deps["member_of_group"] == {"rosidl_interface_packages"}
    assert xml.find("export/build_type").text == "ament_cmake"
    urls = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["urls"]
    assert {e.get("type"): e.text for e in xml.findall("url")} == {"repository": urls["Repository"], "bugtracker": urls["Issues"]}
    email = xml.find("maintainer").get("email")  # required by format 3: the project's, not a placeholder domain
    assert re.fullmatch(r"[\w.+-]+@[\w-]+(\.[\w-]+)+", email) and not re.search(r"@example\.(org|com|net)$", email)
    msgs = sorted(p.relative_to(pkg).as_posix() for p in (pkg / "msg").glob("*.msg"))
    used = set()
    for msg in msgs:
        for line in (pkg / msg).read_text(encoding="utf-8").splitlines():
            field = line.split("#", 1)[0].split()
            if field and "/" in field[0]:
                used.add(field[0].split("/")[0])
    assert used == {"std_msgs", "builtin_interfaces"} and used <= deps["depend"]
    cmake = (pkg / "CMakeLists.txt").read_text(encoding="utf-8")
    assert "project(revtool_msgs)" in cmake
    gen = re.search(r"rosidl_generate_interfaces\(\$\{PROJECT_NAME\}(.*?)\)", cmake, re.S)
    assert gen, cmake
    files = re.findall(r'"([^"]+)"', gen[1])
    assert files == msgs
    assert set(gen[1].split("DEPENDENCIES", 1)[1].split()) == used
    for dep in ("ament_cmake", "rosidl_default_generators", *used):
        assert f"find_package({dep} REQUIRED)" in cmake, dep
    assert cmake.rstrip().endswith("ament_package()")
