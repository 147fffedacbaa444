"""The C++ runtime (runtime/cpp) against the numpy runtime: the same decisions, the same values.

Builds runtime/cpp with CMake into a temporary folder (skipped, saying why, without a C++
compiler, CMake or nlohmann/json), runs its CTest suite, then learns a model per simulator
scenario from a short log (``revtool collect``, ``learn``, ``export --format json``, in-process)
plus the other distances and predictors on one log, and compares ``revtool_assess`` with
``revtool.runtime`` on 10^4 states per model: random draws around the logged states (at several
multiples of eps_orig), exact copies of them (distance ties) and far-away ones (no prediction).
Decisions and undo actions must be identical, values within 1e-9 relative (NaN where numpy has NaN).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from revtool import runtime
from revtool.core.errors import ModelFileError
from sim_logger.scenario import list_scenarios

ROOT = Path(__file__).resolve().parents[1]
CPP = ROOT / "runtime" / "cpp"
N_STATES = 10_000
STEPS = 500
RTOL = 1e-9

pytestmark = pytest.mark.slow


def _compiler() -> str | None:
    for name in (os.environ.get("CXX", ""), "c++", "g++", "clang++"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


@pytest.fixture(scope="module")
def cpp_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The CMake build folder of runtime/cpp (revtool_assess, the CTest suite)."""
    cxx, cmake = _compiler(), shutil.which("cmake")
    if cxx is None or cmake is None:
        pytest.skip(f"the C++ runtime needs a C++ compiler and CMake (found compiler {cxx}, cmake {cmake}); "
                    "apt-get install g++ cmake nlohmann-json3-dev")
    build = tmp_path_factory.mktemp("cpp-build")
    conf = subprocess.run([cmake, "-S", str(CPP), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                           f"-DCMAKE_CXX_COMPILER={cxx}"], capture_output=True, text=True)
    if conf.returncode != 0:
        if "nlohmann_json" in conf.stdout + conf.stderr:
            pytest.skip("nlohmann/json not found by CMake (apt-get install nlohmann-json3-dev)")
        pytest.fail(f"cmake configure failed:\n{conf.stdout}\n{conf.stderr}")
    done = subprocess.run([cmake, "--build", str(build), "-j", "2"], capture_output=True, text=True)
    assert done.returncode == 0, f"cmake build failed:\n{done.stdout}\n{done.stderr}"
    return build


def test_ctest_suite(cpp_build: Path) -> None:
    ctest = shutil.which("ctest")
    assert ctest is not None
    done = subprocess.run([ctest, "--test-dir", str(cpp_build), "--output-on-failure"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def _states(model: runtime.RuntimeModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """N_STATES queries: noisy copies of logged states at several scales, exact copies, far-away ones."""
    s = model.s_init
    m, d = s.shape
    radius = math.sqrt(model.eps_orig) if model.distance == "sqeuclidean" else model.eps_orig
    spread = float(np.ptp(s)) if m else 1.0
    rows = s[rng.integers(0, m, N_STATES)]
    factor = rng.choice([0.0, 0.05, 0.2, 0.5, 1.0, 2.0], size=N_STATES)
    states = rows + rng.normal(size=(N_STATES, d)) * (factor * radius / math.sqrt(d))[:, None]
    far = rng.random(N_STATES) < 0.1
    states[far] += (10.0 * (spread + radius)) * np.sign(rng.normal(size=(int(far.sum()), d)))
    actions = rng.integers(0, len(model.names), N_STATES)
    return states, actions


def _compare(cpp_build: Path, path: Path, tmp: Path, seed: int) -> tuple[int, int, float]:
    model = runtime.load(path)
    states, actions = _states(model, np.random.default_rng(seed))
    csv = tmp / f"{path.stem}-states.csv"
    lines = [",".join([*model.channels, "action"])]
    lines += [",".join([*map(repr, row), model.names[a]]) for row, a in zip(states.tolist(), actions.tolist(), strict=True)]
    csv.write_text("\n".join(lines) + "\n")
    exe = cpp_build / "revtool_assess"
    done = subprocess.run([str(exe), str(path), str(csv)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    out = done.stdout.splitlines()
    assert out[0] == "row,irreversibility,decision,undo,n_selected"
    cells = [line.split(",") for line in out[1:]]
    assert len(cells) == N_STATES
    want = model.assess_many(states, actions)
    v_cpp = np.array([float(c[1]) for c in cells])
    names = {-1: "no-prediction", 0: "reversible", 1: "irreversible"}
    decisions_np = [names[int(p)] for p in want.prediction]
    assert [c[2] for c in cells] == decisions_np, f"{path.name}: decisions differ"
    assert [c[3] for c in cells] == [u[0] if u else "" for u in want.undo]
    assert [int(c[4]) for c in cells] == [int(n) for n in want.details["n_selected"]]
    v_np = np.asarray(want.irreversibility)
    assert np.array_equal(np.isnan(v_cpp), np.isnan(v_np))
    ok = ~np.isnan(v_np)
    rel = np.abs(v_cpp[ok] - v_np[ok]) / np.maximum(np.abs(v_np[ok]), 1e-300)
    worst = float(rel.max()) if rel.size else 0.0
    assert worst <= RTOL, f"{path.name}: relative difference {worst:g}"
    return int(ok.sum()), int((~ok).sum()), worst


def _model(tmp: Path, scenario: str, log: Path | None = None, *learn_args: str, name: str | None = None) -> Path:
    name = name or scenario
    if log is None:
        log = tmp / f"{scenario}.mcap"
        code, _, err = run_cli("collect", "--scenario", scenario, "--steps", str(STEPS), "--seed", "1", "-o", str(log))
        assert code == 0, err
    rmodel, exported = tmp / f"{name}.rmodel", tmp / f"{name}.json"
    code, _, err = run_cli("learn", str(log), "-o", str(rmodel), *learn_args)
    assert code == 0, err
    code, _, err = run_cli("export", str(rmodel), "--format", "json", "-o", str(exported))
    assert code == 0, err
    return exported


@pytest.mark.parametrize("scenario", list_scenarios())
def test_cpp_matches_numpy_per_scenario(cpp_build: Path, tmp_path: Path, scenario: str) -> None:
    path = _model(tmp_path, scenario)
    predicted, none, worst = _compare(cpp_build, path, tmp_path, seed=7)
    assert predicted > 0 and none > 0  # both kinds of answer were compared
    print(f"{scenario}: {N_STATES} states, {predicted} predictions, {none} without, max rel diff {worst:.3g}")


@pytest.fixture(scope="module")
def khepera_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log = tmp_path_factory.mktemp("khepera") / "k.mcap"
    code, _, err = run_cli("collect", "--scenario", "khepera-triangle-v1", "--steps", str(STEPS), "--seed", "1", "-o", str(log))
    assert code == 0, err
    return log


VARIANTS = [("--distance", "manhattan"), ("--distance", "sqeuclidean"), ("--distance", "scaled"),
            ("--predictor", "noise-aware"), ("--predictor", "relevance"),
            ("--predictor", "per-action-thresholds"), ("--predictor", "per-action-robust")]


@pytest.mark.parametrize("variant", VARIANTS, ids=[v[1] for v in VARIANTS])
def test_cpp_matches_numpy_per_variant(cpp_build: Path, khepera_log: Path, tmp_path: Path, variant: tuple[str, str]) -> None:
    """The other distances, the learned (scaled) distances and the per-action thresholds (model version 2)."""
    path = _model(tmp_path, "khepera-triangle-v1", khepera_log, *variant, name=f"k-{variant[1]}")
    model = runtime.load(path)
    if variant[0] == "--distance":
        assert model.distance == variant[1]
    elif variant[1] in ("noise-aware", "relevance"):
        assert model.distance == "scaled"
    else:
        assert model.eps_rev_per_action is not None and len(set(model.eps_rev_per_action.tolist())) > 1
    predicted, none, worst = _compare(cpp_build, path, tmp_path, seed=11)
    assert predicted > 0 and none > 0
    print(f"{variant}: {N_STATES} states, {predicted} predictions, {none} without, max rel diff {worst:.3g}")


def test_cpp_refuses_what_numpy_refuses(cpp_build: Path, tmp_path: Path) -> None:
    """A flipped value behind the checksum: both runtimes refuse the file."""
    import json

    path = _model(tmp_path, "scitos-box-v1")
    doc = json.loads(path.read_text())
    doc["arrays"]["d_rev"]["data"][0] += 1.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="checksum mismatch"):
        runtime.load(bad)
    csv = tmp_path / "s.csv"
    csv.write_text("a,b,c,d,action\n1,2,3,4,F\n")
    done = subprocess.run([str(cpp_build / "revtool_assess"), str(bad), str(csv)], capture_output=True, text=True)
    assert done.returncode == 1 and "checksum mismatch" in done.stderr and done.stdout == ""


def test_cpp_verifies_a_qtable_export_and_refuses_to_assess_it(cpp_build: Path, khepera_log: Path, tmp_path: Path) -> None:
    """Another kind's export passes the C++ checksum (Python's canonical JSON and array bytes),
    then is refused as the numpy runtime refuses it: only reversibility models are assessed."""
    qt, exported = tmp_path / "q.revtool", tmp_path / "q.json"
    code, _, err = run_cli("evaluate", str(khepera_log), "--methods", "qlearning", "--save-qtable", str(qt), "-q")
    assert code == 0, err
    code, _, err = run_cli("export", str(qt), "--format", "json", "-o", str(exported))
    assert code == 0, err
    with pytest.raises(ModelFileError, match="expected a 'reversibility' model"):
        runtime.load(exported)
    csv = tmp_path / "s.csv"
    csv.write_text("a,action\n1,F\n")
    done = subprocess.run([str(cpp_build / "revtool_assess"), str(exported), str(csv)], capture_output=True, text=True)
    assert done.returncode == 1 and "holds a 'qtable', expected a 'reversibility' model" in done.stderr, done.stderr
