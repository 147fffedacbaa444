"""benchmarks/compare_methods.py --quick: the comparison's tables, check and ROC figure (issue 14)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("compare_methods", ROOT / "benchmarks" / "compare_methods.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quick_comparison(tmp_path, capsys):
    cm = _module()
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


def test_runs_per_scenario_and_two_workers_keep_the_order(tmp_path, monkeypatch):
    """scitos-room-v1 has its own run (random, 5000 + 5000: pairs leaves it without collisions); with two
    workers the longest jobs go first and the results come back in the scenarios' order."""
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))  # the workers find one() by its module name
    cm = importlib.import_module("compare_methods")
    assert cm.run_of("scitos-room-v1") == ("random", 5000, 5000) and cm.run_of("l-arena-v1") == cm.DEFAULT_RUN
    assert cm.main(["--out", str(tmp_path), "--jobs", "2", "--seeds", "1", "--steps", "120", "--train-steps", "120",
                    "--scenarios", "khepera-triangle-v1,scitos-room-v1", "--methods", "reversibility,trivial"]) == 0
    data = json.loads((tmp_path / "results.json").read_text())
    assert [(r["scenario"], r["pattern"], r["steps"]) for r in data["runs"]] == [
        ("khepera-triangle-v1", "pairs", 120), ("scitos-room-v1", "random", 120)]
    assert "scitos-room-v1 — preloaded (collision rate 0.000; random, 120 + 120 steps)" in (tmp_path / "compare.md").read_text()
