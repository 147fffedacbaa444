"""Every real sample bag: inspect gives a verdict; learn and identify-pairs make a model or say
in one line, in terms of the data, why not (issue 16)."""

from __future__ import annotations

import json

import pytest

WITH_ODOMETRY = ["aces3_utaustin_300s_db3", "fuse_turtlebot3_gazebo.bag"]
SCAN_ONLY = ["ccny_laser_scan_matcher_demo_ros1.bag", "leg_tracker_positive_2.bag"]


def _one_line(code: int, err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 1 and len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.mark.slow
@pytest.mark.parametrize("name", WITH_ODOMETRY)
def test_bags_with_scan_and_odometry(cli, real_data, tmp_path, name):
    bag = str(real_data / name)
    code, out, err = cli("inspect", bag, "--json")
    assert code == 0, err
    log = json.loads(out)["logs"][0]
    steps, v = log["steps"], log["verdict"]
    assert steps["segmented"] and steps["count"] >= 30 and steps["collision_labels"]
    assert v["learnable"] is False and v["line"].startswith(f"too few to learn: 0 reversals in {steps['count']} steps")
    code, out, _ = cli("inspect", bag)
    assert "verdict: too few to learn: 0 reversals in" in " ".join(out.split())
    line = _one_line(*cli("learn", bag, "-o", str(tmp_path / "m.rmodel"))[::2])
    assert f"cannot learn: 0 reversals in {steps['count']} steps" in line and "pairs pattern" in line
    assert not (tmp_path / "m.rmodel").exists()
    line = _one_line(*cli("identify-pairs", bag, "-o", str(tmp_path / "pairs"))[::2])
    assert f"in {steps['count']} steps" in line and "arcs" in line


@pytest.mark.parametrize("name", SCAN_ONLY)
def test_bags_without_motion_topics_get_a_verdict(cli, real_data, name):
    code, out, err = cli("inspect", str(real_data / name), "--json")
    assert code == 0, err
    v = json.loads(out)["logs"][0]["verdict"]
    assert not v["learnable"] and v["line"].startswith("cannot learn: no steps (") and "odometry or cmd_vel" in v["line"]


@pytest.mark.slow
def test_evaluate_on_a_real_bag_with_derived_labels(cli, real_data):
    """The TurtleBot3 bag has /cmd_vel and /odom: scored on stall labels, the source stated."""
    code, out, err = cli("evaluate", str(real_data / "fuse_turtlebot3_gazebo.bag"), "--json", "--methods", "reversibility,trivial")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["collision_labels"].startswith("stall: commanded /cmd_vel vs achieved /odom")
    assert summary["steps"] >= 30 and summary["methods"]["trivial"]["mean_rate"] is not None


def test_evaluate_without_a_label_source_says_why(cli, real_data):
    """The ACES3 bag has odometry but no bumper and no /cmd_vel: no label can be derived, and the
    one error line says so in terms of the data."""
    line = _one_line(*cli("evaluate", str(real_data / "aces3_utaustin_300s_db3"))[::2])
    assert "no collision labels (0 of 160 steps known" in line
    assert "no bumper/hazard topic, and no cmd_vel" in line
