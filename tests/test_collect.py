"""`revtool collect` and the logs it writes (docs/design.md, 'Data contract'; issue 3)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim_logger import run

ROOT = Path(__file__).resolve().parents[1]
K = "khepera-triangle-v1"


def sha(p: Path) -> str:
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def one_error_line(err: str) -> None:
    assert err.startswith("error: "), err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


@pytest.fixture(scope="module")
def khepera_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("log") / "k.mcap"
    run(K, "pairs", 300, 1, path)
    return path


def test_log_opens_with_rosbags_anyreader(khepera_log):
    from rosbags.highlevel import AnyReader

    with AnyReader([khepera_log]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {
            "/revtool/run": "std_msgs/msg/String",
            "/scan": "sensor_msgs/msg/LaserScan",
            "/revtool/action": "revtool_msgs/msg/ActionStep",
            "/odom": "nav_msgs/msg/Odometry",
            "/ground_truth": "nav_msgs/msg/Odometry",
            "/cmd_vel": "geometry_msgs/msg/Twist",
            "/tf": "tf2_msgs/msg/TFMessage",
            "/tf_static": "tf2_msgs/msg/TFMessage",
        }
        counts: dict[str, int] = {}
        steps = []
        scans = {}
        for conn, t, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/revtool/action":
                steps.append(reader.deserialize(raw, conn.msgtype))
            elif conn.topic == "/scan":
                scans[t] = reader.deserialize(raw, conn.msgtype)
    assert counts["/scan"] == 301 and counts["/revtool/action"] == 300 and counts["/revtool/run"] == counts["/tf_static"] == 1
    assert [s.step for s in steps] == list(range(300))
    assert any(s.collision for s in steps) and not all(s.collision for s in steps)
    for s in steps:  # state_before / state_after are the scans at the step's boundaries
        t0 = s.start.sec * 10**9 + s.start.nanosec
        t1 = s.header.stamp.sec * 10**9 + s.header.stamp.nanosec
        assert t0 in scans and t1 in scans and t1 > t0
    assert len(next(iter(scans.values())).ranges) == 8


def test_log_opens_with_the_mcap_reader(khepera_log):
    from mcap.reader import make_reader

    with khepera_log.open("rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        action_schema = next(s for s in summary.schemas.values() if s.name == "revtool_msgs/msg/ActionStep")
        assert b"bool collision" in action_schema.data
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    info = json.loads(meta["revtool"]["run_info"])
    assert info["format"] == "revtool-run" and info["scenario"] == K and info["seed"] == 1
    assert info["reverse"] == {"F": "B", "B": "F", "L": "R", "R": "L"}
    assert info["state"]["scale"] == 1000.0 and len(info["state"]["channels"]) == 8
    assert info["reward"] == "appB" and {"appA", "appB"} <= set(info["reward_definitions"])


def test_coverage_log_has_the_object_topic(tmp_path):
    from rosbags.highlevel import AnyReader

    path = tmp_path / "c.mcap"
    s = run("coverage-room-v1", "random", 20, 1, path)
    with AnyReader([path]) as reader:
        n = sum(1 for c, _, _ in reader.messages() if c.topic == "/revtool/object")
    assert n == 21 and s.scan_beams == 421


def test_inspect_shows_steps_actions_collisions(cli, khepera_log):
    code, out, err = cli("inspect", str(khepera_log), "--json")
    assert code == 0, err
    steps = json.loads(out)["logs"][0]["steps"]
    assert steps["count"] == 300
    assert sum(steps["actions"].values()) == 300 and set(steps["actions"]) == {"F", "B", "L", "R"}
    assert steps["collisions"] > 0


SCRIPT = "import sys; from sim_logger import run; print(run('{sid}', 'pairs', 150, {seed}, sys.argv[1]).sha256)"


@pytest.mark.slow
@pytest.mark.parametrize("sid", ["khepera-triangle-v1", "coverage-room-v1"])
def test_same_seed_same_bytes_across_processes(tmp_path, sid):
    def child(seed: int, name: str) -> str:
        out = subprocess.run([sys.executable, "-c", SCRIPT.format(sid=sid, seed=seed), str(tmp_path / name)],
                             capture_output=True, text=True, check=True, cwd=tmp_path)
        return out.stdout.strip()

    a, b, c = child(4, "a.mcap"), child(4, "b.mcap"), child(5, "c.mcap")
    assert a == b == sha(tmp_path / "a.mcap") == sha(tmp_path / "b.mcap")
    assert c != a
    # ... and the same as in this process.
    assert run(sid, "pairs", 150, 4, tmp_path / "d.mcap").sha256 == a


def test_collect_single_file_json_summary(cli, tmp_path):
    out = tmp_path / "k.mcap"
    code, stdout, err = cli("collect", "--scenario", K, "--pattern", "pairs", "--steps", "120", "--seed", "3",
                            "-o", str(out), "--json", "--quiet")
    assert code == 0, err
    s = json.loads(stdout)
    assert s["files"] == [str(out)] and s["steps"] == 120 and s["runs"] == 1
    assert 0 < s["collisions"] < 120 and s["seconds"] > 0
    assert s["per_run"][0]["sha256"] == sha(out)
    assert not list(tmp_path.glob("*.part"))


def test_collect_runs_into_a_directory_with_seed_per_run(cli, tmp_path):
    code, stdout, err = cli("collect", "--scenario", K, "--steps", "50", "--seed", "7", "--runs", "3",
                            "-o", str(tmp_path / "runs"), "--json", "--quiet")
    assert code == 0, err
    names = sorted(p.name for p in (tmp_path / "runs").iterdir())
    # the runs, the Foxglove layout for them, and the mark listing them as revtool's own (a
    # foreign file of a run's name is never replaced)
    assert names == [".revtool-output.json", "foxglove-layout.json", f"{K}-pairs-s7.mcap", f"{K}-pairs-s8.mcap",
                     f"{K}-pairs-s9.mcap"]
    s = json.loads(stdout)
    assert [r["seed"] for r in s["per_run"]] == [7, 8, 9] and s["steps"] == 150
    assert sha(tmp_path / "runs" / f"{K}-pairs-s8.mcap") == run(K, "pairs", 50, 8, tmp_path / "x.mcap").sha256


def test_collect_refuses_to_overwrite_without_force(cli, tmp_path):
    out = tmp_path / "k.mcap"
    assert cli("collect", "--scenario", K, "--steps", "30", "-o", str(out), "-q")[0] == 0
    before = sha(out)
    code, _, err = cli("collect", "--scenario", K, "--steps", "30", "--seed", "9", "-o", str(out), "-q")
    assert code == 1
    one_error_line(err)
    assert "--force" in err and sha(out) == before
    code, _, err = cli("collect", "--scenario", K, "--steps", "30", "--seed", "9", "-o", str(out), "-q", "--force")
    assert code == 0, err
    assert sha(out) != before


@pytest.mark.slow
def test_two_workers_give_the_same_files_as_one(cli, tmp_path):
    for w in ("1", "2"):
        code, _, err = cli("collect", "--scenario", K, "--steps", "200", "--runs", "2", "--workers", w,
                           "-o", str(tmp_path / w), "-q")
        assert code == 0, err
    for name in (f"{K}-pairs-s0.mcap", f"{K}-pairs-s1.mcap"):
        assert sha(tmp_path / "1" / name) == sha(tmp_path / "2" / name)


@pytest.mark.slow
def test_dask_executor_on_a_local_cluster_gives_the_same_files(cli, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    code, _, err = cli("collect", "--scenario", K, "--steps", "100", "--runs", "2", "-o", str(tmp_path / "local"), "-q")
    assert code == 0, err
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as lc:
        code, stdout, err = cli("collect", "--scenario", K, "--steps", "100", "--runs", "2", "--executor", "dask",
                                "--scheduler", lc.scheduler_address, "-o", str(tmp_path / "dask"), "-q", "--json")
    assert code == 0, err
    assert json.loads(stdout)["executor"] == "dask"
    for name in (f"{K}-pairs-s0.mcap", f"{K}-pairs-s1.mcap"):
        assert sha(tmp_path / "local" / name) == sha(tmp_path / "dask" / name)


def test_recipe_with_two_parts(cli, tmp_path):
    code, stdout, err = cli("collect", "--recipe", "appB-test3-preload", "--steps", "20", "-o", str(tmp_path), "-q",
                            "--json")
    assert code == 0, err
    names = sorted(Path(f).name for f in json.loads(stdout)["files"])
    assert names == ["test-scitos-box-v1-pairs-s2.mcap", "train-scitos-box-v1-pairs-s1.mcap"]
    code, out, _ = cli("inspect", str(tmp_path / names[0]), "--json")
    noise = json.loads(out)["logs"][0]["run_info"]["noise"]
    assert noise["range_std"] == 0.01  # the noisier "real" run


def test_all_recipes_plan_as_the_thesis_experiments(tmp_path):
    from revtool.app.collect import available_recipes, plan_jobs

    assert set(available_recipes()) >= {"fig4.4-khepera-pairs", "fig4.5-scitos-pairs", "fig4.7-scitos-continuous",
                                         "appB-test3-preload", "coverage-acquisition"}

    def plan(name):
        return plan_jobs(tmp_path, scenario=None, pattern="pairs", steps=None, seed=None, runs=None, recipe=name,
                         model=None)

    assert [(j.scenario, j.pattern, j.steps) for j in plan("fig4.4-khepera-pairs")] == [(K, "pairs", 5200)]
    assert [(j.scenario, j.pattern, j.steps) for j in plan("fig4.5-scitos-pairs")] == [("scitos-box-v1", "pairs", 5200)]
    (cont,) = plan("fig4.7-scitos-continuous")
    assert cont.pattern == "continuous" and cont.steps >= 10_000 and cont.scenario == "scitos-room-v1"
    (cov,) = plan("coverage-acquisition")
    assert cov.pattern == "random" and cov.scenario == "coverage-room-v1"
    # A recipe is also accepted as a path.
    path = ROOT / "datasets" / "recipes" / "fig4.4-khepera-pairs.toml"
    assert plan(str(path))[0].steps == 5200


def test_reference_log_is_reproducible(tmp_path):
    """datasets/logs were written by this simulator: the same call gives the same bytes."""
    ref = ROOT / "datasets" / "logs" / f"{K}-pairs-s1.mcap"
    assert run(K, "pairs", 1500, 1, tmp_path / "k.mcap").sha256 == sha(ref)


def test_reference_logs_are_small_and_valid():
    from mcap.reader import make_reader

    logs = sorted((ROOT / "datasets" / "logs").glob("*.mcap"))
    assert len(logs) >= 3
    for p in logs:
        assert p.stat().st_size < 1_000_000, p
        with p.open("rb") as f:
            assert make_reader(f).get_header().profile == "ros2"


BAD = [
    (["--scenario", "no-such-v1", "--steps", "10"], 2, "'no-such-v1' is not one of 'coverage-room-v1'"),
    (["--scenario", K, "--pattern", "zigzag", "--steps", "10"], 2, "'zigzag' is not one of 'pairs', 'model-pairs', 'continuous', 'random'"),
    (["--scenario", K, "--steps", "0"], 2, "--steps"),
    (["--scenario", K, "--steps", "-5"], 2, "--steps"),
    (["--scenario", K], 2, "--steps"),
    (["--steps", "10"], 2, "--scenario"),
    (["--scenario", K, "--steps", "10", "--runs", "0"], 2, "--runs"),
    (["--scenario", K, "--steps", "10", "--workers", "0"], 2, "--workers"),
    (["--scenario", K, "--steps", "10", "--pattern", "model-pairs"], 2, "--model"),
    (["--scenario", K, "--steps", "10", "--executor", "spark"], 2, "--executor"),
    (["--scenario", K, "--steps", "10", "--executor", "dask"], 2, "--scheduler"),
    (["--recipe", "no-such-recipe"], 2, "'no-such-recipe' is not one of 'appB-test3-preload'"),
    (["--steps", "abc", "--scenario", K], 2, "steps"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("args", "code", "needle"), BAD, ids=[" ".join(a[0]) for a in BAD])
def test_bad_input_is_one_error_line(cli, tmp_path, args, code, needle):
    out = tmp_path / "out"
    got, _, err = cli("collect", *args, "-o", str(out / "x.mcap"), "-q")
    assert got == code, err
    one_error_line(err)
    assert needle in err
    assert not out.exists()


def test_unwritable_output_and_malformed_scenario_file(cli, tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    code, _, err = cli("collect", "--scenario", K, "--steps", "10", "-o", str(blocker / "k.mcap"), "-q")
    assert code == 1
    one_error_line(err)
    assert str(blocker) in err
    bad = tmp_path / "room.toml"
    text = (ROOT / "sim_logger" / "scenarios" / f"{K}.toml").read_text().replace("mass = 0.08", "mass = -1")
    bad.write_text(text)
    code, _, err = cli("collect", "--scenario", str(bad), "--steps", "10", "-o", str(tmp_path / "o.mcap"), "-q")
    assert code == 1
    one_error_line(err)
    assert "robot.mass" in err and str(bad) in err
    assert not (tmp_path / "o.mcap").exists()


@pytest.mark.slow
def test_sigterm_keeps_completed_runs_and_leaves_no_partial_file(tmp_path):
    from mcap.reader import make_reader

    out = tmp_path / "runs"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-c", "from revtool.cli import main; main()", "collect", "--scenario", K, "--steps", "2500", "--runs", "20",
         "-o", str(out), "-q"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(out.glob("*.mcap")):
        time.sleep(0.05)
    time.sleep(0.2)  # the next run is under way
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines() == ["error: interrupted"], err
    done = sorted(out.glob("*.mcap"))
    assert 1 <= len(done) < 20
    assert not list(out.glob("*.part"))
    for p in done:  # every file at a final path is complete
        with p.open("rb") as f:
            assert make_reader(f).get_summary().statistics.message_count > 2500


def test_model_pairs_pattern_from_a_model_file(cli, tmp_path):
    import numpy as np

    from revtool.files import modelfile

    model = tmp_path / "m.revmodel"
    manifest = {"actions": {"actions": [{"name": n, "vec": [0.0, 0.0]} for n in "FBLR"],
                            "reverse": {"F": "B", "B": "F", "L": "R", "R": "L"}}}
    modelfile.save(model, "reversibility", manifest, {"a_fwd": np.array([0, 0, 1], dtype=np.int64)})
    out = tmp_path / "mp.mcap"
    code, _, err = cli("collect", "--scenario", K, "--pattern", "model-pairs", "--model", str(model), "--steps", "60",
                       "-o", str(out), "-q")
    assert code == 0, err
    code, stdout, _ = cli("inspect", str(out), "--json")
    info = json.loads(stdout)["logs"][0]
    assert info["run_info"]["pattern"] == "model-pairs" and info["run_info"]["model"]["sha256"] == sha(model)
    assert info["steps"]["actions"]["F"] + info["steps"]["actions"]["B"] >= 40  # forward F/B and their reverses
