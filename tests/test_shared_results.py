"""Worker results through shared memory (revtool.core.shared_results): the same values, nothing left behind."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
from logfactory import write_log
from test_logs_fast import assert_same

from revtool.core.errors import LogError, RevtoolError
from revtool.core.shared_results import SHARED_MEMORY, SHIP_BYTES, Shipped, receive, results_folder, ship
from revtool.logs import read_steps
from revtool.reversibility.synthetic import khepera_like

pytestmark = pytest.mark.skipif(not os.access(SHARED_MEMORY, os.W_OK), reason="no writable /dev/shm here")
MINE = re.compile(rf"^revtool-{os.getpid()}-")


def _mine() -> list[str]:
    return [n for n in os.listdir(SHARED_MEMORY) if MINE.match(n)]


def test_a_large_table_comes_back_the_same_array_for_array():
    table = khepera_like(20_000, seed=3)
    assert sum(v.nbytes for v in vars(table).values() if isinstance(v, np.ndarray)) >= SHIP_BYTES
    with results_folder() as folder:
        assert folder is not None and Path(folder).stat().st_mode & 0o777 == 0o700
        shipped = ship(table, folder)
        assert isinstance(shipped, Shipped) and len(shipped.head) < 10_000 and os.listdir(folder)
        back = receive(shipped)
        assert os.listdir(folder) == []  # unlinked once mapped
    assert_same(back, table)
    assert not back.state_before.flags.writeable  # a step table's arrays are read-only, as pickle gives them
    assert _mine() == []


def test_small_results_and_no_folder_go_through_the_pipe():
    small = khepera_like(50, seed=1)
    with results_folder() as folder:
        assert ship(small, folder) is small
        assert ship({"a": np.zeros(10**6)}, folder) is not None  # not a dataclass: as it is
        big = khepera_like(20_000, seed=2)
        assert ship(big, None) is big
        assert ship(big, str(Path(folder) / "gone")) is big  # the folder removed meanwhile
    assert receive(small) is small


def test_a_result_removed_meanwhile_is_an_error_not_a_traceback():
    with results_folder() as folder:
        shipped = ship(khepera_like(20_000, seed=5), folder)
        os.unlink(shipped.path)
        with pytest.raises(RevtoolError, match="a worker's result is gone"):
            receive(shipped)


def test_the_folder_goes_whatever_happens():
    with pytest.raises(KeyboardInterrupt), results_folder() as folder:
        assert folder is not None
        ship(khepera_like(20_000, seed=4), folder)
        raise KeyboardInterrupt
    assert not os.path.exists(folder) and _mine() == []


@pytest.fixture
def big_logs(tmp_path):
    out = []
    for k in range(3):
        rng = np.random.default_rng(k)
        n = 9000 + 100 * k  # a table of ~1.2 MB of arrays: through shared memory
        states = rng.uniform(0.05, 2.0, (n + 1, 8))
        acts = rng.choice(["F", "B"], n).tolist()
        out.append(write_log(tmp_path / f"b{k}.mcap", states, acts, action_set={"F": (0.15, 0.0), "B": (-0.15, 0.0)},
                             collisions=rng.random(n) < 0.3))
    return out


@pytest.mark.slow
def test_two_workers_read_large_tables_the_same_and_leave_nothing(big_logs, tmp_path, monkeypatch):
    import revtool.core.shared_results as shared

    received: list[object] = []
    monkeypatch.setattr(shared, "receive", lambda v, _r=shared.receive: (received.append(v), _r(v))[1])
    serial = read_steps(big_logs)
    assert_same(read_steps(big_logs, workers=2), serial)
    assert len(received) == 3 and all(isinstance(v, Shipped) for v in received)  # each came through shared memory
    assert _mine() == []
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a log")
    with pytest.raises(LogError, match=r"bad\.mcap"):
        read_steps([*big_logs, bad], workers=2)
    assert _mine() == []
