"""States on disk: the step table of logs larger than memory (``learn/evaluate --memory-map``).

:func:`revtool.logs.read_steps` with ``scratch=FOLDER`` reads the logs one batch of files at a
time; as soon as a file is read, its ``state_before`` / ``state_after`` rows are appended to
two raw float64 files in ``FOLDER`` (``state_before.f64``, ``state_after.f64``, C order,
native byte order) and its in-memory copy is dropped. The table's state arrays are then
read-only :class:`numpy.memmap` views of those files: the kernel pages them in as the
algorithms read them and drops them again under memory pressure. The small per-step arrays
(action ids and vectors, collision flags, times, episodes, ...) stay in memory.

The values are the in-memory table's, bit for bit (the same float64 rows in the same
order): a model learned from either is the same file.

>>> import tempfile
>>> import numpy as np
>>> store = StateStore(Path(tempfile.mkdtemp()), channels=2)
>>> store.add(np.ones((3, 2)), np.zeros((3, 2))); store.add(np.full((1, 2), 2.0), np.full((1, 2), 3.0))
>>> before, after = store.finish()
>>> type(before).__name__, before.shape, before[:, 0].tolist(), after[3].tolist()
('memmap', (4, 2), [1.0, 1.0, 1.0, 2.0], [3.0, 3.0])
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import BinaryIO

import numpy as np

from revtool.core.errors import RevtoolError, StepTableError
from revtool.core.interrupts import pause_point
from revtool.core.steptable import StepTable

FILES = ("state_before.f64", "state_after.f64")


class StateStore:
    """Appends state rows to two raw files in ``folder``; :meth:`finish` maps them read-only."""

    def __init__(self, folder: Path, channels: int | None = None) -> None:
        self.folder = Path(folder)
        self.channels = channels
        self.rows = 0
        self._files: list[BinaryIO] | None = None

    def _open(self) -> list[BinaryIO]:
        if self._files is None:
            try:
                self._files = [open(self.folder / name, "xb") for name in FILES]  # closed in finish()
            except OSError as err:
                raise RevtoolError(f"{self.folder}: cannot write the scratch files ({err.strerror or err})") from err
        return self._files

    def add(self, before: np.ndarray, after: np.ndarray) -> None:
        """Append one file's state rows (float64 (N, D), the same D for every call)."""
        if self.channels is None:
            self.channels = int(before.shape[1])
        if before.shape != after.shape or before.ndim != 2 or before.shape[1] != self.channels:
            got = before.shape[1] if before.ndim == 2 else before.shape
            raise StepTableError(f"logs have different state channels: {self.channels} vs {got} channels")
        try:
            for fh, arr in zip(self._open(), (before, after), strict=True):
                np.ascontiguousarray(arr, dtype=np.float64).tofile(fh)
        except OSError as err:
            self.close()
            raise RevtoolError(f"{self.folder}: cannot write the scratch files ({err.strerror or err}; "
                               "the disk may be full)") from err
        self.rows += int(before.shape[0])

    def stash(self, table: StepTable) -> StepTable:
        """Append ``table``'s states; the same table with :func:`placeholder` states (its rows
        are on disk now, the in-memory copy goes with the caller's last reference)."""
        try:
            self.add(table.state_before, table.state_after)
        except StepTableError as err:
            raise StepTableError(f"{', '.join(src.path for src in table.sources)}: {err}") from err
        pause_point("states-on-disk")  # the interrupt tests: a scratch file is being written
        return replace(table, state_before=placeholder(len(table), table.n_channels),
                       state_after=placeholder(len(table), table.n_channels))

    def close(self) -> None:
        for fh in self._files or ():
            fh.close()

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """The (before, after) rows written so far, as read-only memory maps of the files."""
        self._open()
        try:
            for fh in self._files or ():
                fh.flush()
        except OSError as err:
            raise RevtoolError(f"{self.folder}: cannot write the scratch files ({err.strerror or err})") from err
        finally:
            self.close()
        width = self.channels or 0
        if self.rows == 0 or width == 0:
            empty = np.zeros((self.rows, width))
            return empty, empty.copy()
        maps = tuple(np.memmap(self.folder / name, dtype=np.float64, mode="r", shape=(self.rows, width)) for name in FILES)
        return maps[0], maps[1]


def placeholder(rows: int, channels: int) -> np.ndarray:
    """A (rows, channels) read-only array of zeros that takes no memory: the states of a file's
    table once its rows are on disk (concatenation then takes the store's maps instead)."""
    return np.broadcast_to(np.zeros((), np.float64), (rows, channels))


__all__ = ["FILES", "StateStore", "placeholder"]
