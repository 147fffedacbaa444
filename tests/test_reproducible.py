"""Reproducible outputs (issue 30 item 3): the same pipeline twice, in two folders, gives
byte-identical logs and model files; no provenance names a temporary folder."""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import pytest

from revtool.app.demo import Sizes, plan, run_stage

TINY = Sizes(pairs_steps=300, seeds=2, continuous_steps=300, coverage_runs=1, cycle_depth=4, shield_steps=120)
STAGES = ("collect-khepera", "collect-room", "learn")


def _digests(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and p.suffix in (".mcap", ".rmodel")}


def _run(out: Path) -> dict[str, str]:
    for stage in plan(out, TINY, workers=1):
        if stage.key in STAGES:
            run_stage(stage)
    return _digests(out)


def _provenance(model: Path) -> list[dict[str, str]]:
    with zipfile.ZipFile(model) as zf:
        name = "manifest.json"
        return json.loads(zf.read(name))["provenance"]["sources"]


def test_demo_stages_twice_give_identical_logs_and_models(tmp_path: Path):
    a, b = _run(tmp_path / "a"), _run(tmp_path / "b")
    assert sorted(a) == sorted(b) and any(k.endswith(".rmodel") for k in a) and any(k.endswith(".mcap") for k in a)
    assert a == b
    # The demo's model names its logs relative to the report folder (what `revtool learn`
    # run from inside the folder records), not where the demo ran.
    paths = [s["path"] for s in _provenance(tmp_path / "a" / "models" / "khepera.rmodel")]
    assert paths and all(p.startswith("logs/khepera/") for p in paths), paths


def test_coverage_acquisition_model_is_byte_identical_and_names_no_temporary_folder(tmp_path: Path):
    """The model-free governor's model (coverage/model-free.rmodel) is learned from logs in a
    temporary folder: its provenance holds stable names and the logs' SHA-256."""
    from revtool.coverage.acquisition import learn_model_free
    from revtool.coverage.setup import coverage_setup

    setup = coverage_setup("coverage-room-v1")
    files = [learn_model_free(setup, seed=3, episodes=3, steps=16).save(tmp_path / f"m{i}.rmodel") for i in (1, 2)]
    assert files[0].read_bytes() == files[1].read_bytes()
    sources = _provenance(files[0])
    assert [s["path"] for s in sources] == [f"acquisition-seed3/acquisition-{i:03d}.mcap" for i in range(3)]
    assert all(len(s["sha256"]) == 64 for s in sources)
    assert "revtool-acq-" not in files[0].read_bytes().decode("latin-1")


@pytest.mark.slow
def test_coverage_benchmark_model_free_folder_twice_is_identical(tmp_path: Path):
    """The coverage stage's own path: run_benchmark_to_folder learns and saves model-free.rmodel."""
    from revtool.coverage.benchmark import BenchmarkConfig
    from revtool.coverage.outputs import run_benchmark_to_folder

    config = BenchmarkConfig(governors=("model-free",), runs=1, max_actions=20)
    digests = []
    for name in ("a", "b"):
        run_benchmark_to_folder(config, tmp_path / name)
        digests.append(_digests(tmp_path / name))
    assert "model-free.rmodel" in digests[0] and any(k.startswith("logs/") for k in digests[0])
    assert digests[0] == digests[1]


@pytest.mark.slow
def test_the_whole_tiny_demo_twice_gives_identical_logs_and_model_files(tmp_path: Path):
    """Every stage of the demo (collect, learn, identify-pairs, evaluate, export, cycles,
    coverage, shield), run twice in two folders: the same logs and model files, byte for byte."""
    from revtool.app.demo import run_demo

    digests = []
    for name in ("a", "b"):
        out = tmp_path / name
        run_demo(out, plan(out, TINY, workers=1), TINY)
        digests.append({p.relative_to(out).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
                        for p in sorted(out.rglob("*")) if p.is_file() and p.suffix in (".mcap", ".rmodel", ".rvt", ".rq")})
    kinds = {Path(k).suffix for k in digests[0]}
    assert {".mcap", ".rmodel", ".rvt"} <= kinds, kinds
    assert digests[0] == digests[1]
