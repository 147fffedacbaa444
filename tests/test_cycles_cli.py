"""`revtool cycles`: build, --check, --rules queries; bad input is one error line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from revtool.rmm import CycleTable


def one_error(code: int, err: str, expected_code: int = 1) -> str:
    assert code == expected_code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def table_path(tmp_path_factory):
    from conftest import run_cli

    path = tmp_path_factory.mktemp("cycles") / "c4.rvt"
    code, out, err = run_cli("cycles", "--max-depth", "4", "-o", str(path), "--json", "--quiet")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["scenario"] == "coverage-room-v1" and summary["max_len"] == 4
    assert summary["points"] > 1000 and 0 < summary["with_cycle"] < summary["points"]
    assert set(summary["per_action"]) == {"f", "F", "b", "B"}  # rotations never move the object
    return path


@pytest.mark.slow
def test_build_writes_a_loadable_table(table_path):
    t = CycleTable.load(table_path, scenario="coverage-room-v1", grid=0.03)
    assert t.max_len == 4 and np.all(t.length <= 4)
    assert t.manifest["outcome_model"]["source"] == "nominal"


@pytest.mark.slow
def test_build_is_deterministic(table_path, tmp_path, cli):
    again = tmp_path / "again.rvt"
    code, _, err = cli("cycles", "--max-depth", "4", "-o", str(again), "--workers", "2", "--quiet")
    assert code == 0, err
    assert again.read_bytes() == table_path.read_bytes()


def test_refuses_to_overwrite(table_path, cli):
    before = table_path.read_bytes()
    code, _, err = cli("cycles", "--max-depth", "2", "-o", str(table_path))
    assert "already exists" in one_error(code, err)
    assert table_path.read_bytes() == before


def test_check_replays_and_rejects_another_grid_or_scenario(table_path, tmp_path, cli):
    code, out, err = cli("cycles", "--check", str(table_path), "--json")
    assert code == 0, err
    assert json.loads(out)["mismatches"] == 0
    code, _, err = cli("cycles", "--check", str(table_path), "--grid", "0.05")
    assert "0.03 m grid, not 0.05 m" in one_error(code, err)
    # A table built for another scenario (its manifest says so) is rejected.
    t = CycleTable.load(table_path)
    t.manifest["scenario"] = "other-room-v1"
    other = t.save(tmp_path / "other.rvt")
    code, _, err = cli("cycles", "--check", str(other))
    assert "built for scenario 'other-room-v1', not 'coverage-room-v1'" in one_error(code, err)


def test_query_through_a_rules_file(table_path, tmp_path, cli):
    rules = tmp_path / "rules.toml"
    rules.write_text(f'sub_module = "rmm"\n[rmm]\ntable = "{table_path}"\n')
    code, out, err = cli("cycles", "--rules", str(rules), "--state", "3,3,0,3.42,3.27", "--action", "f", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["allowed"] is True and "rmm:" in d["reason"]
    code, out, err = cli("cycles", "--rules", str(rules), "--state", "0.8,3,3.14159,0.35,3", "--action", "F")
    assert code == 0 and out.startswith("F: denied")
    code, _, err = cli("cycles", "--rules", str(rules), "--state", "30,3,0,3.42,3.3", "--action", "f")
    assert "outside the RMM grid" in one_error(code, err)


@pytest.mark.parametrize(
    "text,match",
    [
        ('sub_module = "rmm"\n[[rule]]\naction = "X"\ndecision = "deny"\n', "line 3: unknown action 'X'"),
        ('sub_module = "rmm"\n[[rule]]\nwhen = [{channel = "sonar", above = 1}]\ndecision = "deny"\n',
         "line 3: unknown channel 'sonar'"),
        ('sub_module = "rmm"\n[[rule]]\nwhen = [{near_wall = true}]\ndecision = "deny"\n',
         "line 3: unknown predicate 'near_wall'"),
    ],
    ids=["action", "channel", "predicate"],
)
def test_bad_rules_file_is_one_error_line(tmp_path, cli, text, match):
    rules = tmp_path / "rules.toml"
    rules.write_text(text)
    code, _, err = cli("cycles", "--rules", str(rules), "--state", "3,3,0,5,5", "--action", "F")
    assert match in one_error(code, err)


def test_usage_errors(cli, tmp_path):
    code, _, err = cli("cycles")
    assert "exactly one of" in one_error(code, err, 2)
    code, _, err = cli("cycles", "-o", str(tmp_path / "x.rvt"), "--state", "1,2,3,4,5")
    assert "--state and --action go with --rules" in one_error(code, err, 2)
    code, _, err = cli("cycles", "--rules", str(tmp_path / "r.toml"), "--state", "1,2", "--action", "F")
    assert "five numbers" in one_error(code, err, 2)
    assert not (tmp_path / "x.rvt").exists()


def test_log_without_object_positions(tmp_path, cli):
    from logfactory import write_log

    rng = np.random.default_rng(0)
    acts = ["f", "F", "b", "B", "L", "R"]
    aset = {"f": (0.15, 0.0), "F": (0.6, 0.0), "b": (-0.15, 0.0), "B": (-0.6, 0.0), "L": (0.0, 1.0471975511965976),
            "R": (0.0, -1.0471975511965976)}
    labels = [acts[i] for i in rng.integers(0, 6, 12)]
    log = write_log(tmp_path / "acq.mcap", rng.uniform(1, 2, (13, 4)), labels, action_set=aset,
                    scenario="coverage-room-v1", pattern="random")
    out = tmp_path / "t.rvt"
    code, _, err = cli("cycles", "--log", str(log), "-o", str(out), "--quiet")
    msg = one_error(code, err)
    assert "acq.mcap" in msg and "/revtool/object" in msg
    assert not out.exists()


def test_help_has_examples(cli):
    code, out, _ = cli("cycles", "--help")
    assert code == 0 and "revtool cycles -o cycles.rvt" in out


@pytest.mark.slow
def test_log_with_ground_truth_builds_the_outcome_model(tmp_path, cli):
    from pathlib import Path

    log = Path(__file__).resolve().parents[1] / "datasets" / "logs" / "coverage-room-v1-random-s1.mcap"
    out = tmp_path / "from-log.rvt"
    code, stdout, err = cli("cycles", "--log", str(log), "--max-depth", "4", "-o", str(out), "--json", "--quiet")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["outcome_model"] != "nominal" and summary["points"] > 1000
    assert CycleTable.load(out, scenario="coverage-room-v1", grid=0.03)
