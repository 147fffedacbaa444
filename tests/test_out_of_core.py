"""Logs larger than memory (issue 31 item 2): ``learn`` / ``evaluate --memory-map`` keep the step
table's states memory-mapped in a scratch folder beside the output, with the same result as
in memory; a set of logs too large for the free memory is refused before any work, with the
estimated size, the free memory and the option to use (``REVTOOL_MEMORY_AVAILABLE_MB`` /
``REVTOOL_SCRATCH_AVAILABLE_MB`` stand in for the machine's figures)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from revtool.core.errors import RevtoolError, StepTableError, UsageError
from revtool.core.scratch import DISK_ENV, MEMORY_ENV, SCRATCH_PREFIX, available_memory, scratch_folder
from revtool.logs import read_steps
from revtool.logs.footprint import FILE_RATIO, Footprint, LogSize, check_fits, check_logs, estimate
from revtool.logs.statestore import StateStore

REVTOOL = Path(sys.executable).with_name("revtool")
STEPS = 300


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> list[Path]:
    """Three simulator logs of 300 steps (khepera-triangle-v1, pattern pairs, seeds 1-3)."""
    import sim_logger

    d = tmp_path_factory.mktemp("ooc")
    paths = [d / f"k{seed}.mcap" for seed in (1, 2, 3)]
    for seed, p in enumerate(paths, 1):
        sim_logger.run("khepera-triangle-v1", "pairs", STEPS, seed, p)
    return paths


def _scratch_left(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.name.startswith(SCRATCH_PREFIX))


def _fields(table) -> dict:
    return {k: getattr(table, k) for k in ("state_before", "state_after", "action_id", "action_vec", "collision",
                                           "collision_known", "t", "episode", "reward", "completed")}


# -- the reading layer ------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 3])
def test_read_steps_with_scratch_gives_the_same_table_memory_mapped(logs, tmp_path, n):
    plain = read_steps(logs[:n])
    mapped = read_steps(logs[:n], scratch=tmp_path)
    for key, value in _fields(plain).items():
        assert np.array_equal(value, _fields(mapped)[key], equal_nan=True), key
    assert mapped.channels == plain.channels and mapped.sources == plain.sources
    for arr in (mapped.state_before, mapped.state_after):
        assert isinstance(arr.base, np.memmap) and not arr.flags.writeable  # on disk, read-only
    steps = [p for p in tmp_path.iterdir()]
    assert len(steps) == 1 and sorted(f.name for f in steps[0].iterdir()) == ["state_after.f64", "state_before.f64"]
    assert (steps[0] / "state_before.f64").stat().st_size == plain.state_before.nbytes


def test_state_store_refuses_another_width_naming_the_log(tmp_path):
    store = StateStore(tmp_path)
    store.add(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(StepTableError, match="different state channels: 3 vs 4"):
        store.add(np.zeros((2, 4)), np.zeros((2, 4)))
    store.close()


def test_scratch_folder_is_removed_on_error(tmp_path):
    with pytest.raises(ValueError), scratch_folder(tmp_path) as s:
        (s / "x").write_bytes(b"1")
        raise ValueError
    assert list(tmp_path.iterdir()) == []


# -- the estimate -----------------------------------------------------------------------------


def test_estimate_counts_steps_and_channels_from_the_index(logs, tmp_path):
    from revtool.logs import TopicMap

    fp = estimate(logs)
    table = read_steps(logs)
    assert fp.steps == len(table) == 3 * STEPS and fp.channels == table.n_channels == 8
    assert fp.state_bytes == table.state_before.nbytes + table.state_after.nbytes
    assert estimate(logs[:1], TopicMap(channels="0,2,4")).channels == 3
    bad = tmp_path / "bad.mcap"
    bad.write_text("not a log")
    fp = estimate([logs[0], bad])  # reading it says what is wrong: the estimate leaves it out
    assert fp.skipped == (str(bad),) and fp.steps == STEPS


def test_check_fits_names_the_size_the_free_memory_and_the_option(monkeypatch):
    fleet = Footprint(tuple(LogSize(f"r{i}.mcap", 10**5, 10**5, 421) for i in range(100)))
    monkeypatch.setenv(MEMORY_ENV, "24000")
    with pytest.raises(UsageError) as e:
        check_fits(fleet, memory_map=False)
    msg = str(e.value)
    assert "127.0 GiB in memory" in msg and "23.4 GiB free (REVTOOL_MEMORY_AVAILABLE_MB)" in msg and "--memory-map" in msg
    assert check_fits(fleet, memory_map=True)["memory_needed"] < 24000 << 20
    one = Footprint((LogSize("big.mcap", 10**7, 10**7, 421),))  # one log's read does not fit either way
    with pytest.raises(RevtoolError, match="even with --memory-map") as e:
        check_fits(one, memory_map=False)
    assert not isinstance(e.value, UsageError)


def test_memory_figure_override_is_checked(monkeypatch):
    monkeypatch.setenv(MEMORY_ENV, "lots")
    with pytest.raises(RevtoolError, match="REVTOOL_MEMORY_AVAILABLE_MB='lots'"):
        available_memory()
    monkeypatch.delenv(MEMORY_ENV)
    _, source = available_memory()
    assert source in ("MemAvailable", "the cgroup's memory.max", "unknown")


def test_small_logs_are_not_estimated_in_memory(logs, monkeypatch):
    size = sum(p.stat().st_size for p in logs)
    monkeypatch.setenv(MEMORY_ENV, str(FILE_RATIO * size / (1 << 20) + 1))
    assert check_logs(logs, memory_map=False) is None  # far below the free memory: not even opened
    monkeypatch.setenv(MEMORY_ENV, str(FILE_RATIO * size / (1 << 20) - 1))
    assert check_logs(logs, memory_map=False)["steps"] == 3 * STEPS


# -- learn ------------------------------------------------------------------------------------


def test_learn_memory_map_writes_the_same_model_file(cli, logs, tmp_path):
    plain, mapped = tmp_path / "plain.rmodel", tmp_path / "out" / "mapped.rmodel"
    code, out_plain, err = cli("learn", *map(str, logs), "-o", str(plain), "--json", "-q")
    assert code == 0, err
    code, out_mapped, err = cli("learn", *map(str, logs), "-o", str(mapped), "--memory-map", "--json", "-q")
    assert code == 0, err
    assert plain.read_bytes() == mapped.read_bytes()
    a, b = json.loads(out_plain), json.loads(out_mapped)
    assert a.pop("output") != b.pop("output") and a == b
    assert _scratch_left(tmp_path) == [] and sorted(p.name for p in mapped.parent.iterdir()) == ["mapped.rmodel"]


def test_learn_refuses_logs_too_large_for_memory_before_any_work(cli, logs, tmp_path, monkeypatch):
    out = tmp_path / "m.rmodel"
    # in memory: table 259 KB + its copy while joining 115 KB; memory-mapped: 144 KB per-step arrays + one read 58 KB
    monkeypatch.setenv(MEMORY_ENV, "0.3")
    code, _, err = cli("learn", *map(str, logs), "-o", str(out))
    assert code == 2, err
    [line] = [x for x in err.splitlines() if x.startswith("error:")]
    assert "needs about 0.4 MiB in memory" in line and "0.3 MiB free (REVTOOL_MEMORY_AVAILABLE_MB)" in line
    assert "give --memory-map" in line and f"{3 * STEPS} steps x 8 channels" in line
    assert list(tmp_path.iterdir()) == []  # nothing written
    code, _, err = cli("learn", *map(str, logs), "-o", str(out), "--memory-map", "-q")
    assert code == 0, err  # the same figure: memory-mapped, it fits
    out.unlink()
    monkeypatch.setenv(MEMORY_ENV, "0.1")
    code, _, err = cli("learn", *map(str, logs), "-o", str(out), "--memory-map")
    assert code == 1 and "error: these logs need about 0.2 MiB of memory even with --memory-map" in err, err
    monkeypatch.delenv(MEMORY_ENV)
    monkeypatch.setenv(DISK_ENV, "0.05")
    code, _, err = cli("learn", *map(str, logs), "-o", str(out), "--memory-map")
    assert code == 1 and f"of disk in {tmp_path}" in err and "0.1 MiB" in err and DISK_ENV in err, err
    assert list(tmp_path.iterdir()) == []


def test_learn_memory_map_leaves_no_scratch_after_an_error(cli, logs, tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_text("not a log")
    code, _, err = cli("learn", str(logs[0]), str(bad), "-o", str(tmp_path / "m.rmodel"), "--memory-map")
    assert code == 1 and "bad.mcap" in err, err  # the first log's states were on disk already
    pairs = tmp_path / "pairs.json"
    pairs.write_text(json.dumps({"kind": "discrete", "reverse": {"X": "Y"}}))
    code, _, err = cli("learn", *map(str, logs), "--pairs", str(pairs), "-o", str(tmp_path / "m.rmodel"), "--memory-map")
    assert code != 0, err  # after every log was read
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.mcap", "pairs.json"]


def test_learn_contact_refuses_memory_map(cli, logs, tmp_path):
    code, _, err = cli("learn", str(logs[0]), "--assessor", "contact", "--memory-map", "-o", str(tmp_path / "c.cmodel"))
    assert code == 2 and "--memory-map is an option of the reversibility model" in err, err


def test_ctrl_c_while_the_states_go_to_disk_leaves_nothing(logs, tmp_path):
    """SIGINT at the pause point after a log's states were written: exit 130, no scratch, no model."""
    env = {**os.environ, "REVTOOL_PAUSE_AT": "states-on-disk", "REVTOOL_PAUSE_DIR": str(tmp_path)}
    out = tmp_path / "m.rmodel"
    p = subprocess.Popen([str(REVTOOL), "learn", *map(str, logs), "-o", str(out), "--memory-map"], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (tmp_path / "states-on-disk").exists() and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert (tmp_path / "states-on-disk").exists()
    assert len(_scratch_left(tmp_path)) == 1  # the scratch folder, holding the first log's states
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130 and err.strip().splitlines()[-1] == "error: interrupted", err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["states-on-disk"]


# -- evaluate ---------------------------------------------------------------------------------


def test_evaluate_memory_map_gives_the_same_summary_and_predictions(cli, logs, tmp_path):
    results = {}
    for name, extra in (("plain", []), ("mapped", ["--memory-map"])):
        folder = tmp_path / name
        code, out, err = cli("evaluate", *map(str, logs[1:]), "--train", str(logs[0]), "--methods", "reversibility,qlearning",
                             "--window", "50", "--predictions", str(folder / "p.csv"), "--json", "-q", *extra)
        assert code == 0, err
        summary = json.loads(out)
        summary.pop("predictions")
        results[name] = (summary, (folder / "p.csv").read_bytes())
        assert sorted(p.name for p in folder.iterdir()) == ["p.csv"]  # the scratch folder is gone
    assert results["plain"] == results["mapped"]


@pytest.mark.slow
def test_learn_memory_map_with_workers_reads_in_batches_and_gives_the_same_model(cli, logs, tmp_path, monkeypatch):
    import revtool.logs.steps as steps

    monkeypatch.setattr(steps, "BATCH_PER_WORKER", 1)  # 3 logs, 2 workers: two batches
    plain, mapped = tmp_path / "a.rmodel", tmp_path / "b.rmodel"
    assert cli("learn", *map(str, logs), "-o", str(plain), "-q")[0] == 0
    code, _, err = cli("learn", *map(str, logs), "-o", str(mapped), "-q", "-j", "2", "--memory-map")
    assert code == 0, err
    assert plain.read_bytes() == mapped.read_bytes() and _scratch_left(tmp_path) == []


@pytest.mark.parametrize("value", ["inf", "1e400", "nan", "-1"])
def test_memory_override_out_of_range_is_one_error_line(cli, tmp_path, monkeypatch, value):
    import sim_logger

    log = tmp_path / "k.mcap"
    sim_logger.run("khepera-triangle-v1", "pairs", 40, 1, log)
    monkeypatch.setenv("REVTOOL_MEMORY_AVAILABLE_MB", value)
    code, _, err = cli("learn", str(log), "-o", str(tmp_path / "m.rmodel"), "--memory-map", "-q")
    assert code != 0 and err.count("error:") == 1 and "REVTOOL_MEMORY_AVAILABLE_MB" in err and "internal" not in err, err
    assert not (tmp_path / "m.rmodel").exists()
