"""Movement patterns (Fig. 4.2, App. A, §4.1.2; docs/collect.md): which action the robot takes next.

A pattern is an iterator factory: ``make_pattern(name, scenario, rng, model=...)`` returns
an object with ``next_action() -> str | tuple[float, float]`` (an action label of the
scenario, or a continuous vector ``[m_trans, m_rot]``). Patterns draw from their own
generator, so changing the noise settings does not change the action sequence.

- ``pairs`` (Fig. 4.2): a random action, its reverse, a random action; repeat.
- ``model-pairs`` (App. A §III.a): the forward action of an arbitrary reversibility of a
  given model, its reverse, a random action; repeat. The model is either a revtool model
  file (a zip of ``manifest.json`` + ``arrays.npz``, read here directly because sim_logger
  imports no revtool model code) or a callable ``chooser(rng) -> action label``. From a file the
  forward actions are the array ``a_fwd`` (action ids into the manifest's action list,
  one per reversibility; also accepted: ``fwd_action``, ``action_fwd``); the reverse of a
  forward action is the manifest's ``reverse`` table (``actions.reverse`` also accepted),
  else the scenario's. For workers on other machines the file's contents travel as a
  :class:`ModelBytes` (its name and bytes) instead of a path they could not resolve.
- ``continuous`` (§4.1.2): translation or rotation with equal probability,
  ``m_trans ~ U[-trans_max, trans_max]`` or ``m_rot ~ U[-rot_max, rot_max]`` (scenario
  ``[patterns.continuous]``, default 1 m and 1.57 rad). The thesis room allowed
  collision-free random motion; a random walk of 10^4 such motions drifts into any room's
  walls, so with ``keep_clear > 0`` (``scitos-room-v1``: 0.1 m) a motion whose swept body
  (a circle of the robot's footprint radius) would come closer than ``keep_clear`` to an
  obstacle is redrawn, up to 20 times (the world's ground-truth geometry; data
  acquisition only — the log still records every collision that happens).
- ``random`` (data acquisition for §4.2): a uniformly random action every step.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim_logger.errors import PatternError
from sim_logger.scenario import Scenario

PATTERNS = ("pairs", "model-pairs", "continuous", "random")

Action = str | tuple[float, float]


@dataclass(frozen=True)
class ModelBytes:
    """A model file's name and contents: what a remote worker gets instead of a path."""

    name: str
    data: bytes

    @classmethod
    def read(cls, path: str | Path) -> ModelBytes:
        p = Path(path)
        if not p.is_file():
            raise PatternError(f"{p}: no such model file")
        try:
            return cls(p.name, p.read_bytes())
        except OSError as err:
            raise PatternError(f"{p}: cannot read the model file ({err.strerror or err})") from err
Chooser = Callable[[np.random.Generator], str]


class Pattern:
    """Base class: ``next_action()`` yields the next action; ``name`` is the pattern id."""

    name = ""

    def __init__(self, scenario: Scenario, rng: np.random.Generator) -> None:
        self.scenario = scenario
        self.rng = rng
        self.names = scenario.action_names
        self.draw_ahead = False  # the generator is this pattern's alone: drawn_ahead() may draw a block
        self._ahead: list[int] = []  # indices drawn ahead, the next last (drawn_ahead)

    def random_action(self) -> str:
        return self.names[int(self.rng.integers(len(self.names)))]

    #: How many action indices :meth:`drawn_ahead` draws at once.
    BLOCK = 256

    def drawn_ahead(self) -> str:
        """:meth:`random_action`, with :attr:`draw_ahead` (``make_pattern(..., own_rng=True)``:
        nothing but this pattern draws from its generator) :attr:`BLOCK` indices in one call.
        numpy's ``Generator.integers(n)`` gives the same values one by one or as one array
        (each bounded int64 draw takes its own 64-bit output; tests/test_sim.py), so the
        actions are the same; only the generator's state runs up to a block ahead, which is
        why a generator shared with other draws (the coverage acquisition's) must not. One
        scalar draw costs microseconds of argument handling."""
        if not self.draw_ahead:
            return self.random_action()
        ahead = self._ahead
        if not ahead:
            ahead.extend(reversed(self.rng.integers(len(self.names), size=self.BLOCK).tolist()))
        return self.names[ahead.pop()]

    def next_action(self, world: Any = None) -> Action:  # pragma: no cover - abstract
        """The next action; ``world`` (a :class:`sim_logger.world.World`) is optional context."""
        raise NotImplementedError

    def reverse_of(self, name: str, table: dict[str, str] | None = None) -> str:
        rev = table if table is not None else self.scenario.reverse
        if name not in rev:
            raise PatternError(f"pattern {self.name}: action {name!r} has no reverse in scenario {self.scenario.id}")
        return rev[name]


class Pairs(Pattern):
    """Fig. 4.2: random action, its reverse, random action."""

    name = "pairs"

    def __init__(self, scenario: Scenario, rng: np.random.Generator) -> None:
        super().__init__(scenario, rng)
        missing = [a for a in self.names if a not in scenario.reverse]
        if missing:
            raise PatternError(f"pattern pairs: actions {missing} of {scenario.id} have no reverse")
        self._i = 0
        self._last = ""

    def next_action(self, world: Any = None) -> str:
        phase = self._i % 3
        self._i += 1
        if phase == 1:
            self._last = self.reverse_of(self._last)
        else:
            self._last = self.drawn_ahead()
        return self._last


class ModelPairs(Pattern):
    """App. A: forward action of an arbitrary reversibility of a model, its reverse, a random action."""

    name = "model-pairs"

    def __init__(self, scenario: Scenario, rng: np.random.Generator, model: str | Path | ModelBytes | Chooser | None) -> None:
        super().__init__(scenario, rng)
        if model is None:
            raise PatternError("pattern model-pairs: needs a model (--model FILE: a revtool reversibility model)")
        self._reverse: dict[str, str] = dict(scenario.reverse)
        if callable(model):
            self._choose: Chooser = model
        else:
            fwd, reverse = read_model_forward_actions(model if isinstance(model, ModelBytes) else Path(model))
            bad = sorted(set(fwd) - set(self.names))
            if bad:
                raise PatternError(f"{model}: model actions {bad} are not actions of {scenario.id} ({', '.join(self.names)})")
            if reverse:
                self._reverse.update({k: v for k, v in reverse.items() if k in self.names and v in self.names})
            self._fwd = fwd
            self._choose = lambda r: self._fwd[int(r.integers(len(self._fwd)))]
        self._i = 0
        self._last = ""

    def next_action(self, world: Any = None) -> str:
        phase = self._i % 3
        self._i += 1
        if phase == 0:
            a = self._choose(self.rng)
            if a not in self.names:
                raise PatternError(f"pattern model-pairs: chooser returned {a!r}, not an action of {self.scenario.id}")
            self._last = a
        elif phase == 1:
            self._last = self.reverse_of(self._last, self._reverse)
        else:
            self._last = self.random_action()
        return self._last


def read_model_forward_actions(path: Path | ModelBytes) -> tuple[list[str], dict[str, str]]:
    """Forward action labels of every reversibility in a revtool model file, and its reverse table.

    Format (revtool/files/modelfile.py): a zip holding ``manifest.json`` and ``arrays.npz``
    (loaded with ``allow_pickle=False``). The action names come from
    ``manifest["actions"]`` (a list of names or of ``{"name": ...}``, or
    ``{"actions": [...], "reverse": {...}}`` as ActionSet.to_dict writes).
    """
    if isinstance(path, ModelBytes):
        source: Path | io.BytesIO = io.BytesIO(path.data)
        path = Path(path.name)
    elif not path.is_file():
        raise PatternError(f"{path}: no such model file")
    else:
        source = path
    try:
        with zipfile.ZipFile(source) as zf:
            manifest = json.loads(_member(zf, "manifest.json", 16 << 20, path).decode("utf-8"))
            npz = _member(zf, "arrays.npz", 4 << 30, path)
        arrays = {}
        with zipfile.ZipFile(io.BytesIO(npz)) as inner:
            for name in ("a_fwd", "fwd_action", "action_fwd"):
                if f"{name}.npy" in inner.namelist():
                    with inner.open(_checked(inner.getinfo(f"{name}.npy"), 1 << 30, path)) as fh:
                        arrays[name] = _small_npy(fh, path)
                    break
    except PatternError:
        raise
    except (zipfile.BadZipFile, KeyError, ValueError, OSError, UnicodeDecodeError, EOFError, RuntimeError,
            NotImplementedError, RecursionError, OverflowError, zlib.error) as err:
        raise PatternError(f"{path}: not a readable revtool model file ({type(err).__name__}: {err})") from err
    if not isinstance(manifest, dict):
        raise PatternError(f"{path}: manifest.json is not an object")
    names, reverse = _manifest_actions(manifest, path)
    key = next((k for k in ("a_fwd", "fwd_action", "action_fwd") if k in arrays), None)
    if key is None:
        raise PatternError(f"{path}: model has no forward-action array (expected 'a_fwd'; arrays: {sorted(arrays)})")
    ids = np.asarray(arrays[key]).reshape(-1)
    if ids.size == 0:
        raise PatternError(f"{path}: model holds no reversibilities")
    if not np.issubdtype(ids.dtype, np.integer) or ids.min() < 0 or ids.max() >= len(names):
        raise PatternError(f"{path}: {key}: action ids must be integers in 0..{len(names) - 1}")
    return [names[int(i)] for i in ids], reverse


def _checked(info: zipfile.ZipInfo, cap: int, path: Path) -> zipfile.ZipInfo:
    """A zip member whose flags and declared size are sane (checked before it is read)."""
    if info.flag_bits & 0x1 or info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise PatternError(f"{path}: member {info.filename!r} is encrypted or compressed in a way revtool never writes")
    if info.file_size > cap or info.file_size > 1032 * info.compress_size + 1024:
        raise PatternError(f"{path}: member {info.filename!r} declares {info.file_size} bytes (damaged or too large)")
    return info


def _member(zf: zipfile.ZipFile, name: str, cap: int, path: Path) -> bytes:
    return zf.read(_checked(zf.getinfo(name), cap, path))


def _small_npy(fh: Any, path: Path) -> np.ndarray:
    """An ``.npy`` read after its header: integers, at most 10^8 of them (never allocated first)."""
    major, _ = np.lib.format.read_magic(fh)
    read = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
    shape, fortran, dtype = read(fh, max_header_size=10_000)
    count = int(np.prod(shape)) if shape else 1
    if dtype.kind not in "iu" or dtype.hasobject or count > 10**8:
        raise PatternError(f"{path}: the forward-action array is {dtype} {shape}, not up to 10^8 integers")
    data = fh.read(count * dtype.itemsize)
    if len(data) != count * dtype.itemsize:
        raise PatternError(f"{path}: the forward-action array is truncated")
    return np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")


def _manifest_actions(manifest: dict[str, Any], path: Path) -> tuple[list[str], dict[str, str]]:
    acts: Any = manifest.get("actions")
    reverse: Any = manifest.get("reverse", {})
    if isinstance(acts, dict):
        reverse = acts.get("reverse", reverse)
        acts = acts.get("actions")
    if not isinstance(acts, list) or not acts:
        raise PatternError(f"{path}: manifest has no 'actions' list")
    names = [a["name"] if isinstance(a, dict) and "name" in a else a for a in acts]
    if not all(isinstance(n, str) for n in names):
        raise PatternError(f"{path}: manifest 'actions' must be names or {{'name': ...}} entries")
    if not isinstance(reverse, dict):
        reverse = {}
    return names, {str(k): str(v) for k, v in reverse.items()}


class Continuous(Pattern):
    """§4.1.2: translation or rotation with equal probability, uniform magnitude."""

    name = "continuous"

    def draw(self) -> tuple[float, float]:
        trans_max, rot_max = self.scenario.continuous
        if self.rng.random() < 0.5:
            return (float(self.rng.uniform(-trans_max, trans_max)), 0.0)
        return (0.0, float(self.rng.uniform(-rot_max, rot_max)))

    def next_action(self, world: Any = None) -> tuple[float, float]:
        keep = self.scenario.keep_clear
        a = self.draw()
        if keep <= 0.0 or world is None:
            return a
        for _ in range(MAX_REDRAWS):
            if _clear(world, a, keep):
                return a
            a = self.draw()
        return a


MAX_REDRAWS = 20


def _clear(world: Any, action: tuple[float, float], keep: float) -> bool:
    """Whether the footprint circle stays ``keep`` away from obstacles along the motion."""
    x, y, yaw = world.pose
    need = world._footprint + keep
    obj = world.object_position
    extra = (obj[0], obj[1], world.scenario.object.radius) if obj is not None else None
    trans = action[0]
    n = max(1, math.ceil(abs(trans) / 0.05))
    c, s = math.cos(yaw), math.sin(yaw)
    for k in range(n + 1):
        d = trans * k / n
        if world.caster.clearance(x + c * d, y + s * d, extra) < need:
            return False
    return True


class Random(Pattern):
    """A uniformly random discrete action every step."""

    name = "random"

    def next_action(self, world: Any = None) -> str:
        return self.drawn_ahead()


def make_pattern(name: str, scenario: Scenario, rng: np.random.Generator, *,
                 model: str | Path | ModelBytes | Chooser | None = None, own_rng: bool = False) -> Pattern:
    """The pattern ``name`` (one of :data:`PATTERNS`) for ``scenario``. ``own_rng``: nothing
    else draws from ``rng``, so ``pairs`` and ``random`` may draw their actions a block ahead
    (the same actions: :meth:`Pattern.drawn_ahead`)."""
    if name in ("pairs", "random"):
        pat: Pattern = Pairs(scenario, rng) if name == "pairs" else Random(scenario, rng)
        pat.draw_ahead = own_rng
        return pat
    if name == "model-pairs":
        return ModelPairs(scenario, rng, model)
    if name == "continuous":
        from sim_logger.scenario import check_physics_steps

        check_physics_steps(scenario.robot, scenario.physics, [("patterns.continuous (trans_max, rot_max)",
                                                                 *scenario.continuous)], f"{scenario.source or scenario.id}: ")
        return Continuous(scenario, rng)
    raise PatternError(f"unknown pattern {name!r} (valid: {', '.join(PATTERNS)})")


__all__ = ["PATTERNS", "Continuous", "ModelBytes", "ModelPairs", "Pairs", "Pattern", "Random", "make_pattern",
           "read_model_forward_actions"]
