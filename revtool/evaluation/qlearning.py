"""The Q-learning baseline of the collision-prediction benchmark (docs/design.md, 'Evaluation'; thesis §4.1.1,
App. A §III.A.c, App. B §3.6).

The baseline is tabular Q-learning with no look-ahead (γ = 0: the runs are random motion,
so only the immediate reward matters). States are the range readings discretized into
tiles (``RLtilesize = 168`` on ×1000 readings, App. B §3.7), a Q cell is a (tile, action)
pair, and the prediction for a step is ``sign(Q)`` *before* the step is learned:
``Q < 0`` -> collision predicted, ``Q > 0`` -> no collision, ``Q == 0`` -> no prediction.

Two update rules:

- ``appB`` (App. B §3.6, thesis §4.1.1): ``Q <- Q + α (r - Q)``, α = 0.01;
- ``appA`` (App. A §III.A.c step 4): ``Q <- α r + Q``, α = 0.1.

Rewards, computed from the step table's ground truth (``collision``), ``completed`` and
``action_vec`` (the reversibility model never sees any of these):

- ``appB`` (App. B §4.2: "a negative reward signal proportional to the size of unfinished
  movement"): ``r = completed`` (the achieved fraction of the commanded motion, 1 where
  unknown) for a collision-free step and ``r = -max(1 - completed, 0.05)`` on a collision
  (``-1`` where ``completed`` is unknown) — the same definition sim_logger logs as the
  step's reward, so ``--reward appB`` and ``--reward logged`` agree on simulator logs. For
  discrete actions the motion length is a constant factor per (tile, action) cell, so it
  cannot change ``sign(Q)`` under the appB update; it is left out.
- ``appA`` (App. A eq. for r): ``(|w1| + |w2|) / 100`` without collision, ``-5`` with one,
  where ``w1, w2`` are the commanded left/right wheel displacements in wheel-decoder units,
  derived from ``[m_trans, m_rot]`` with a wheel base (default Khepera II, 53 mm) and a
  decoder unit (default Khepera II, 1/12 mm).
- ``logged``: the ``reward`` recorded in the log by the simulator.

Tiles: ``floor(x / tile)`` per state channel, ``x`` in the step table's units (readings ×
``scale``; the simulator logs ×1000, i.e. millimetres). ``+inf`` (no return, REP 117),
``-inf`` and NaN each get their own tile index. A tile row plus the action id is hashed to
one uint64 with numpy (collisions are detected and resolved exactly), ``np.unique`` turns
the hashes into dense cell ids, and the online pass is one sequential loop over ints.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.errors import EvaluationError, ModelFileError, RevtoolError
from revtool.core.steptable import ActionSet, StepTable
from revtool.files import modelfile, modelkinds

VARIANTS = modelkinds.Q_VARIANTS  # the one list (the model file validates a Q table with it)
REWARDS = modelkinds.Q_REWARDS
DEFAULT_ALPHA = {"appA": 0.1, "appB": 0.01}
KIND = "qtable"
APPB_MIN_PENALTY = 0.05  # as sim_logger's logged appB reward: every collision is penalised

# Tile indices reserved for non-finite readings (far outside any real tile index).
_POS_INF_TILE = np.int64(2**52)
_NEG_INF_TILE = np.int64(-(2**52))
_NAN_TILE = np.int64(2**53)


@dataclass(frozen=True)
class QParams:
    """Parameters of the baseline; ``alpha=None`` means the variant's thesis value.

    >>> p = QParams()  # the thesis: App. B update, alpha 0.01, tile 168 on mm readings
    >>> p.variant, p.learning_rate, p.tile_sizes(3).tolist()
    ('appB', 0.01, [168.0, 168.0, 168.0])
    """

    variant: str = "appB"
    alpha: float | None = None
    tile: float | tuple[float, ...] = 168.0
    reward: str = "appB"
    wheel_base: float = 0.053  # m, Khepera II (appA reward only)
    wheel_unit: float = 1.0 / 12000.0  # m per wheel-decoder unit, Khepera II (appA reward only)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise EvaluationError(f"Q-learning variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}")
        if self.reward not in REWARDS:
            raise EvaluationError(f"Q-learning reward must be one of {', '.join(REWARDS)}, got {self.reward!r}")
        tiles = np.atleast_1d(np.asarray(self.tile, dtype=np.float64))
        if tiles.ndim != 1 or not np.all(np.isfinite(tiles)) or np.any(tiles <= 0):
            raise EvaluationError(f"tile size must be positive and finite, got {self.tile!r}")
        object.__setattr__(self, "tile", float(tiles[0]) if tiles.size == 1 else tuple(float(t) for t in tiles))
        if self.alpha is not None and not (np.isfinite(self.alpha) and self.alpha > 0):
            raise EvaluationError(f"Q-learning alpha must be positive, got {self.alpha!r}")
        if not (self.wheel_base > 0 and self.wheel_unit > 0):
            raise EvaluationError("wheel_base and wheel_unit must be positive")

    @property
    def learning_rate(self) -> float:
        return float(DEFAULT_ALPHA[self.variant] if self.alpha is None else self.alpha)

    def tile_sizes(self, n_channels: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(self.tile, dtype=np.float64))
        if t.size == 1:
            return np.full(n_channels, t[0])
        if t.size != n_channels:
            raise EvaluationError(f"{t.size} tile sizes given for {n_channels} state channels")
        return t

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["tile"] = list(self.tile) if isinstance(self.tile, tuple) else self.tile
        d["learning_rate"] = self.learning_rate
        return d


def check_tiling(params: QParams, table: StepTable) -> None:
    """Refuse tiles so small that a reading's tile index would pass the reserved ±2^52
    (``--tile 1e-300``): checked before any tile is computed, so no overflow happens.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)
    >>> check_tiling(QParams(), table)  # the thesis' tile: fine
    >>> check_tiling(QParams(tile=1e-300), table)
    Traceback (most recent call last):
    ...
    revtool.core.errors.EvaluationError: --tile 1e-300 is too small for readings up to 76.4696 (channel 's0'): tile indices would pass 2^52; give a tile of at least 1.7e-14
    """
    sizes = params.tile_sizes(table.n_channels)
    top = np.zeros(table.n_channels)
    rows = max(1, (8 << 20) // (8 * max(table.n_channels, 1)))  # in chunks of 8 MiB: no copy of the states
    for states in (table.state_before, table.state_after):
        for i in range(0, len(states), rows):
            x = np.abs(states[i:i + rows])
            x[~np.isfinite(x)] = 0.0
            np.maximum(top, x.max(axis=0), out=top)
    with np.errstate(over="ignore", divide="ignore"):
        ratio = top / sizes
    bad = np.flatnonzero(ratio >= float(_POS_INF_TILE))
    if len(bad):
        c = int(bad[0])
        raise EvaluationError(f"--tile {sizes[c]:g} is too small for readings up to {top[c]:g} (channel "
                              f"{table.channels[c]!r}): tile indices would pass 2^52; give a tile of at least "
                              f"{top[c] / float(_POS_INF_TILE):.3g}")


def tiles(states: np.ndarray, tile: float | np.ndarray) -> np.ndarray:
    """(N, D) int64 tile indices ``floor(x / tile)``; +inf, -inf, NaN get reserved indices.

    >>> import numpy as np
    >>> tiles(np.array([[0.0, 170.0], [167.9, 336.0]]), 168.0).tolist()
    [[0, 1], [0, 2]]
    """
    x = np.asarray(states, dtype=np.float64)
    size = np.broadcast_to(np.asarray(tile, dtype=np.float64), x.shape[1:])
    with np.errstate(invalid="ignore"):
        q = np.floor(x / size)
    out = np.where(np.isfinite(q), q, 0.0).astype(np.int64)
    out[np.isposinf(x)] = _POS_INF_TILE
    out[np.isneginf(x)] = _NEG_INF_TILE
    out[np.isnan(x)] = _NAN_TILE
    return out


def _hash_rows(rows: np.ndarray) -> np.ndarray:
    """One uint64 per int64 row (splitmix64-style mixing of each column)."""
    h = np.full(rows.shape[0], np.uint64(0x9E3779B97F4A7C15), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for col in rows.T:
            z = col.astype(np.uint64) + h * np.uint64(0xBF58476D1CE4E5B9)
            z ^= z >> np.uint64(30)
            z *= np.uint64(0xBF58476D1CE4E5B9)
            z ^= z >> np.uint64(27)
            z *= np.uint64(0x94D049BB133111EB)
            h = z ^ (z >> np.uint64(31))
    return h


def unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(first_index, inverse)`` of the distinct rows of an int64 array, exactly.

    Hash-based (fast on 10^6 rows); a hash collision is detected by comparing every row
    with its class representative, and then the exact (slower) ``np.unique(axis=0)`` runs.

    >>> import numpy as np
    >>> rows, inverse = unique_rows(np.array([[1, 2], [3, 4], [1, 2]]))
    >>> len(rows), inverse.tolist()
    (2, [0, 1, 0])
    """
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    if rows.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    _, first, inverse = np.unique(_hash_rows(rows), return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if not np.array_equal(rows[first[inverse]], rows):  # pragma: no cover - 64-bit hash collision
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
    return first.astype(np.int64), inverse.astype(np.int64)


def action_keys(table: StepTable) -> np.ndarray:
    """Per-step action key: ``action_id`` for discrete actions (>= 0).

    Steps without a discrete action (continuous motion from a real bag) are keyed by a
    63-bit hash of their exact ``action_vec`` as a negative number, which stays the same
    from one log to the next (so a pre-loaded Q table keeps matching them).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> action_keys(table)[:5].tolist()  # action ids of a discrete log
    [1, 0, 3, 3, 2]
    """
    ids = table.action_id.copy()
    free = ids < 0
    if free.any():
        vec = np.ascontiguousarray(table.action_vec[free] + 0.0)  # -0.0 -> 0.0
        h = _hash_rows(vec.view(np.int64)) >> np.uint64(1)
        ids[free] = -h.astype(np.int64) - 1
    return ids


def rewards(table: StepTable, params: QParams) -> np.ndarray:
    """The baseline's reward of every step (see the module docstring).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> rewards(table, QParams())[:6].tolist(), table.collision[:6].tolist()
    ([1.0, 1.0, 1.0, 1.0, 1.0, -1.0], [False, False, False, False, False, True])
    """
    if not table.has_ground_truth and params.reward != "logged":
        raise EvaluationError("the Q-learning reward needs ground-truth collisions, which this log does not have")
    coll = table.collision
    nan = np.full(len(table), np.nan)
    if params.reward == "appB":
        comp = np.clip(nan if table.completed is None else table.completed, 0.0, 1.0)
        known = np.isfinite(comp)
        penalty = np.maximum(np.where(known, 1.0 - comp, 1.0), APPB_MIN_PENALTY)
        return np.where(coll, -penalty, np.where(known, comp, 1.0))
    if params.reward == "appA":
        m_trans, m_rot = table.action_vec[:, 0], table.action_vec[:, 1]
        half = 0.5 * params.wheel_base * m_rot
        w1 = (m_trans - half) / params.wheel_unit
        w2 = (m_trans + half) / params.wheel_unit
        return np.where(coll, -5.0, (np.abs(w1) + np.abs(w2)) / 100.0)
    r = nan if table.reward is None else np.asarray(table.reward, np.float64)
    bad = ~np.isfinite(r)
    if bad.any():
        raise EvaluationError(f"--reward logged: {int(bad.sum())} of {len(r)} steps have no logged reward (step {int(np.argmax(bad))} first)")
    return r.copy()


def online_q(keys: np.ndarray, reward: np.ndarray, q0: np.ndarray, *, variant: str, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """The online pass: ``(q_before (N,), q_final (K,))``; q_before[t] is read before step t learns.

    A sequential loop over plain ints and floats (no per-step objects are kept); the update
    order is the log order, so the result equals the obvious per-step reference exactly.

    >>> import numpy as np
    >>> q_before, q = online_q(np.array([0, 0, 1, 0]), np.array([-1.0, -1.0, 1.0, -1.0]), np.zeros(2),
    ...                        variant="appB", alpha=0.01)
    >>> q_before.round(4).tolist(), q.round(4).tolist()
    ([0.0, -0.01, 0.0, -0.0199], [-0.0297, 0.01])
    """
    keys = np.ascontiguousarray(keys, dtype=np.int64)
    reward = np.ascontiguousarray(reward, dtype=np.float64)
    q = np.array(q0, dtype=np.float64).tolist()
    out = np.empty(len(keys), dtype=np.float64)
    mo = out.data
    a = float(alpha)
    i = 0
    if variant == "appB":
        for k, r in zip(keys.data, reward.data, strict=True):
            qk = q[k]
            mo[i] = qk
            q[k] = qk + a * (r - qk)
            i += 1
    elif variant == "appA":
        for k, r in zip(keys.data, reward.data, strict=True):
            qk = q[k]
            mo[i] = qk
            q[k] = a * r + qk
            i += 1
    else:
        raise EvaluationError(f"unknown Q-learning variant {variant!r}")
    return out, np.asarray(q, dtype=np.float64)


def sign_prediction(q: np.ndarray) -> np.ndarray:
    """int8 prediction from Q: 1 collision (Q < 0), 0 no collision (Q > 0), -1 none (Q == 0).

    >>> import numpy as np
    >>> sign_prediction(np.array([-0.5, 0.0, 0.2])).tolist()  # Q < 0: collision; Q = 0: no prediction
    [1, -1, 0]
    """
    q = np.asarray(q)
    return np.where(q < 0, 1, np.where(q > 0, 0, -1)).astype(np.int8)


@dataclass(frozen=True)
class QTable:
    """A learned Q table: one row per (tile, action) cell, with the tiling that defines it.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> q = fit_qtable(table)
    >>> q.lookup(table.state_before[:1], table.action_id[:1]).round(4).tolist(), q.params.tile
    ([-0.1914], 168.0)
    """

    params: QParams
    channels: tuple[str, ...]
    scale: float
    tile_index: np.ndarray  # (K, D) int64
    action: np.ndarray  # (K,) int64 action key
    q: np.ndarray  # (K,) float64
    count: np.ndarray  # (K,) int64 updates
    action_set: ActionSet | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def empty(cls, params: QParams, channels: Sequence[str], scale: float = 1.0, action_set: ActionSet | None = None) -> QTable:
        d = len(channels)
        return cls(params, tuple(channels), float(scale), np.zeros((0, d), np.int64), np.zeros(0, np.int64),
                   np.zeros(0), np.zeros(0, np.int64), action_set)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def lookup(self, states: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Q of each (state, action); 0 for cells never visited."""
        sizes = self.params.tile_sizes(len(self.channels))
        rows = np.column_stack([tiles(np.atleast_2d(states), sizes), np.asarray(action, np.int64).reshape(-1)])
        known = np.column_stack([self.tile_index, self.action])
        first, inv = unique_rows(np.vstack([known, rows]))
        cell_of_class = np.full(len(first), -1, np.int64)
        cls_known = inv[: len(known)]
        cell_of_class[cls_known] = np.arange(len(known))
        cells = cell_of_class[inv[len(known):]]
        return np.where(cells >= 0, self.q[np.maximum(cells, 0)] if len(self.q) else 0.0, 0.0)

    def save(self, path: Path | str, *, force: bool = False, provenance: Sequence[Mapping[str, str]] = ()) -> Path:
        """Write with :func:`revtool.files.modelfile.save`, kind ``"qtable"``."""
        manifest = {
            "algorithm": "q-learning (gamma = 0)",
            "params": self.params.to_dict(),
            "tiling": {
                "rule": "tile_index = floor(x / tile) per channel, x = reading * scale",
                "tile": self.params.tile_sizes(len(self.channels)).tolist(),
                "pos_inf_index": int(_POS_INF_TILE),
                "neg_inf_index": int(_NEG_INF_TILE),
                "nan_index": int(_NAN_TILE),
            },
            "prediction": "sign(Q): Q < 0 collision, Q > 0 no collision, Q == 0 (or unseen cell) no prediction",
            "channels": list(self.channels),
            "scale": self.scale,
            "action_set": self.action_set.to_dict() if self.action_set is not None else None,
            "cells": len(self),
            "provenance": [dict(p) for p in provenance],
            "meta": dict(self.meta),
        }
        arrays = {"tile_index": self.tile_index, "action": self.action, "q": self.q, "count": self.count}
        return modelfile.save(path, KIND, manifest, arrays, force=force)

    @classmethod
    def load(cls, path: Path | str) -> QTable:
        manifest, arrays = modelfile.load(path, KIND)
        return cls.from_manifest(manifest, arrays, str(path))

    @classmethod
    def from_manifest(cls, manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str) -> QTable:
        """The table held by a verified file's ``(manifest, arrays)`` (validated by :mod:`revtool.files.modelkinds`)."""
        modelkinds.check_qtable(manifest, arrays, source)
        try:
            p = dict(manifest["params"])
            tile = p["tile"]
            params = QParams(
                variant=str(p["variant"]),
                alpha=None if p.get("alpha") is None else float(p["alpha"]),
                tile=tuple(tile) if isinstance(tile, list) else float(tile),
                reward=str(p["reward"]),
                wheel_base=float(p.get("wheel_base", 0.053)),
                wheel_unit=float(p.get("wheel_unit", 1 / 12000)),
            )
            channels = tuple(str(c) for c in manifest["channels"])
            aset = ActionSet.from_dict(manifest["action_set"]) if manifest.get("action_set") else None
            tab = cls(params, channels, float(manifest.get("scale", 1.0)), arrays["tile_index"].astype(np.int64),
                      arrays["action"].astype(np.int64), arrays["q"].astype(np.float64),
                      arrays["count"].astype(np.int64), aset, dict(manifest.get("meta") or {}))
        except (KeyError, TypeError, ValueError, AttributeError, RevtoolError) as err:
            raise ModelFileError(f"{source}: malformed Q table ({type(err).__name__}: {err})") from err
        return tab


@dataclass(frozen=True)
class QResult:
    """Online output on a table: Q read before each step, its prediction, and the final table."""

    q_before: np.ndarray  # (N,) float64
    prediction: np.ndarray  # (N,) int8: -1 none, 0 no collision, 1 collision
    table: QTable


def check_compatible(prior: QTable, table: StepTable, source: str = "Q table") -> None:
    """Raise if a pre-loaded Q table does not fit the channels / actions of ``table``.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> check_compatible(fit_qtable(table), table)  # same channels and actions: no error
    """
    if prior.channels != table.channels:
        raise EvaluationError(
            f"{source}: state channels differ from the evaluated log ({len(prior.channels)} vs {len(table.channels)} channels:"
            f" {','.join(prior.channels[:4])}... vs {','.join(table.channels[:4])}...)"
        )
    a = prior.action_set.names if prior.action_set else ()
    b = table.action_set.names if table.action_set else ()
    if a != b:
        raise EvaluationError(f"{source}: action set {list(a)} differs from the evaluated log's {list(b)}")
    if float(prior.scale) != float(table.scale):
        # Its tiles are on readings in metres x prior.scale; states are scaled once, when read.
        raise EvaluationError(f"{source}: its tiles are on readings in metres x {prior.scale:g}, the log's are x "
                              f"{table.scale:g}: read the log with --scale {prior.scale:g}")


def online_qlearning(
    table: StepTable,
    params: QParams | None = None,
    *,
    prior: QTable | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> QResult:
    """One online pass of the baseline over ``table`` (predict first, then learn each step).

    ``prior`` pre-loads experience (App. B test 3): its cells start with their learned Q;
    its tiling and update rule are used unless ``params`` is given.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> res = online_qlearning(table, QParams())
    >>> res.prediction[:8].tolist(), int((res.prediction == 1).sum())
    ([-1, -1, -1, 0, -1, 0, 0, 0], 79)
    """
    if prior is not None:
        check_compatible(prior, table)
        params = params or prior.params
    params = params or QParams()
    check_tiling(params, table)
    n, d = len(table), table.n_channels
    sizes = params.tile_sizes(d)
    acts = action_keys(table)
    r = rewards(table, params)
    if on_progress:
        on_progress(0, n)
    rows = np.column_stack([tiles(table.state_before, sizes), acts])
    if prior is not None and len(prior):
        known = np.column_stack([prior.tile_index, prior.action])
    else:
        known = np.zeros((0, d + 1), np.int64)
    first, inv = unique_rows(np.vstack([known, rows]))
    all_rows = np.vstack([known, rows])[first]
    q0 = np.zeros(len(first))
    c0 = np.zeros(len(first), np.int64)
    if len(known):
        q0[inv[: len(known)]] = prior.q  # type: ignore[union-attr]
        c0[inv[: len(known)]] = prior.count  # type: ignore[union-attr]
    keys = inv[len(known):]
    q_before, q_final = online_q(keys, r, q0, variant=params.variant, alpha=params.learning_rate)
    count = c0 + np.bincount(keys, minlength=len(first))
    if on_progress:
        on_progress(n, n)
    qt = QTable(params, table.channels, table.scale, all_rows[:, :d].copy(), all_rows[:, d].copy(), q_final, count,
                table.action_set)
    return QResult(q_before, sign_prediction(q_before), qt)


def fit_qtable(table: StepTable, params: QParams | None = None, *, prior: QTable | None = None) -> QTable:
    """The Q table after learning every step of ``table`` (pre-loaded experience for another log).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> q = fit_qtable(table, QParams())
    >>> q.lookup(table.state_before[:3], table.action_id[:3]).round(4).tolist()
    [-0.1914, -0.045, 0.5434]
    """
    return online_qlearning(table, params, prior=prior).table


AUTO_DIVISORS = (1, 2, 4, 8, 16, 32)  # --tile auto's grid: the readings' median span / these, and the thesis' tile
AUTO_FOLDS = 3


def tile_grid(table: StepTable, base: float = 168.0) -> tuple[float, ...]:
    """``--tile auto``'s candidates, largest first: ``base`` (the thesis' 168) and the median
    channel span of ``table``'s finite readings divided by :data:`AUTO_DIVISORS` (3 significant digits).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> tile_grid(khepera_like(300, seed=1))
    (168.0, 93.9, 47.0, 23.5, 11.7, 5.87, 2.94)
    """
    x = np.asarray(table.state_before, np.float64)
    spans = [float(np.ptp(c[np.isfinite(c)])) for c in x.T if np.isfinite(c).any()]
    spans = [s for s in spans if s > 0]
    grid = {float(base)}
    if spans:
        span = float(np.median(spans))
        grid |= {float(f"{span / k:.3g}") for k in AUTO_DIVISORS}
    return tuple(sorted((g for g in grid if g > 0), reverse=True))


def _balanced_accuracy(prediction: np.ndarray, collision: np.ndarray, known: np.ndarray) -> float:
    """(recall + specificity) / 2 with "no prediction" as "no collision" (the evaluation's rule); NaN: one class only."""
    hit = np.asarray(prediction)[known] == 1
    y = np.asarray(collision, bool)[known]
    if not y.any() or y.all():
        return float("nan")
    return float((hit[y].mean() + (~hit[~y]).mean()) / 2)


def choose_tile(train: StepTable, params: QParams | None = None, *, grid: Sequence[float] | None = None,
                folds: int = AUTO_FOLDS) -> tuple[float, dict[str, Any]]:
    """``--tile auto``: the tile of ``grid`` (default :func:`tile_grid`) with the best mean
    balanced accuracy over ``folds`` contiguous folds of ``train`` — each fold scored online
    (predict, then learn) with a Q table pre-loaded from the other folds, as ``evaluate
    --train`` scores a log. Only ``train`` is read. Ties: the larger tile. A tile too small
    for the readings (:func:`check_tiling`) is skipped; folds with one class only are left
    out of the mean. Returns ``(tile, report)``; the report goes into ``--json``.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> tile, report = choose_tile(khepera_like(900, seed=2))
    >>> tile in report["grid"], report["grid"][0], report["folds"]
    (True, 168.0, 3)
    """
    params = params or QParams()
    grid = tuple(grid) if grid is not None else tile_grid(train, 168.0)
    n = len(train)
    if n < 2 * folds:
        raise EvaluationError(f"--tile auto: {n} training steps, fewer than 2 per fold ({folds} folds)")
    edges = np.linspace(0, n, folds + 1).round().astype(int)
    known = np.asarray(train.collision_known, bool)
    scores: list[float | None] = []
    for tile in grid:
        p = replace(params, tile=float(tile))
        try:
            check_tiling(p, train)
        except EvaluationError:
            scores.append(None)
            continue
        per_fold = []
        for k in range(folds):
            val = np.arange(edges[k], edges[k + 1])
            rest = np.r_[np.arange(0, edges[k]), np.arange(edges[k + 1], n)]
            prior = fit_qtable(train.select(rest), p)
            res = online_qlearning(train.select(val), p, prior=prior)
            per_fold.append(_balanced_accuracy(res.prediction, train.collision[val], known[val]))
        finite = [s for s in per_fold if not np.isnan(s)]
        scores.append(float(np.mean(finite)) if finite else None)
    usable = [(s, t) for s, t in zip(scores, grid, strict=True) if s is not None]
    if not usable:
        chosen, best = float(params.tile_sizes(1)[0]), None
    else:
        best = max(s for s, _ in usable)
        chosen = max(t for s, t in usable if s >= best - 1e-12)
    report = {"grid": [float(t) for t in grid], "scores": scores, "folds": folds, "metric": "balanced_accuracy",
              "chosen": float(chosen), "chosen_score": best if best is not None else float("nan"),
              "training_steps": n}
    return float(chosen), report


def reference_qlearning(table: StepTable, params: QParams) -> np.ndarray:
    """Naive per-step reference (dict of tuples); for tests and benchmarks only.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # a tiny Khepera-like pairs run, readings in mm
    >>> import numpy as np
    >>> bool(np.array_equal(reference_qlearning(table, QParams()), online_qlearning(table).q_before))
    True
    """
    sizes = params.tile_sizes(table.n_channels)
    acts = action_keys(table)
    r = rewards(table, params)
    t = tiles(table.state_before, sizes)
    q: dict[tuple[int, ...], float] = {}
    out = np.empty(len(table))
    a = params.learning_rate
    for i in range(len(table)):
        key = (*t[i].tolist(), int(acts[i]))
        old = q.get(key, 0.0)
        out[i] = old
        q[key] = old + a * (r[i] - old) if params.variant == "appB" else a * r[i] + old
    return out


__all__ = [
    "DEFAULT_ALPHA",
    "KIND",
    "REWARDS",
    "VARIANTS",
    "QParams",
    "QResult",
    "QTable",
    "action_keys",
    "check_compatible",
    "check_tiling",
    "choose_tile",
    "fit_qtable",
    "online_q",
    "online_qlearning",
    "reference_qlearning",
    "rewards",
    "sign_prediction",
    "tile_grid",
    "tiles",
    "unique_rows",
]
