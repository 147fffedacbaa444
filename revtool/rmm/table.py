"""The offline cycle table (thesis §4.2 "Data processing"; docs/cycles.md, ``revtool cycles``).

For every object position relative to the robot on a 0.03 m grid and every action that
moves the object from there, the best undo cycle — path, cost, super-reversible or not —
found by the exact :class:`revtool.rmm.search.CycleSearch` on the nominal world model
(free space, no noise). Online, :class:`revtool.rmm.RMM` takes the cycles of the analyzed
points nearest to the object's actual relative position as its candidate paths and
re-simulates them with walls and noise.

Symmetry (search.py, 4.): only forward actions with the object on the robot's left
(``y >= 0``) are searched; the other three quarters are their mirror images with L/R and
forward/backward swapped in the path. Problems are spread over processes with joblib.

File: a revtool model file (:mod:`revtool.files.modelfile`) of kind ``"cycle-table"``. Manifest:
``scenario``, ``grid`` (m), ``max_len``, ``cell``, ``sectors``, ``c_min``, radii, the
action set, the outcome model it was built from, counts. Arrays: ``points`` (M, 2) object
position in the robot frame (m), ``action`` (M,) first action id, ``cost`` (M,) metres +
radians of the best cycle (inf: none within ``max_len``), ``paths`` (M, max_len) int8
action ids padded with −1, ``length`` (M,), ``super_reversible`` (M,) bool,
``n_states`` (M,) search effort.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.errors import ModelError, ModelFileError, RevtoolError
from revtool.core.steptable import ActionSet
from revtool.files.modelfile import load as load_model
from revtool.files.modelfile import save as save_model
from revtool.files.modelkinds import check_cycle_table
from revtool.rmm.dynamics import CENTRES, step
from revtool.rmm.outcomes import OutcomeModel
from revtool.rmm.search import CycleSearch

KIND = "cycle-table"
DEFAULT_GRID = 0.03
MIN_GRID, MAX_GRID = 0.001, 1.0  # m: the grid spacings a table may be built on (`revtool cycles --grid`)


@dataclass(frozen=True)
class Cycle:
    """An undo cycle ``path = (a, a_1 … a_n)`` with ``cost = C_p <= 0`` (−∞: none found)."""

    path: tuple[str, ...]
    cost: float
    super_reversible: bool

    @property
    def undo(self) -> tuple[str, ...]:
        return self.path[1:]

    @property
    def found(self) -> bool:
        return math.isfinite(self.cost)


def _symmetry_maps(aset: ActionSet) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Action-id maps of the two symmetries (search.py, 4.); None where the action set lacks one.

    Mirror in the robot's x axis: rotations change sign. Reflection in its y axis:
    translations and rotations change sign (forward <-> backward, L <-> R).
    """
    vec = aset.vectors()
    idx = {(round(float(v[0]), 12), round(float(v[1]), 12)): i for i, v in enumerate(vec)}
    mirror = np.array([idx.get((round(float(v[0]), 12), round(-float(v[1]), 12)), -1) for v in vec])
    reflect = np.array([idx.get((round(-float(v[0]), 12), round(-float(v[1]), 12)), -1) for v in vec])
    return (reflect if np.all(reflect >= 0) else None), (mirror if np.all(mirror >= 0) else None)


def analyzed_points(model: OutcomeModel, grid: float = DEFAULT_GRID) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid points (robot frame) where each action moves the object: (ix, iy, action) int arrays."""
    vec = model.action_set.vectors()
    reach = model.contact.reach(model.robot_radius, model.object_radius)
    out_ix, out_iy, out_a = [], [], []
    for a, v in enumerate(vec):
        if v[0] == 0.0:
            continue  # rotations of a disc never touch the object
        ext = abs(v[0]) + reach + model.slide_mean[a]
        n = math.ceil(ext / grid) + 1
        g = np.arange(-n, n + 1)
        ix, iy = (m.ravel() for m in np.meshgrid(g, g, indexing="ij"))
        x, y = ix * grid, iy * grid
        _, _, _, ox, oy, _, _ = step(0.0, 0.0, 0.0, x, y, v[0], 0.0, 0.0, r_robot=model.robot_radius,
                                     r_object=model.object_radius, slide=model.slide_mean[a], push=model.contact)
        # Clear of the robot at the start: beyond the round body (and the rear pusher).
        clear = np.hypot(x, y) >= model.robot_radius + model.object_radius
        if model.contact.has_rear:
            c = model.contact
            clear &= np.hypot(x + c.rear_offset, y) >= c.rear_radius + model.object_radius
        ok = clear & ((ox != x) | (oy != y))
        out_ix.append(ix[ok])
        out_iy.append(iy[ok])
        out_a.append(np.full(int(ok.sum()), a))
    if not out_a:
        raise ModelError("no action moves the object: nothing to search")
    return np.concatenate(out_ix), np.concatenate(out_iy), np.concatenate(out_a)


def _solve_chunk(model_dict: dict[str, Any], max_len: int, cell: float, sectors: int,
                 problems: list[tuple[int, float, float]]) -> list[tuple[float, tuple[int, ...], int]]:
    model = OutcomeModel.from_dict(model_dict)
    cs = CycleSearch(model.action_set, r_robot=model.robot_radius, r_object=model.object_radius,
                     slide=model.slide_mean, max_len=max_len, cell=cell, sector=2.0 * math.pi / sectors,
                     contact=model.contact)
    out = []
    for a, x, y in problems:
        r = cs.best((x, y), a)
        out.append((r.cost, r.path, r.n_states))
    return out


class CycleTable:
    """Best undo cycle per analyzed relative object position and action (module docstring)."""

    def __init__(self, manifest: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        try:
            self.scenario = str(manifest["scenario"])
            self.grid = float(manifest["grid"])
            self.max_len = int(manifest["max_len"])
            self.c_min = float(manifest["c_min"])
            self.action_set = ActionSet.from_dict(manifest["action_set"])
            self.model = OutcomeModel.from_dict(manifest["outcome_model"])
            if manifest.get("contact") == "centres" and "contact" not in manifest["outcome_model"]:
                # Tables of the first line-of-centres experiment named it only in the manifest.
                self.model = replace(self.model, contact=CENTRES)
            self.points = np.asarray(arrays["points"], dtype=np.float64).reshape(-1, 2)
            self.action = np.asarray(arrays["action"], dtype=np.int64)
            self.cost = np.asarray(arrays["cost"], dtype=np.float64)
            self.paths = np.asarray(arrays["paths"], dtype=np.int64)
            self.length = np.asarray(arrays["length"], dtype=np.int64)
            self.super_reversible = np.asarray(arrays["super_reversible"], dtype=bool)
            self.n_states = np.asarray(arrays.get("n_states", np.zeros(len(self.action))), dtype=np.int64)
        except (KeyError, TypeError, ValueError) as err:
            raise ModelFileError(f"cycle table: malformed ({type(err).__name__}: {err})") from err
        self.manifest = manifest
        m = len(self.action)
        if not (self.points.shape[0] == m == len(self.cost) == len(self.length) == self.paths.shape[0]):
            raise ModelFileError("cycle table: arrays of different lengths")
        self._index = {
            (int(a), int(ix), int(iy)): i
            for i, (a, ix, iy) in enumerate(
                zip(self.action, np.rint(self.points[:, 0] / self.grid), np.rint(self.points[:, 1] / self.grid), strict=True)
            )
        }

    # -- building ------------------------------------------------------------------------

    @classmethod
    def build(
        cls,
        model: OutcomeModel,
        *,
        max_len: int = 14,
        grid: float = DEFAULT_GRID,
        cell: float = 0.1,
        sectors: int = 36,
        c_min: float = -2.0,
        workers: int = 1,
        symmetry: bool = True,
        on_progress: Callable[[int, int], None] | None = None,
        limit: int | None = None,
    ) -> CycleTable:
        """Search every analyzed point (``limit``: only the first N canonical problems, a quick preview)."""
        if not MIN_GRID <= grid <= MAX_GRID:  # NaN and inf fail too (NaN indices); finer: billions of points
            raise ModelError(f"grid must be in [{MIN_GRID}, {MAX_GRID}] m, got {grid}")
        t0 = time.perf_counter()
        CycleSearch(model.action_set, r_robot=model.robot_radius, r_object=model.object_radius, max_len=1,
                    cell=cell, sector=2.0 * math.pi / sectors)  # validates the lattice early
        ix, iy, act = analyzed_points(model, grid)
        reflect, mirror = _symmetry_maps(model.action_set) if symmetry else (None, None)
        if reflect is not None and (not np.array_equal(model.slide_mean[reflect], model.slide_mean)
                                    or model.contact.has_rear):
            reflect = None  # forward and backward pushes differ: no f <-> b symmetry
        vec = model.action_set.vectors()
        # Canonical image of each problem: forward action, object on the left.
        cix, ciy, cact = ix.copy(), iy.copy(), act.copy()
        refl = np.zeros(len(act), bool)
        mirr = np.zeros(len(act), bool)
        if reflect is not None:
            refl = vec[act, 0] < 0
            cix = np.where(refl, -ix, ix)
            cact = np.where(refl, reflect[act], act)
        if mirror is not None:
            mirr = ciy < 0
            ciy = np.where(mirr, -ciy, ciy)
        keys = np.stack([cact, cix, ciy], axis=1)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        if limit is not None:
            uniq = uniq[:limit]
            keep = inverse < limit
            ix, iy, act, refl, mirr, inverse = ix[keep], iy[keep], act[keep], refl[keep], mirr[keep], inverse[keep]
        problems = [(int(a), float(x) * grid, float(y) * grid) for a, x, y in uniq]
        n_chunks = max(1, min(len(problems), workers * 8))
        chunks = [problems[i::n_chunks] for i in range(n_chunks)]
        md = model.to_dict()
        results: list[list[tuple[float, tuple[int, ...], int]]] = [[] for _ in chunks]
        done = 0
        if on_progress:
            on_progress(0, len(problems))
        if workers > 1 and len(chunks) > 1:
            from joblib import delayed

            from revtool.core.parallel import process_pool

            gen = process_pool(workers)(
                delayed(_solve_chunk)(md, max_len, cell, sectors, c) for c in chunks
            )
            for i, res in enumerate(gen):
                results[i] = res
                done += len(res)
                if on_progress:
                    on_progress(done, len(problems))
        else:
            for i, c in enumerate(chunks):
                results[i] = _solve_chunk(md, max_len, cell, sectors, c)
                done += len(c)
                if on_progress:
                    on_progress(done, len(problems))
        solved: list[tuple[float, tuple[int, ...], int]] = [(math.inf, (), 0)] * len(problems)
        for i, res in enumerate(results):
            for j, r in enumerate(res):
                solved[i + j * n_chunks] = r
        m = len(act)
        cost = np.full(m, np.inf)
        paths = np.full((m, max_len), -1, dtype=np.int8)
        length = np.zeros(m, np.int64)
        n_states = np.zeros(m, np.int64)
        for row in range(m):
            c, path, ns = solved[inverse[row]]
            cost[row] = c
            n_states[row] = ns
            if path:
                p = np.asarray(path, dtype=np.int64)
                if refl[row]:
                    p = reflect[p]  # type: ignore[index]
                if mirr[row]:
                    p = mirror[p]  # type: ignore[index]
                paths[row, : len(p)] = p
                length[row] = len(p)
        sup = np.isfinite(cost) & (-cost >= c_min)
        manifest = {
            "scenario": model.scenario,
            "grid": grid,
            "max_len": max_len,
            "cell": cell,
            "sectors": sectors,
            "c_min": c_min,
            "contact": model.contact.name,
            "robot_radius": model.robot_radius,
            "object_radius": model.object_radius,
            "action_set": model.action_set.to_dict(),
            "outcome_model": model.to_dict(),
            "search": {"algorithm": "layered branch-and-bound DP on the pose lattice", "symmetry": bool(symmetry),
                       "canonical_problems": len(problems)},
            "counts": {"points": int(m), "with_cycle": int(np.isfinite(cost).sum()), "super_reversible": int(sup.sum())},
        }
        arrays = {
            "points": np.stack([ix * grid, iy * grid], axis=1).astype(np.float64),
            "action": act.astype(np.int64),
            "cost": cost,
            "paths": paths,
            "length": length,
            "super_reversible": sup,
            "n_states": n_states,
        }
        table = cls(manifest, arrays)
        table.build_seconds = time.perf_counter() - t0
        return table

    build_seconds: float = 0.0

    # -- files ---------------------------------------------------------------------------

    def save(self, path: Path | str, *, force: bool = False) -> Path:
        """Write the table (revtool model file, kind "cycle-table") atomically."""
        arrays: dict[str, np.ndarray] = {
            "points": self.points, "action": self.action, "cost": self.cost, "paths": self.paths.astype(np.int8),
            "length": self.length, "super_reversible": self.super_reversible, "n_states": self.n_states,
        }
        manifest = {k: v for k, v in self.manifest.items() if k not in ("format", "format_version", "kind",
                                                                         "revtool_version", "arrays", "arrays_sha256")}
        return save_model(path, KIND, manifest, arrays, force=force)

    @classmethod
    def load(cls, path: Path | str, *, scenario: str | None = None, grid: float | None = None) -> CycleTable:
        """Read a table; reject one made for another scenario or grid (``ModelFileError``)."""
        manifest, arrays = load_model(path, KIND)
        table = cls.from_manifest(manifest, arrays, str(path))
        if scenario is not None and table.scenario != scenario:
            raise ModelFileError(f"{path}: cycle table was built for scenario {table.scenario!r}, not {scenario!r}")
        if grid is not None and not math.isclose(table.grid, grid, rel_tol=0, abs_tol=1e-12):
            raise ModelFileError(f"{path}: cycle table has a {table.grid} m grid, not {grid} m")
        return table

    @classmethod
    def from_manifest(cls, manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str) -> CycleTable:
        """The table held by a verified file's ``(manifest, arrays)`` (validated by :mod:`revtool.files.modelkinds`).

        The table carries the outcome model it was searched on, contact model included
        (``manifest["contact"]`` names it); the RMM simulates with that one.
        """
        check_cycle_table(manifest, arrays, source)
        try:
            return cls(manifest, arrays)
        except (RevtoolError, KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
            raise ModelFileError(f"{source}: {err}") from err

    # -- queries -------------------------------------------------------------------------

    def _aid(self, action: str) -> int:
        try:
            return self.action_set.names.index(action)
        except ValueError:
            raise ModelError(f"unknown action {action!r} (actions: {', '.join(self.action_set.names)})") from None

    @staticmethod
    def relative(robot_pose: Sequence[float], object_pos: Sequence[float]) -> tuple[float, float]:
        """Object position in the robot frame."""
        x, y, th = (float(v) for v in robot_pose)
        dx, dy = float(object_pos[0]) - x, float(object_pos[1]) - y
        c, s = math.cos(th), math.sin(th)
        return c * dx + s * dy, -s * dx + c * dy

    def moves_object(self, robot_pose: Sequence[float], object_pos: Sequence[float], action: str) -> bool:
        """Whether the nominal model predicts that ``action`` moves the object."""
        a = self._aid(action)
        rx, ry = self.relative(robot_pose, object_pos)
        v = self.action_set.vectors()[a]
        m = self.model
        _, _, _, ox, oy, _, _ = step(0.0, 0.0, 0.0, rx, ry, v[0], 0.0, v[1], r_robot=m.robot_radius,
                                     r_object=m.object_radius, slide=m.slide_mean[a], push=m.contact)
        return bool(float(ox) != rx or float(oy) != ry)

    def _cycle(self, row: int) -> Cycle:
        c = float(self.cost[row])
        if not math.isfinite(c):
            return Cycle((), -math.inf, False)
        names = self.action_set.names
        path = tuple(names[int(i)] for i in self.paths[row, : self.length[row]])
        return Cycle(path, -c, bool(self.super_reversible[row]))

    def _rows(self, a: int, rx: float, ry: float) -> np.ndarray:
        rows = np.flatnonzero(self.action == a)
        d = np.hypot(self.points[rows, 0] - rx, self.points[rows, 1] - ry)
        return rows[np.argsort(d, kind="stable")]

    def lookup(self, robot_pose: Sequence[float], object_pos: Sequence[float], action: str) -> Cycle | None:
        """The best cycle at the analyzed point nearest to the object's relative position.

        None when the action does not move the object (nothing to undo); a Cycle with
        ``cost = −inf`` and an empty path when no cycle of <= max_len actions exists.
        """
        a = self._aid(action)
        if not self.moves_object(robot_pose, object_pos, action):
            return None
        rx, ry = self.relative(robot_pose, object_pos)
        row = self._index.get((a, round(rx / self.grid), round(ry / self.grid)))
        if row is None:
            rows = self._rows(a, rx, ry)
            if not len(rows):
                return None
            row = int(rows[0])
        return self._cycle(int(row))

    def candidates(self, robot_pose: Sequence[float], object_pos: Sequence[float], action: str, k: int = 32) -> list[Cycle]:
        """Distinct cycles of the ``k`` analyzed points nearest to the object (nearest first)."""
        a = self._aid(action)
        rx, ry = self.relative(robot_pose, object_pos)
        out: list[Cycle] = []
        seen: set[tuple[str, ...]] = set()
        for row in self._rows(a, rx, ry)[:k]:
            cyc = self._cycle(int(row))
            if cyc.found and cyc.path not in seen:
                seen.add(cyc.path)
                out.append(cyc)
        return out

    def summary(self) -> dict[str, Any]:
        names = self.action_set.names
        per = {}
        for a in np.unique(self.action):
            m = self.action == a
            c = self.cost[m]
            fin = np.isfinite(c)
            per[names[int(a)]] = {
                "points": int(m.sum()),
                "with_cycle": int(fin.sum()),
                "super_reversible": int(self.super_reversible[m].sum()),
                "median_cost": float(np.median(c[fin])) if fin.any() else None,
            }
        return {
            "scenario": self.scenario,
            "grid": self.grid,
            "max_len": self.max_len,
            "points": len(self.action),
            "with_cycle": int(np.isfinite(self.cost).sum()),
            "super_reversible": int(self.super_reversible.sum()),
            "per_action": per,
            "outcome_model": self.model.source,
        }


__all__ = ["DEFAULT_GRID", "KIND", "Cycle", "CycleTable", "analyzed_points"]
