"""The step table: the one in-memory form every log becomes (docs/design.md, 'Data contract').

Whatever the source (a revtool simulator MCAP, a ROS 2 bag, a ROS 1 bag), the reading
layer (:mod:`revtool.logs`) produces a :class:`StepTable`; every algorithm downstream
(learn, evaluate, identify-pairs, ...) consumes one. Arrays only, no per-step objects.

Conventions:
- ``state_before[i]`` / ``state_after[i]``: state channels (e.g. range readings multiplied
  by ``scale``) at the step's start and end boundary; float64, shape (N, D).
- ``action_id[i]``: index into ``actions`` (-1 where the step has no discrete action,
  e.g. continuous motion from a real bag).
- ``action_vec[i]``: commanded motion ``[m_trans (m), m_rot (rad)]``; for real bags the
  odometry delta of the segmented step.
- ``collision[i]``: ground-truth collision flag, meaningful only where
  ``collision_known[i]`` (the simulator knows; real bags do not).
- ``reward[i]``: the RL baseline's reward as logged (NaN where unknown);
  ``completed[i]``: fraction of the commanded motion actually achieved (NaN where unknown).
- ``t[i]``: step start, int nanoseconds; ``episode[i]``: episode id. Steps of different
  episodes never form a reversal.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from revtool.core.errors import LogError, StepTableError


@dataclass(frozen=True)
class Action:
    """One discrete action: a label and its motion ``[m_trans (m), m_rot (rad)]``."""

    name: str
    vec: tuple[float, float]


@dataclass(frozen=True)
class ActionSet:
    """A discrete action set with its reverse pairs (``reverse[name] -> name``).

    >>> aset = ActionSet((Action("F", (0.016, 0.0)), Action("B", (-0.016, 0.0))), {"F": "B", "B": "F"})
    >>> aset.names, aset.index("B"), aset.reverse_ids().tolist()
    (('F', 'B'), 1, [1, 0])
    """

    actions: tuple[Action, ...]
    reverse: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [a.name for a in self.actions]
        if len(set(names)) != len(names):
            raise StepTableError(f"action set: duplicate action names {names}")
        for a, b in self.reverse.items():
            if a not in names or b not in names:
                raise StepTableError(f"reverse pairs: unknown action in {a!r} -> {b!r} (actions: {names})")
        object.__setattr__(self, "reverse", MappingProxyType(dict(self.reverse)))

    def __reduce__(self) -> tuple[Any, ...]:
        # The read-only mapping does not pickle; worker processes send action sets back.
        return (ActionSet, (self.actions, dict(self.reverse)))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.actions)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise StepTableError(f"unknown action {name!r} (actions: {', '.join(self.names)})") from None

    def vectors(self) -> np.ndarray:
        """(A, 2) array of the action vectors."""
        return np.array([a.vec for a in self.actions], dtype=np.float64).reshape(-1, 2)

    def reverse_ids(self) -> np.ndarray:
        """(A,) int array: id of each action's reverse, -1 where it has none."""
        out = np.full(len(self.actions), -1, dtype=np.int64)
        for a, b in self.reverse.items():
            out[self.index(a)] = self.index(b)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "actions": [{"name": a.name, "vec": list(a.vec)} for a in self.actions],
            "reverse": dict(self.reverse),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ActionSet:
        try:
            actions = tuple(
                Action(str(a["name"]), (float(a["vec"][0]), float(a["vec"][1]))) for a in data["actions"]
            )
            reverse = {str(k): str(v) for k, v in dict(data.get("reverse", {})).items()}
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise StepTableError(f"action set: malformed description ({err})") from err
        return cls(actions, reverse)


class FileDigest:
    """The SHA-256 of a log (a file, or every file of a bag directory in sorted order, as
    :func:`revtool.core.digests.sha256_file`), computed when first asked for.

    Reading a log does not need its hash; provenance (a model file's sources, the same log
    given under two names) does. The reader records each file's size and modification time;
    hashing later refuses a log that changed since it was read (a :class:`LogError`), so a
    recorded digest is always the digest of the bytes that were read. Picklable (tables
    read in worker processes carry it back).

    >>> import tempfile
    >>> f = Path(tempfile.mkdtemp()) / "run.mcap"
    >>> _ = f.write_bytes(b"abc")
    >>> d = FileDigest(f)
    >>> d.size, d()[:12]
    (3, 'ba7816bf8f01')
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.stats = self._stats()
        self.size = sum(size for _, size, _ in self.stats)

    def _stats(self) -> tuple[tuple[str, int, int], ...]:
        files = sorted(p for p in self.path.rglob("*") if p.is_file()) if self.path.is_dir() else [self.path]
        out = []
        for f in files:
            st = f.stat()
            out.append((str(f), st.st_size, st.st_mtime_ns))
        return tuple(out)

    def __call__(self) -> str:
        from revtool.core.digests import sha256_file

        try:
            digest = sha256_file(self.path)
            same = self._stats() == self.stats
        except OSError as err:
            raise LogError(f"{self.path}: cannot read for its SHA-256 ({err.strerror or err})") from err
        if not same:
            raise LogError(f"{self.path}: changed since it was read; read it again")
        return digest


@dataclass(frozen=True, eq=False)
class SourceFile:
    """Provenance of one log read into a table: its path, SHA-256 and format.

    ``digest`` is the hex SHA-256, or a :class:`FileDigest` that computes it on first use of
    :attr:`sha256` (the reading layer gives one: reading does not wait for the hash).
    Equality compares path, SHA-256 and format.

    >>> SourceFile("run.mcap", "0" * 64, "mcap").sha256 == "0" * 64
    True
    """

    path: str
    digest: str | FileDigest
    format: str  # e.g. "mcap", "rosbag2-sqlite3", "rosbag2-mcap", "rosbag1"

    @property
    def sha256(self) -> str:
        if not isinstance(self.digest, str):
            object.__setattr__(self, "digest", self.digest())  # computed once
        assert isinstance(self.digest, str)
        return self.digest

    @property
    def size(self) -> int | None:
        """Bytes read (None when only the digest is known, e.g. from a model file)."""
        return None if isinstance(self.digest, str) else self.digest.size

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SourceFile):
            return NotImplemented
        return (self.path, self.format, self.sha256) == (other.path, other.format, other.sha256)

    def __hash__(self) -> int:
        return hash((self.path, self.format))


@dataclass(frozen=True, eq=False)
class StepTable:
    """All steps of one or more logs as numpy arrays (see the module docstring).

    >>> import numpy as np
    >>> aset = ActionSet((Action("F", (0.1, 0.0)), Action("B", (-0.1, 0.0))), {"F": "B", "B": "F"})
    >>> s = np.array([[1.0, 2.0], [1.1, 2.0], [1.0, 2.0]])  # 3 boundary states: 2 steps, F then B
    >>> table = StepTable(state_before=s[:-1], state_after=s[1:], action_id=np.array([0, 1]),
    ...                   action_vec=aset.vectors()[[0, 1]], collision=np.zeros(2, bool),
    ...                   collision_known=np.ones(2, bool), t=np.array([0, 10**9]), episode=np.zeros(2, np.int64),
    ...                   channels=("left", "right"), scale=1.0, action_set=aset)
    >>> len(table), table.n_channels, table.has_ground_truth
    (2, 2, True)
    """

    state_before: np.ndarray
    state_after: np.ndarray
    action_id: np.ndarray
    action_vec: np.ndarray
    collision: np.ndarray
    collision_known: np.ndarray
    t: np.ndarray
    episode: np.ndarray
    channels: tuple[str, ...]
    scale: float = 1.0
    action_set: ActionSet | None = None
    reward: np.ndarray | None = None
    completed: np.ndarray | None = None
    sources: tuple[SourceFile, ...] = ()
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.action_id)
        sb = np.asarray(self.state_before, dtype=np.float64)
        sa = np.asarray(self.state_after, dtype=np.float64)
        if sb.ndim != 2 or sa.shape != sb.shape or sb.shape[0] != n:
            raise StepTableError(
                f"step table: state arrays must be (N, D) alike with N={n}, got {sb.shape} and {sa.shape}"
            )
        if len(self.channels) != sb.shape[1]:
            raise StepTableError(f"step table: {len(self.channels)} channel names for {sb.shape[1]} channels")
        fix: dict[str, Any] = {
            "state_before": sb,
            "state_after": sa,
            "action_id": np.asarray(self.action_id, dtype=np.int64),
            "action_vec": np.asarray(self.action_vec, dtype=np.float64).reshape(n, 2),
            "collision": np.asarray(self.collision, dtype=bool).reshape(n),
            "collision_known": np.asarray(self.collision_known, dtype=bool).reshape(n),
            "t": np.asarray(self.t, dtype=np.int64).reshape(n),
            "episode": np.asarray(self.episode, dtype=np.int64).reshape(n),
            "reward": (np.full(n, np.nan) if self.reward is None else np.asarray(self.reward, np.float64).reshape(n)),
            "completed": (
                np.full(n, np.nan) if self.completed is None else np.asarray(self.completed, np.float64).reshape(n)
            ),
            "channels": tuple(str(c) for c in self.channels),
            "meta": MappingProxyType(dict(self.meta)),
        }
        for name, value in fix.items():
            object.__setattr__(self, name, value)
        for arr in (self.state_before, self.state_after, self.action_id, self.action_vec, self.collision):
            arr.setflags(write=False)

    def __reduce__(self) -> tuple[Any, ...]:
        # Worker processes (revtool.core.parallel) send tables back; rebuilt through
        # __init__, so the read-only mapping and array flags come back as they were.
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        fields["meta"] = dict(self.meta)
        return (_rebuild, (fields,))

    def __len__(self) -> int:
        return int(self.action_id.shape[0])

    @property
    def n_channels(self) -> int:
        return int(self.state_before.shape[1])

    @property
    def has_ground_truth(self) -> bool:
        return bool(len(self) and self.collision_known.all())

    def action_names(self) -> np.ndarray:
        """(N,) array of action labels ('' where the step has no discrete action)."""
        names = np.array(["", *(self.action_set.names if self.action_set else ())], dtype=object)
        return np.asarray(names[self.action_id + 1])

    def select(self, mask_or_index: np.ndarray) -> StepTable:
        """A new table of the selected steps (boolean mask or index array)."""
        idx = np.asarray(mask_or_index)
        return replace(
            self,
            state_before=self.state_before[idx],
            state_after=self.state_after[idx],
            action_id=self.action_id[idx],
            action_vec=self.action_vec[idx],
            collision=self.collision[idx],
            collision_known=self.collision_known[idx],
            t=self.t[idx],
            episode=self.episode[idx],
            reward=self.reward[idx] if self.reward is not None else None,
            completed=self.completed[idx] if self.completed is not None else None,
        )

    def with_channels(self, index: np.ndarray | list[int]) -> StepTable:
        """A new table keeping only the given state channels (by index)."""
        idx = np.asarray(index, dtype=np.int64)
        return replace(
            self,
            state_before=self.state_before[:, idx],
            state_after=self.state_after[:, idx],
            channels=tuple(self.channels[i] for i in idx),
        )


def _rebuild(fields: dict[str, Any]) -> StepTable:
    return StepTable(**fields)


def concat(tables: list[StepTable], *, states: tuple[np.ndarray, np.ndarray] | None = None) -> StepTable:
    """Concatenate tables of the same channels and action set; episodes are kept apart.

    ``states``: the concatenated ``(state_before, state_after)`` already at hand (the
    memory-mapped rows of :mod:`revtool.logs.statestore`), taken as they are instead of
    concatenating the tables' own (then placeholders).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> both = concat([khepera_like(50, seed=1), khepera_like(30, seed=2)])
    >>> len(both), both.episode[[0, 49, 50]].tolist()  # the second run is its own episode
    (80, [0, 0, 1])
    """
    if not tables:
        raise StepTableError("no step tables to concatenate")
    first = tables[0]
    for tab in tables[1:]:
        if tab.channels != first.channels:
            raise StepTableError(
                f"logs have different state channels: {len(first.channels)} vs {len(tab.channels)} channels"
            )
        a = first.action_set.to_dict() if first.action_set else None
        b = tab.action_set.to_dict() if tab.action_set else None
        if a != b:
            raise StepTableError("logs have different action sets")
    episodes = []
    offset = 0
    for tab in tables:
        ep = tab.episode
        if len(ep):
            _, inv = np.unique(ep, return_inverse=True)
            episodes.append(inv + offset)
            offset += int(inv.max()) + 1
        else:
            episodes.append(ep)
    if states is not None:
        n = sum(len(t) for t in tables)
        if any(s.shape != (n, first.n_channels) for s in states):
            raise StepTableError(f"step table: the given states are {states[0].shape}, expected {(n, first.n_channels)}")
    before, after = states if states is not None else (np.concatenate([t.state_before for t in tables]),
                                                      np.concatenate([t.state_after for t in tables]))
    return StepTable(
        state_before=before,
        state_after=after,
        action_id=np.concatenate([t.action_id for t in tables]),
        action_vec=np.concatenate([t.action_vec for t in tables]),
        collision=np.concatenate([t.collision for t in tables]),
        collision_known=np.concatenate([t.collision_known for t in tables]),
        t=np.concatenate([t.t for t in tables]),
        episode=np.concatenate(episodes),
        channels=first.channels,
        scale=first.scale,
        action_set=first.action_set,
        reward=np.concatenate([t.reward for t in tables if t.reward is not None]),
        completed=np.concatenate([t.completed for t in tables if t.completed is not None]),
        sources=tuple(s for t in tables for s in t.sources),
        meta=dict(first.meta),
    )


__all__ = ["Action", "ActionSet", "FileDigest", "SourceFile", "StepTable", "concat"]
