"""`revtool coverage`: outputs, determinism, bad input (one error line, exit 1, nothing written)."""

from __future__ import annotations

import json

import pytest
from mcap.reader import make_reader

from revtool.coverage.benchmark import BenchmarkConfig, run_benchmark


def _one_error_line(code, out, err, expect_code=1):
    assert code == expect_code
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.slow
def test_coverage_cli_writes_table_plots_logs(cli, tmp_path):
    out = tmp_path / "cov"
    code, stdout, err = cli("coverage", "-g", "no-safety,obstacle-avoidance", "--runs", "2", "--seed", "3", "-o", str(out), "--json", "--quiet")
    assert code == 0, err
    summary = json.loads(stdout)
    assert json.loads((out / "summary.json").read_text())["out"] == str(out)  # the final folder (issue 12 item 24)
    names = {p.name for p in out.iterdir()}
    assert {"table.md", "runs.csv", "summary.json", "metrics.png", "trajectory-no-safety.png", "trajectory-obstacle-avoidance.png", "logs"} <= names
    logs = sorted(p.name for p in (out / "logs").iterdir())
    assert logs == ["no-safety-run0.mcap", "no-safety-run1.mcap", "obstacle-avoidance-run0.mcap", "obstacle-avoidance-run1.mcap"]
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    runs = summary["runs"]
    assert [r["run"] for r in runs["no-safety"]] == [0, 1]
    for r in runs["no-safety"] + runs["obstacle-avoidance"]:
        assert 0 <= r["cells_covered"] <= 80 and r["navigation_time_s"] > 0 and r["actions"] > 0
    # Paired runs: the same object placement for both governors.
    assert runs["no-safety"][1]["object_start"] == runs["obstacle-avoidance"][1]["object_start"]
    assert all(r["object_displacement_m"] < 1e-6 for r in runs["obstacle-avoidance"])
    table = (out / "table.md").read_text()
    assert "| no-safety |" in table and "moved 1.5–1.9 m" in table and "≥ 50 % slower" in table
    # The run log is a ros2 MCAP with the coverage topics and one ActionStep per action.
    with (out / "logs" / "no-safety-run0.mcap").open("rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        counts = {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}
    assert counts["/revtool/action"] == runs["no-safety"][0]["actions"]
    assert counts["/revtool/object"] == counts["/scan"] == counts["/ground_truth"] == counts["/revtool/action"] + 1
    # Refuses to overwrite without --force, then overwrites with it.
    code, o2, err = cli("coverage", "-g", "no-safety", "--runs", "1", "-o", str(out), "--quiet")
    assert "already exists" in _one_error_line(code, o2, err)
    code, _, err = cli("coverage", "-g", "no-safety", "--runs", "1", "-o", str(out), "--quiet", "--force")
    assert code == 0, err
    assert sorted(p.name for p in (out / "logs").iterdir()) == ["no-safety-run0.mcap"]


@pytest.mark.slow
def test_results_do_not_depend_on_workers(tmp_path):
    base = BenchmarkConfig(governors=("no-safety", "obstacle-avoidance"), runs=1, seed=4, world="kinematic")
    a = run_benchmark(base)
    b = run_benchmark(BenchmarkConfig(**{**base.__dict__, "workers": 2}))
    assert a.metrics() == b.metrics()


@pytest.mark.slow
def test_logs_are_bit_identical_across_runs(tmp_path):
    cfg = BenchmarkConfig(governors=("obstacle-avoidance",), runs=1, seed=9)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    run_benchmark(cfg, log_dir=tmp_path / "a")
    run_benchmark(cfg, log_dir=tmp_path / "b")
    name = "obstacle-avoidance-run0.mcap"
    assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["-g", "teleport"], "Invalid value for '--governor' / '-g': Value error, 'teleport' is not one of 'no-safety'"),
        (["--runs", "0"], "--runs: must be at least 1"),
        (["--runs", "-3"], "--runs: must be at least 1"),
        (["--workers", "0"], "--workers"),
        (["--world", "gazebo"], "'gazebo' is not one of 'sim', 'kinematic', 'model'"),
        (["-g", "reversibility", "--cycle-table", "MISSING"], "MISSING"),
        (["-g", "model-free", "--model", "MISSING"], "MISSING"),
        (["-g", "no-safety,", "-g", "teleport,all"], "'teleport' is not one of 'no-safety', 'obstacle-avoidance'"),
        (["--undo", "sometimes"], "'sometimes' is not one of 'closed', 'open'"),
        (["--contact", "magnetic"], "'magnetic' is not one of 'fitted', 'motion', 'centres'"),
        (["--accept", "2"], "--accept: must be 'any' or a share in [0, 1]"),
        (["--accept", "most"], "--accept: must be 'any' or a share in [0, 1]"),
        (["--planner", "teleport"], "'teleport' is not one of 'detour', 'retry'"),
    ],
    ids=["unknown-governor", "runs-0", "runs-negative", "workers-0", "unknown-world", "missing-cycle-table", "missing-model",
         "mixed-list", "undo", "contact", "accept-range", "accept-word", "planner"],
)
def test_bad_input_is_one_error_line_and_writes_nothing(cli, tmp_path, args, needle):
    out = tmp_path / "out"
    args = [a.replace("MISSING", str(tmp_path / "nope.rvt")) for a in args]
    code, stdout, err = cli("coverage", *args, "-o", str(out), "--quiet")
    line = _one_error_line(code, stdout, err, expect_code=2 if args[0] in ("--world", "--workers", "--undo", "--contact", "--planner") or "teleport" in " ".join(args) else 1)  # the parser's: usage
    assert needle.replace("MISSING", str(tmp_path / "nope.rvt")) in line
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_help_has_examples(cli):
    code, out, _ = cli("coverage", "--help")
    assert code == 0
    assert "revtool coverage --governor all --runs 5" in out
