"""The slim runtime distribution (runtime/python: revtool-runtime) builds, installs into a fresh
venv with numpy as its only dependency, and answers as ``revtool.runtime`` does here."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest

from revtool import runtime
from revtool.app.export import export_model

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow

QUERY = r"""
import json, sys
import revtool_runtime
import revtool
heavy = sorted(m for m in sys.modules if m.split(".")[0] in {"scipy", "sklearn", "matplotlib", "rosbags", "mcap", "typer", "rich"})
spec = json.load(open(sys.argv[1]))
out = {"revtool_file": revtool.__file__, "heavy": heavy, "answers": {}}
for path in spec["paths"]:
    m = revtool_runtime.load(path)
    rows = []
    for state, action in zip(spec["states"], spec["actions"]):
        a = m.assess(state, action)
        rows.append([repr(a.irreversibility), a.irreversible, list(a.undo), a.details["n_selected"]])
    out["answers"][path] = rows
try:
    revtool_runtime.load(spec["paths"][0] + ".missing")
except revtool_runtime.ModelFileError as err:
    out["error"] = str(err)
print(json.dumps(out))
"""


def _run(cmd: list[str], **kw: object) -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)  # type: ignore[call-overload]
    assert proc.returncode == 0, f"{cmd}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return str(proc.stdout)


@pytest.fixture(scope="module")
def slim_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv (no system site-packages) with the slim wheel installed the ordinary way."""
    tmp = tmp_path_factory.mktemp("slim")
    src = tmp / "src"
    # build from a copy: the build's own folders (build/, *.egg-info) stay out of the checkout
    ignore = shutil.ignore_patterns("__pycache__", "build", "*.egg-info")
    shutil.copytree(ROOT / "runtime" / "python", src / "runtime" / "python", ignore=ignore)
    shutil.copytree(ROOT / "revtool", src / "revtool", ignore=ignore)
    _run([sys.executable, "-m", "build", "--wheel", "--outdir", str(tmp / "dist"), str(src / "runtime" / "python")])
    (wheel,) = (tmp / "dist").glob("revtool_runtime-*.whl")
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=True, system_site_packages=False)
    py = env_dir / "bin" / "python"
    _run([str(py), "-m", "pip", "install", "-q", str(wheel)])
    return py


def test_slim_wheel_requires_only_numpy(slim_venv: Path) -> None:
    listed = json.loads(_run([str(slim_venv), "-m", "pip", "list", "--format", "json"]))
    names = {p["name"].lower().replace("_", "-") for p in listed}
    assert {"numpy", "revtool-runtime"} <= names
    assert names <= {"numpy", "revtool-runtime", "pip", "setuptools", "wheel"}, names
    meta = _run([str(slim_venv), "-m", "pip", "show", "revtool-runtime"])
    assert "Requires: numpy" in meta


def test_slim_runtime_answers_as_revtool_runtime(slim_venv: Path, tmp_path: Path) -> None:
    from revtool.reversibility import ReversibilityModel
    from revtool.reversibility.synthetic import khepera_like

    table = khepera_like(400, seed=3)
    rmodel = ReversibilityModel.fit(table).save(tmp_path / "k.rmodel")
    paths = [rmodel]
    for fmt in ("json", "npz"):
        export_model(rmodel, fmt, tmp_path / f"k.{fmt}")
        paths.append(tmp_path / f"k.{fmt}")
    rng = np.random.default_rng(5)
    states = table.state_before[rng.integers(0, len(table.state_before), 200)]
    states = states + rng.normal(size=states.shape) * rng.choice([0.0, 1.0, 10.0, 1000.0], size=(len(states), 1))
    model = runtime.load(rmodel)
    actions = [model.names[i] for i in rng.integers(0, len(model.names), len(states))]
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"paths": [str(p) for p in paths], "states": states.tolist(), "actions": actions}))
    script = tmp_path / "query.py"
    script.write_text(QUERY)
    out = json.loads(_run([str(slim_venv), str(script), str(spec)], cwd=tmp_path))
    assert "revtool_runtime/_revtool" in out["revtool_file"].replace("\\", "/")  # the bundled copy, not this checkout
    assert out["heavy"] == []
    assert "no such file" in out["error"]
    want = [[repr(a.irreversibility), a.irreversible, list(a.undo), a.details["n_selected"]]
            for a in (model.assess(s, act) for s, act in zip(states.tolist(), actions, strict=True))]
    assert any(r[1] is None for r in want) and any(r[1] is not None for r in want)
    for path in paths:
        assert out["answers"][str(path)] == want, path.name
