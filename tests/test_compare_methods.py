"""benchmarks/compare_methods.py --quick: the comparison's tables, check and ROC figure (issue 14), and its analyses."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def cm(monkeypatch):
    """benchmarks/compare_methods.py, imported as the scripts are run: benchmarks/ first on the
    path (its helper module ``common``; the workers find one() by its module name)."""
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    return importlib.import_module("compare_methods")


@pytest.mark.slow
def test_quick_comparison(cm, tmp_path, capsys):
    assert cm.main(["--quick", "--out", str(tmp_path), "--jobs", "1", "--scenarios", "khepera-triangle-v1",
                    "--methods", "reversibility,per-action-thresholds,supervised,trivial"]) == 0
    text = (tmp_path / "compare.md").read_text()
    assert "## khepera-triangle-v1 — online" in text and "## khepera-triangle-v1 — preloaded" in text
    assert "| supervised (labels) |" in text and "| trivial |" in text
    data = json.loads((tmp_path / "results.json").read_text())
    pre = data["aggregate"]["khepera-triangle-v1"]["preloaded"]
    assert set(pre) == {"reversibility", "per-action-thresholds", "supervised", "trivial"}
    assert pre["trivial"]["balanced_accuracy"][0] == 0.5 and pre["trivial"]["auroc"][0] == 0.5
    (check,) = data["checks"]
    assert check["best"] in ("reversibility", "per-action-thresholds")  # never a method that reads the labels
    assert check["margin_over_trivial"] == check["best_ba"] - 0.5 and "within_5_of_supervised" in check
    assert (tmp_path / "roc.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Done-when check" in capsys.readouterr().out


@pytest.mark.slow
def test_runs_per_scenario_and_two_workers_keep_the_order(cm, tmp_path):
    """scitos-room-v1 has its own run (random, 5000 + 5000: pairs leaves it without collisions); with two
    workers the longest jobs go first and the results come back in the scenarios' order."""
    assert cm.run_of("scitos-room-v1") == ("random", 5000, 5000) and cm.run_of("l-arena-v1") == cm.DEFAULT_RUN
    assert cm.main(["--out", str(tmp_path), "--jobs", "2", "--seeds", "1", "--steps", "120", "--train-steps", "120",
                    "--scenarios", "khepera-triangle-v1,scitos-room-v1", "--methods", "reversibility,trivial"]) == 0
    data = json.loads((tmp_path / "results.json").read_text())
    assert [(r["scenario"], r["pattern"], r["steps"]) for r in data["runs"]] == [
        ("khepera-triangle-v1", "pairs", 120), ("scitos-room-v1", "random", 120)]
    assert "scitos-room-v1 — preloaded (collision rate 0.000; random, 120 + 120 steps)" in (tmp_path / "compare.md").read_text()


def test_analyses(cm, tmp_path, capsys):
    """--base-rates, --collision-kinds and --noise-ablation (the scripts they were) on tiny runs, with --json."""
    out = ["--out", str(tmp_path), "--json"]
    assert cm.main(["--base-rates", "--seeds", "2", "--runs", "pairs:60,random:60", *out]) == 0
    text = capsys.readouterr().out
    assert text.startswith("machine: ") and "scitos-room-v1: collisions per step, seeds 1-2" in text
    assert "pairs          60 steps: mean" in text and "random         60 steps: mean" in text
    assert cm.main(["--collision-kinds", "--seeds", "1", "--steps", "150", "--methods", "reversibility,supervised", *out]) == 0
    text = capsys.readouterr().out
    assert "khepera-triangle-v1, seeds 1-1 x 150 steps (pairs), pre-loaded: grazing contacts are" in text
    assert "recall grazing" in text and "\nsupervised " in text
    assert cm.main(["--noise-ablation", "--seeds", "2", "--lengths", "120", "--methods",
                    "reversibility,per-action-thresholds@unimodal=robust", *out]) == 0
    text = capsys.readouterr().out
    assert "== l-arena-v1, rotation noise 0 {'rot_std': 0.0}, 2 seeds x 120 steps (pre-loaded)" in text
    assert "per-action-thresholds@unimodal=robust eps_rev:" in text
    data = json.loads((tmp_path / "compare_methods.json").read_text())
    assert data["script"] == "benchmarks/compare_methods.py" and data["args"]["noise_ablation"]
    assert {"shipped noise", "actuation noise 0"} <= {k.split(" ", 1)[1].rsplit(" ", 1)[0] for k in data["results"]}
    assert not (tmp_path / "compare.md").exists()  # an analysis writes no comparison


def test_method_specs_and_tile_auto(cm, tmp_path):
    """--methods all is every registered method and its VARIANTS (the folded settings, --tile auto); a spec
    NAME@OPTION=VALUE runs the method with that declared option; --tile auto runs pre-loaded only."""
    specs = cm.method_specs("all")
    assert cm.TILE_AUTO in specs and cm.ROBUST in specs and specs.index(cm.TILE_AUTO) == specs.index("qlearning") + 1
    with pytest.raises(Exception, match="unknown method"):
        cm.method_specs("per-action-robust")
    assert cm.main(["--out", str(tmp_path), "--jobs", "1", "--seeds", "1", "--steps", "150", "--train-steps", "150",
                    "--scenarios", "khepera-triangle-v1", "--methods", f"qlearning,{cm.TILE_AUTO},trivial"]) == 0
    data = json.loads((tmp_path / "results.json").read_text())
    (run,) = data["runs"]
    assert cm.TILE_AUTO in run["modes"]["preloaded"] and cm.TILE_AUTO in run["errors"]["online"]
    assert f"| {cm.TILE_AUTO} (labels) |" in (tmp_path / "compare.md").read_text()
