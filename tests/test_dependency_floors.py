"""The declared dependency floors (pyproject.toml) and the script that checks them (tools/floors.py).

The floors themselves are checked by installing them: tools/check-floors.sh (run by .ci/run)
builds a venv from constraints/floors.txt and runs the fast tests there. Here: the
constraints file is what pyproject declares, every dependency has a floor, no floor is a
release known not to work, and the script's parsing and checks.
"""

from __future__ import annotations

import importlib.util
import re
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load_floors():
    spec = importlib.util.spec_from_file_location("revtool_tools_floors", ROOT / "tools" / "floors.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


floors_py = _load_floors()

# The lowest release of each that works with revtool (installed and tested, see the comments
# in pyproject.toml); each one below it failed.
KNOWN_GOOD = {
    "rosbags": "0.11.6",  # 0.10.0, 0.10.11: every .mcap read fails; 0.11.0-0.11.5: order of messages at one time
    "scipy": "1.11.1",  # 1.11.0 is yanked
    "scikit-learn": "1.6",  # 1.4.2: ImportError validate_data
    "rich": "13.8",  # typer 0.29.0 requires it
    "matplotlib": "3.9",  # 3.8: Axes.boxplot() got an unexpected keyword argument 'tick_labels'
    "pymunk": "7.4",  # 6.6-6.11: no Space.on_collision; 7.0-7.3: the coverage room's reference log differs
    "joblib": "1.5",  # 1.3.2: return_as="generator_unordered" refused; 1.4.x: a signal during a worker's start can be lost
    "pydantic": "2.5.3",  # typer 0.29.0 requires it
}


def _release(v: str) -> tuple[int, ...]:
    return floors_py._release(v)


def test_constraints_file_is_what_pyproject_declares():
    expected = floors_py.constraints(floors_py.floors(ROOT / "pyproject.toml"))
    assert (ROOT / "constraints" / "floors.txt").read_text(encoding="utf-8") == expected, (
        "constraints/floors.txt is out of date: python3.11 tools/floors.py -o constraints/floors.txt")
    assert floors_py.main(["--check", str(ROOT / "constraints" / "floors.txt")]) == 0


def test_every_runtime_and_test_dependency_has_a_floor():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    pins = floors_py.floors(ROOT / "pyproject.toml")
    declared = [*project["dependencies"], *project["optional-dependencies"]["test"]]
    names = {floors_py.canonical(re.match(r"[A-Za-z0-9._-]+", r).group(0)) for r in declared}
    assert set(pins) == names
    assert all(re.fullmatch(r"\d+(\.\d+)*", v) for v in pins.values()), pins
    # the dask extra declares the same floor as the test extra
    dask_extra = project["optional-dependencies"]["dask"]
    assert [floors_py.canonical(d.split("[")[0].split(">=")[0]) for d in dask_extra] == ["dask"]
    assert dask_extra[0].split(">=")[1] == pins["dask"]


@pytest.mark.parametrize(("name", "lowest_working"), sorted(KNOWN_GOOD.items()))
def test_no_floor_is_a_release_known_not_to_work(name, lowest_working):
    pins = floors_py.floors(ROOT / "pyproject.toml")
    assert _release(pins[name]) >= _release(lowest_working), f"{name}>={pins[name]}: releases below {lowest_working} fail"


def test_installed_versions_meet_the_floors():
    from importlib.metadata import version

    for name, floor in floors_py.floors(ROOT / "pyproject.toml").items():
        assert _release(version(name)) >= _release(floor), f"{name} {version(name)} is below its floor {floor}"


def test_ci_runs_the_floors_check():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "bash tools/check-floors.sh" in ci
    script = (ROOT / "tools" / "check-floors.sh").read_text(encoding="utf-8")
    assert "-c constraints/floors.txt" in script and "--only-binary :all:" in script and "tools/floors.py --verify" in script
    assert "--no-cache-dir" not in script and "PIP_CACHE_DIR" not in script  # the default cache: repeated installs are quick


def test_floors_parses_extras_markers_and_names(tmp_path):
    pyproject = tmp_path / "pyproject.toml"
    pyproject.write_text('[project]\nname = "x"\ndependencies = ["Scikit_Learn>=1.9", "numpy >= 1.26, <3", '
                         '"isal>=1.6; platform_machine == \'x86_64\'"]\n'
                         '[project.optional-dependencies]\ntest = ["dask[distributed]>=2024.1", "numpy>=1.26"]\n')
    pins = floors_py.floors(pyproject)
    assert pins == {"scikit-learn": "1.9", "numpy": "1.26", "isal": "1.6", "dask": "2024.1"}
    text = floors_py.constraints(pins)
    assert text.splitlines()[1:] == ["scikit-learn==1.9", "numpy==1.26", "isal==1.6", "dask==2024.1"]
    assert floors_py.floors(pyproject, extras=()) == {"scikit-learn": "1.9", "numpy": "1.26", "isal": "1.6"}


@pytest.mark.parametrize(("deps", "message"), [
    ('["numpy"]', "needs a floor"),
    ('["numpy==1.26"]', "needs a floor"),
    ('["numpy<3"]', "needs a floor"),
    ('["numpy>=1.26", "numpy>=2.0"]', "two floors"),
])  # fmt: skip
def test_floors_refuses_a_dependency_without_one_floor(tmp_path, deps, message):
    pyproject = tmp_path / "pyproject.toml"
    pyproject.write_text(f'[project]\nname = "x"\ndependencies = {deps}\n[project.optional-dependencies]\ntest = []\n')
    with pytest.raises(ValueError, match=message):
        floors_py.floors(pyproject)


def test_check_and_verify_report_what_differs(tmp_path, capsys):
    stale = tmp_path / "floors.txt"
    stale.write_text("numpy==1.0\n")
    assert floors_py.main(["--check", str(stale)]) == 1
    assert "out of date" in capsys.readouterr().err
    assert floors_py.verify({"pytest": "1.0"}) == [f"pytest: {__import__('pytest').__version__} installed, floor 1.0"]
    assert floors_py.verify({"no-such-package-revtool": "1.0"}) == ["no-such-package-revtool: not installed (floor 1.0)"]
    assert floors_py.verify({"pytest": __import__("pytest").__version__ + ".0"}) == []  # 8.4 is 8.4.0
