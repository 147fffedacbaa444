"""Numpy-only runtime for a robot's safety governor: ``load(path).assess(state, action)``.

Runs the two assessor kinds ``revtool learn`` writes (:data:`revtool.files.modelkinds.ASSESSORS`):
a reversibility model (:class:`RuntimeModel`, below) and a contact model
(:class:`RuntimeContactModel`: the contact assessor of :mod:`revtool.reversibility.contact`,
``revtool learn --assessor contact``); :func:`load` returns the one the file holds, and both
answer ``assess`` / ``assess_many`` with the records of :mod:`revtool.core.assessment`.

Reads a reversibility model in any of its forms — the model file (zip of manifest.json +
arrays.npz, checksum verified), or what ``revtool export`` writes (``.json`` or ``.npz``,
schema in docs/export.md) — and answers ``assess(state, action)`` with the
:class:`revtool.core.assessment.Assessment` that ``ReversibilityModel.assess`` gives (Fig. 4.3:
reversibilities with ``a_fwd = action`` and ``d_orig < ε_orig``, ranked, weights 1/i^p,
``v_rev`` = weighted mean of their ``d_rev``; verdict ``v_rev > ε_rev``). ``irreversibility``
is NaN when no reversibility is selected (no prediction); ``undo`` is the tuple of actions
that undo ``action`` (its reverse). The answer unpacks as ``(irreversibility, undo_path)``
(docs/design.md, 'Model file'), so ``v, undo = m.assess(s, a)`` works as before.

:func:`read_reversibility` is the one reader of reversibility models: ``load`` here and
``ReversibilityModel.load`` both build from the record it returns
(:func:`revtool.files.modelkinds.reversibility_content`), so the two cannot answer differently.
Formats without a checksum (model format 1.0.0, export version 1) are refused unless the
caller passes ``allow_unsigned=True`` (then an :class:`~revtool.core.errors.UnsignedModelWarning`).

Imports only numpy and the standard library (a test checks ``sys.modules``), so it runs
on a robot without scipy, scikit-learn, matplotlib, rosbags or typer.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core import assess_core as core
from revtool.core.assessment import Assessment, Assessments, ModelFreeAssessment
from revtool.core.errors import ModelError, ModelFileError
from revtool.files import modelfile, modelkinds

EXPORT_FORMAT = "revtool-export"
# Export history: 1 — first release; 2 — ``"sha256"``: content_sha256 of manifest + arrays.
EXPORT_VERSION = 2
MODEL_FORMAT = modelfile.FORMAT_NAME
MANIFEST_ARRAY = "__manifest__"
AVAILABLE_LAG = 3
"""A reversibility of rows (k, k+1) is usable from row k + 3 (revtool.reversibility.memory.AVAILABLE_LAG; a test checks)."""
UNIT_NAMES = {1.0: "m", 100.0: "cm", 1000.0: "mm"}


def units_of(scale: float) -> str:
    """Units of states read as metres x ``scale``.

    >>> units_of(1000.0), units_of(1.0), units_of(50.0)
    ('mm', 'm', 'm x 50')
    """
    return UNIT_NAMES.get(float(scale), f"m x {float(scale):g}")


def content_sha256(manifest: Any, arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 of an export's content: the manifest as canonical JSON, then every array
    (sorted by name) as name, dtype, shape and C-order bytes (NaN canonical).

    >>> import numpy as np
    >>> a = content_sha256({"kind": "x"}, {"v": np.array([1.0, np.nan])})
    >>> a == content_sha256({"kind": "x"}, {"v": np.array([1.0, np.nan])}), len(a)
    (True, 64)
    """
    h = hashlib.sha256(json.dumps(manifest, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8"))
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        if a.dtype.kind == "f":
            a = np.where(np.isnan(a), np.nan, a).astype(a.dtype)
        h.update(f"\0{name}\0{a.dtype.str}\0{list(a.shape)}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _decode_array(name: str, spec: Any, want: tuple[np.dtype[Any], tuple[int, ...]], source: str) -> np.ndarray:
    """One JSON-encoded array, checked against the manifest's declaration before it is built."""
    where = f"{source}: array {name!r}"
    if not isinstance(spec, dict) or not isinstance(spec.get("data"), list):
        raise ModelFileError(f"{where}: expected {{\"dtype\", \"shape\", \"data\": [...]}}")
    dtype, shape = want
    try:
        got = np.dtype(spec.get("dtype"))
    except (TypeError, ValueError):
        got = None
    if got != dtype or spec.get("shape") != list(shape):
        raise ModelFileError(f"{where}: is {spec.get('dtype')!r} {spec.get('shape')!r}, the manifest says {dtype} {list(shape)}")
    data = spec["data"]
    if len(data) != math.prod(shape):
        raise ModelFileError(f"{where}: holds {len(data)} values for shape {list(shape)}")
    if dtype.kind == "f":
        special = {None: math.nan, "inf": math.inf, "-inf": -math.inf}
        ok = all((isinstance(v, int | float) and not isinstance(v, bool)) or v in special for v in data)
        values: list[Any] = [special[v] if not isinstance(v, int | float) else v for v in data] if ok else []
    elif dtype.kind == "b":
        ok, values = all(isinstance(v, bool) for v in data), data
    else:
        ok, values = all(isinstance(v, int) and not isinstance(v, bool) for v in data), data
    if not ok:
        raise ModelFileError(f"{where}: holds a value that is not a {dtype}")
    try:
        return np.asarray(values, dtype=dtype).reshape(shape)
    except (OverflowError, ValueError, TypeError) as err:
        raise ModelFileError(f"{where}: holds a value outside {dtype} ({err})") from err


def _export_head(head: Any, source: str) -> tuple[dict[str, Any], dict[str, tuple[np.dtype[Any], tuple[int, ...]]]]:
    """The checked head of an export: (the model manifest, its declared arrays)."""
    modelfile.versioned(head, source, name=EXPORT_FORMAT, newest=EXPORT_VERSION, what="revtool export")
    manifest = head.get("manifest")
    modelfile.check_header(manifest, source)
    assert isinstance(manifest, dict)  # check_header refuses anything else
    return manifest, modelfile.declared_arrays(manifest, source)


def _check_content(head: dict[str, Any], manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str,
                   allow_unsigned: bool) -> None:
    if head["version"] >= 2 or "sha256" in head:
        if head.get("sha256") != content_sha256(manifest, arrays):
            raise ModelFileError(f"{source}: checksum mismatch: the export was modified or damaged")
    else:  # version 1: no checksum at all
        modelfile.unsigned(source, f"export version {head['version']} has no checksum", allow_unsigned)


def read_any(path: Path | str, *, allow_unsigned: bool = False) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(manifest, arrays)`` of a model file, an exported .json or an exported .npz, verified.

    ``allow_unsigned``: also read a model file of format 1.0.0 or an export of version 1
    (no checksum covers them), with an :class:`~revtool.core.errors.UnsignedModelWarning`.

    >>> import tempfile
    >>> from pathlib import Path
    >>> from revtool.reversibility import ReversibilityModel
    >>> from revtool.reversibility.synthetic import khepera_like
    >>> path = ReversibilityModel.fit(khepera_like(300, seed=1)).save(Path(tempfile.mkdtemp()) / "k.rmodel")
    >>> manifest, arrays = read_any(path)
    >>> manifest["kind"], arrays["s_init"].shape
    ('reversibility', (144, 8))
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ModelFileError(f"{src}: no such file")
    with path.open("rb") as fh:
        magic = fh.read(4)
    if magic[:2] == b"PK" and not _is_export_npz(path):
        return modelfile.load(path, allow_unsigned=allow_unsigned)
    size = path.stat().st_size
    cap = 4 * modelfile.max_array_bytes() + modelfile.MAX_MANIFEST_BYTES
    if size > cap:
        raise ModelFileError(f"{src}: {size} bytes, over the cap of {cap} for an export (REVTOOL_MAX_MODEL_BYTES raises it)")
    raw = path.read_bytes()
    if magic[:2] != b"PK" and not raw.lstrip()[:1] == b"{":
        raise ModelFileError(f"{src}: not a revtool model file or export (neither a zip nor a JSON object)")
    if magic[:2] != b"PK":
        head = modelfile.parse_json(raw, src, "damaged JSON export")
        manifest, declared = _export_head(head, src)
        specs = head.get("arrays")
        if not isinstance(specs, dict):
            raise ModelFileError(f"{src}: export field 'arrays' must be an object, got {type(specs).__name__}")
        extra = sorted(set(specs) - set(declared))
        missing = sorted(set(declared) - set(specs))
        if extra or missing:
            raise ModelFileError(f"{src}: export arrays differ from the manifest's (unexpected {extra}, missing {missing})")
        arrays = {n: _decode_array(n, specs[n], declared[n], src) for n in declared}
        _check_content(head, manifest, arrays, src, allow_unsigned)
        return manifest, arrays
    arrays = modelfile.read_npz(raw, src)
    if MANIFEST_ARRAY not in arrays:
        raise ModelFileError(f"{src}: not a revtool export (no {MANIFEST_ARRAY} array)")
    blob = arrays.pop(MANIFEST_ARRAY)
    if blob.dtype != np.uint8 or blob.ndim != 1 or blob.size > modelfile.MAX_MANIFEST_BYTES:
        raise ModelFileError(f"{src}: damaged export manifest ({MANIFEST_ARRAY} must be a uint8 vector of JSON)")
    head = modelfile.parse_json(blob.tobytes(), src, "damaged export manifest")
    manifest, declared = _export_head(head, src)
    for name, (dtype, shape) in declared.items():
        if name not in arrays:
            raise ModelFileError(f"{src}: damaged export (array {name!r} is missing)")
        if arrays[name].dtype != dtype or arrays[name].shape != shape:
            raise ModelFileError(f"{src}: array {name!r} is {arrays[name].dtype} {arrays[name].shape}, "
                                 f"the manifest says {dtype} {shape}")
    if set(arrays) - set(declared):
        raise ModelFileError(f"{src}: unexpected array(s) {sorted(set(arrays) - set(declared))} in the export")
    _check_content(head, manifest, arrays, src, allow_unsigned)
    return manifest, arrays


def _is_export_npz(path: Path) -> bool:
    """A zip holding ``__manifest__.npy`` (an exported npz) rather than ``manifest.json``."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            return f"{MANIFEST_ARRAY}.npy" in zf.namelist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        return False


def reversibility_content(manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str) -> modelkinds.ReversibilityContent:
    """The validated content of a reversibility model's ``(manifest, arrays)`` (another kind refused).

    >>> import tempfile
    >>> from pathlib import Path
    >>> from revtool.reversibility import ReversibilityModel
    >>> from revtool.reversibility.synthetic import khepera_like
    >>> path = ReversibilityModel.fit(khepera_like(300, seed=1)).save(Path(tempfile.mkdtemp()) / "k.rmodel")
    >>> manifest, arrays = read_any(path)
    >>> arrays["d_rev"] = arrays["d_rev"] * 0  # an edited d_rev no longer matches d(s_init, s_final)
    >>> reversibility_content(manifest, arrays, "k.rmodel")
    Traceback (most recent call last):
    ...
    revtool.core.errors.ModelFileError: k.rmodel: array 'd_rev' does not match d(s_init, s_final) under the model's euclidean distance in 144 of 144 rows (row 0: stored 0, computed 1.5648); the arrays were edited or damaged
    """
    if manifest.get("kind") != modelkinds.REVERSIBILITY:
        raise wrong_kind(manifest, arrays, source, modelkinds.REVERSIBILITY)
    return modelkinds.reversibility_content(manifest, arrays, source)


class WrongKind(ModelFileError):
    """A model file of another kind than the reader wants; it carries what was read (``kind``,
    ``manifest``, ``arrays``), so :func:`load` runs a contact model without reading it twice."""

    def __init__(self, message: str, kind: Any, manifest: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        super().__init__(message)
        self.kind, self.manifest, self.arrays = kind, manifest, arrays


def wrong_kind(manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str, want: str) -> WrongKind:
    """The one refusal of a model file of another kind than ``want`` (e.g. a contact model given to
    ``evaluate --model``): ``k.cmodel: holds a 'contact' model, expected a 'reversibility' model (...)``.

    >>> str(wrong_kind({"kind": "qtable"}, {}, "q.rvt", "reversibility"))
    "q.rvt: holds a 'qtable' model, expected a 'reversibility' model (the runtime assesses 'reversibility' and 'contact' models)"
    """
    got = manifest.get("kind")
    hint = {modelkinds.CONTACT: "a contact assessor: revtool.runtime.load runs it",
            modelkinds.REVERSIBILITY: "a reversibility model: revtool.runtime.load and evaluate --model run it"}.get(
        got if isinstance(got, str) else "", f"the runtime assesses {' and '.join(map(repr, modelkinds.ASSESSORS))} models")
    return WrongKind(f"{source}: holds a {got!r} model, expected a {want!r} model ({hint})", got, manifest, arrays)


def contact_content(manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str) -> modelkinds.ContactContent:
    """The validated content of a contact model's ``(manifest, arrays)`` (another kind refused).

    >>> import tempfile
    >>> from pathlib import Path
    >>> from revtool.reversibility.contact import ContactAssessor
    >>> ca = ContactAssessor(("F", "B"), {"F": "B", "B": "F"}, n_channels=3, near=10.0, scale=1000.0, vectors=[(0.1, 0), (-0.1, 0)])
    >>> ca.add([50.0, 20.0, 90.0], "F", True)
    >>> manifest, arrays = read_any(ca.save(Path(tempfile.mkdtemp()) / "c.cmodel"))
    >>> arrays["contact_near"] = arrays["contact_near"] & False  # a contact without a near channel cannot be
    >>> contact_content(manifest, arrays, "c.cmodel")
    Traceback (most recent call last):
    ...
    revtool.core.errors.ModelFileError: c.cmodel: array 'contact_near': row 0 has no near channel (the closest reading is always near)
    """
    if manifest.get("kind") != modelkinds.CONTACT:
        raise wrong_kind(manifest, arrays, source, modelkinds.CONTACT)
    return modelkinds.contact_content(manifest, arrays, source)


def _guarded(path: Path | str, read: Callable[[], Any]) -> Any:
    """``read()``; only ModelFileError escapes (naming ``path``)."""
    try:
        return read()
    except ModelFileError:
        raise
    except Exception as err:  # a damaged file must never surface as another exception
        raise ModelFileError(f"{path}: damaged or not a revtool model ({type(err).__name__}: {err})") from err


def _read(path: Path | str, allow_unsigned: bool, content: Callable[[dict[str, Any], dict[str, np.ndarray], str], Any]) -> Any:
    """``content(manifest, arrays, source)`` of a verified file; only ModelFileError escapes."""
    return _guarded(path, lambda: content(*read_any(path, allow_unsigned=allow_unsigned), str(path)))


def read_contact(path: Path | str, *, allow_unsigned: bool = False) -> modelkinds.ContactContent:
    """The one reader of contact models (:func:`load`, ``ContactAssessor.load``): a model file or
    its export, verified and validated (:func:`revtool.files.modelkinds.contact_content`).

    >>> import tempfile
    >>> from pathlib import Path
    >>> from revtool.reversibility.contact import ContactAssessor
    >>> ca = ContactAssessor(("F", "B"), {"F": "B", "B": "F"}, n_channels=3, near=10.0, scale=1000.0, vectors=[(0.1, 0), (-0.1, 0)])
    >>> ca.add([50.0, 20.0, 90.0], "F", True)
    >>> c = read_contact(ca.save(Path(tempfile.mkdtemp()) / "c.cmodel"))
    >>> c.names, c.near, c.contacts[0].tolist(), c.executed.tolist()
    (('F', 'B'), 10.0, [[inf, 20.0, inf]], [1, 0])
    """
    result: modelkinds.ContactContent = _read(path, allow_unsigned, contact_content)
    return result


def read_reversibility(path: Path | str, *, allow_unsigned: bool = False) -> modelkinds.ReversibilityContent:
    """The one reader of reversibility models (:func:`load`, ``ReversibilityModel.load``): a
    model file or its export, verified (:func:`read_any`) and validated
    (:func:`revtool.files.modelkinds.reversibility_content`).

    Raises only :class:`ModelFileError` (naming the file) for a missing, damaged, crafted
    or incompatible input: the file's own checks come first, and anything a damaged file
    still provokes below them is reported the same way.

    >>> import tempfile
    >>> from pathlib import Path
    >>> from revtool.reversibility import ReversibilityModel
    >>> from revtool.reversibility.synthetic import khepera_like
    >>> path = ReversibilityModel.fit(khepera_like(300, seed=1)).save(Path(tempfile.mkdtemp()) / "k.rmodel")
    >>> c = read_reversibility(path)
    >>> c.names, c.distance, c.s_init.shape, round(c.eps_rev, 3), c.params["exact"]
    (('F', 'B', 'L', 'R'), 'euclidean', (144, 8), 4.416, False)
    """
    result: modelkinds.ReversibilityContent = _read(path, allow_unsigned, reversibility_content)
    return result


class RuntimeModel:
    """A loaded reversibility model answering ``assess(state, action)``."""

    def __init__(self, manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str = "model") -> None:
        self._from(reversibility_content(manifest, arrays, source))

    @classmethod
    def from_content(cls, content: modelkinds.ReversibilityContent) -> RuntimeModel:
        """The runtime model of a validated content record (:func:`read_reversibility`)."""
        model = cls.__new__(cls)
        model._from(content)
        return model

    def _from(self, c: modelkinds.ReversibilityContent) -> None:
        self.names = c.names
        self.reverse_ids = c.reverse_ids
        self.eps_orig = c.eps_orig
        self.eps_rev = c.eps_rev
        # per-action thresholds (the per-action predictors, model version 2), by action id; None: one pair
        self.eps_orig_per_action = c.eps_orig_per_action
        self.eps_rev_per_action = c.eps_rev_per_action
        self.predictor = str(c.params["predictor"]) if "predictor" not in c.manifest else str(c.manifest["predictor"])
        self.power = c.power
        self.distance = c.distance
        self.channels = c.channels
        self.scale = c.scale
        self.s_init = c.s_init
        self.a_fwd = c.a_fwd
        self.d_rev = c.d_rev
        self.weights = c.dist.weights
        self.dist = c.dist
        self.available_from = np.zeros(len(self.a_fwd), dtype=np.int64)
        self.time = 0  # rows observed (observe) = the row of the next step
        self._last: tuple[np.ndarray, int, np.ndarray, int] | None = None

    @property
    def units(self) -> str:
        """The states' units: readings = metres x :attr:`scale` (``"m"``, ``"cm"``, ``"mm"``, else
        ``"m x SCALE"``); a robot checks them against its own sensor readings."""
        return units_of(self.scale)

    @property
    def n_channels(self) -> int:
        return len(self.channels)

    def _distances(self, q: np.ndarray, idx: np.ndarray) -> np.ndarray:
        return self.dist.to_point(self.s_init[idx], q)

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.names

    def eps_orig_of(self, action: str | int) -> float:
        """ε_orig of ``action`` (its own for a per-action model)."""
        return core.threshold_of(self.eps_orig_per_action, self.eps_orig, self._action_id(action))

    def eps_rev_of(self, action: str | int) -> float:
        """ε_rev of ``action`` (its own for a per-action model)."""
        return core.threshold_of(self.eps_rev_per_action, self.eps_rev, self._action_id(action))

    def _action_id(self, action: str | int) -> int:
        return core.action_id(self.names, action)

    def _state(self, state: Any) -> np.ndarray:
        return core.check_state(state, len(self.channels))

    def _v_rev(self, q: np.ndarray, a: int) -> tuple[float, int]:
        """``(v_rev, n_selected)``; v_rev NaN when nothing is selected."""
        return core.select_vrev(self.s_init, self.a_fwd, self.d_rev, self.dist, q, a,
                                core.threshold_of(self.eps_orig_per_action, self.eps_orig, a), self.power,
                                available_from=self.available_from, t=self.time)

    def _undo(self, a: int) -> tuple[str, ...]:
        r = int(self.reverse_ids[a])
        return (self.names[r],) if r >= 0 else ()

    def assess(self, state: Any, action: str | int) -> ModelFreeAssessment:
        """The assessment of ``action`` in ``state``; unpacks as ``(irreversibility, undo_path)``."""
        q = self._state(state)
        a = self._action_id(action)
        v, n = self._v_rev(q, a)
        eps_rev = core.threshold_of(self.eps_rev_per_action, self.eps_rev, a)
        irreversible = None if v != v else bool(v > eps_rev)
        return ModelFreeAssessment(v, irreversible, self._undo(a), eps_rev, {"n_selected": n, "reward": eps_rev - v})

    def assess_many(self, states: Any, actions: Sequence[str | int] | np.ndarray) -> Assessments:
        """Many queries (one per row of ``states``), answered one at a time with numpy."""
        acts = list(np.asarray(actions).reshape(-1).tolist())
        s = np.asarray(states, dtype=np.float64)
        if not acts and s.size == 0:
            s = np.zeros((0, len(self.channels)))
        if s.ndim != 2 or len(s) != len(acts):
            raise ModelError(f"states of shape {s.shape} for {len(acts)} actions: expected ({len(acts)}, {len(self.channels)})")
        ids = [self._action_id(a) for a in acts]
        out = [self._v_rev(self._state(q), a) for q, a in zip(s, ids, strict=True)]
        v = np.array([x[0] for x in out], dtype=np.float64)
        eps = (np.array([self.eps_rev_per_action[a] for a in ids], dtype=np.float64)
               if self.eps_rev_per_action is not None else self.eps_rev)
        pred = core.decide(v, eps)
        undo_of = [self._undo(a) for a in range(len(self.names))]
        details: dict[str, Any] = {"n_selected": np.array([x[1] for x in out], dtype=np.int64), "reward": eps - v}
        if self.eps_rev_per_action is not None:
            details["eps_rev"] = eps
        return Assessments(v, pred, tuple(undo_of[a] for a in ids), self.eps_rev, details)

    def observe(self, state_before: Any, action: str | int, state_after: Any, episode: int = 0) -> bool:
        """Learn while acting: record one executed step (row :attr:`time`); a step that undoes
        the previous one of the same episode completes a reversibility, usable from the row
        after next (Fig. 4.3: the rule of ``online_assess``; the thresholds stay the model's).
        True when it completed one. So a robot running the model from row 0 and observing
        each step answers as ``revtool evaluate`` pre-loaded with this model does."""
        before, after = self._state(state_before), self._state(state_after)
        a = self._action_id(action)
        last, formed = self._last, False
        if last is not None and last[3] == int(episode) and int(self.reverse_ids[last[1]]) == a:
            k = self.time - 1  # the forward step's row
            d = self.dist.rowwise(after.reshape(1, -1), last[0].reshape(1, -1))
            self.s_init = np.concatenate([self.s_init, last[0].reshape(1, -1)])
            self.a_fwd = np.concatenate([self.a_fwd, np.array([last[1]], dtype=np.int64)])
            self.d_rev = np.concatenate([self.d_rev, np.asarray(d, dtype=np.float64).reshape(1)])
            self.available_from = np.concatenate([self.available_from, np.array([k + AVAILABLE_LAG], dtype=np.int64)])
            formed = True
        self._last = (before, a, after, int(episode))
        self.time += 1
        return formed

    def is_irreversible(self, state: Any, action: str | int) -> bool | None:
        """True/False by ε_rev, None when there is no prediction (``assess(...).irreversible``)."""
        return self.assess(state, action).irreversible


CONTACT_THRESHOLD = 0.5
"""A contact model's verdict: irreversibility 1.0 (contact predicted) or 0.0, compared with 0.5."""


def contact_hits(states: np.ndarray, contacts: np.ndarray, tol: float) -> np.ndarray:
    """(Q,) bool: some remembered contact (a row of ``contacts``, far channels +inf) has every
    channel at least as close in the state, within ``tol`` (``s_i <= c_i + tol``) — the contact
    assessor's one rule (revtool/reversibility/contact.py), used in process and here.

    >>> contact_hits(np.array([[5.0, 99.0], [30.0, 1.0]]), np.array([[10.0, np.inf]]), 0.0).tolist()
    [True, False]
    """
    if not len(contacts):
        return np.zeros(len(states), dtype=bool)
    ok = states[:, None, :] <= contacts[None, :, :] + tol  # (Q, M, D); +inf channels always pass
    hit: np.ndarray = ok.all(axis=2).any(axis=1)
    return hit


def near_row(state: np.ndarray, near: float) -> np.ndarray:
    """The remembered form of a contact felt in ``state``: its channels within ``near`` of the
    closest reading, the others +inf (far: whatever lies there does not matter).

    >>> near_row(np.array([50.0, 20.0, 25.0]), 10.0).tolist()
    [inf, 20.0, 25.0]
    """
    keep = state <= float(np.min(state)) + near
    row: np.ndarray = np.where(keep, state, np.inf)
    return row


class RuntimeContactModel:
    """A loaded contact model (kind ``contact``) answering ``assess(state, action)``.

    The contact assessor's rule (revtool/reversibility/contact.py, docs/export.md "A contact
    model's content"): action ``a`` is predicted to touch something in state ``s`` when some
    remembered contact of ``a`` has every near channel at least as close in ``s`` (within
    ``tol``); ``irreversibility`` 1.0 or 0.0 at :data:`CONTACT_THRESHOLD`, NaN (no prediction)
    while ``a`` was never executed; ``undo`` the reverse action; ``details["contacts"]`` the
    number of remembered contacts of ``a``. It learns while acting too (:meth:`observe`:
    a step's ``info`` with ``bumper`` or ``stalled``; :meth:`add`: a labelled step), exactly as
    :class:`~revtool.reversibility.contact.ContactAssessor`, which is this class plus learning
    from logs and saving.
    """

    kind = modelkinds.CONTACT

    def __init__(self, manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str = "model") -> None:
        self._from(contact_content(manifest, arrays, source))

    @classmethod
    def from_content(cls, content: modelkinds.ContactContent) -> RuntimeContactModel:
        """The runtime contact model of a validated content record (:func:`read_contact`)."""
        model = cls.__new__(cls)
        model._from(content)
        return model

    def _from(self, c: modelkinds.ContactContent) -> None:
        self._setup(c.names, c.reverse, c.channels, near=c.near, tol=c.tol, source=c.signal, scale=c.scale,
                    vectors=c.vectors)
        self.contacts = [np.array(x, dtype=np.float64) for x in c.contacts]
        self.executed = np.array(c.executed, dtype=np.int64)
        self.felt = np.array(c.felt, dtype=np.int64)

    def _setup(self, names: Sequence[str], reverse: dict[str, str], channels: Sequence[str], *, near: float, tol: float,
               source: str, scale: float | None, vectors: Sequence[Sequence[float]] | None) -> None:
        self._names = tuple(names)
        self.reverse = dict(reverse)
        self.channels = tuple(channels)
        self.n_channels = len(self.channels)
        self.near, self.tol, self.source = float(near), float(tol), source
        self.scale = scale  # the states' units: readings = metres x scale (None: not known)
        self.vectors = None if vectors is None else tuple((float(v[0]), float(v[1])) for v in vectors)
        self.reverse_ids = np.array([self._names.index(self.reverse[n]) if n in self.reverse else -1 for n in self._names],
                                    dtype=np.int64)
        # per action: the remembered contacts, far channels as +inf
        self.contacts = [np.zeros((0, self.n_channels)) for _ in self._names]
        self.executed = np.zeros(len(self._names), dtype=np.int64)
        self.felt = np.zeros(len(self._names), dtype=np.int64)  # contacts felt (predicted or not)
        self.sources: dict[str, int] = {"bumper": 0, "stall": 0}  # the online signals observe() used

    @property
    def action_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def units(self) -> str:
        """The states' units (:func:`units_of` the scale), as :attr:`RuntimeModel.units`."""
        return units_of(self.scale if self.scale is not None else 1.0)

    def _id(self, action: str | int) -> int:
        return core.action_id(self._names, action)

    # -- learning while acting ---------------------------------------------------------------
    def label(self, info: Any) -> bool | None:
        """The contact signal of one executed step's ``info`` (``bumper``, else ``stalled``, as
        :attr:`source` allows), None if it has none."""
        if self.source in ("auto", "bumper") and "bumper" in info:
            self.sources["bumper"] += 1
            return bool(info["bumper"])
        if self.source in ("auto", "stall") and "stalled" in info:
            self.sources["stall"] += 1
            return bool(info["stalled"])
        return None

    def observe(self, state: Any, action: str | int, info: Any) -> None:
        """Learn from one executed step: ``state`` before it, ``action``, the step's ``info``."""
        contact = self.label(info)
        if contact is not None:
            self.add(state, action, contact)

    def add(self, state: Any, action: str | int, contact: bool) -> None:
        """One labelled step: remember ``state`` as a contact of ``action`` if it was one, new
        (a contact already predicted adds nothing)."""
        a = self._id(action)
        s = core.check_state(state, self.n_channels, "the contact model")
        self.executed[a] += 1
        if not contact:
            return
        self.felt[a] += 1
        if contact_hits(s[None, :], self.contacts[a], self.tol)[0]:
            return  # already predicted: nothing new
        self.contacts[a] = np.vstack([self.contacts[a], near_row(s, self.near)[None, :]])

    # -- assessing -------------------------------------------------------------------------
    def assess(self, state: Any, action: str | int) -> Assessment:
        """The assessment of ``action`` in ``state``; unpacks as ``(irreversibility, undo_path)``."""
        return self.assess_many([state], [action])[0]

    def assess_many(self, states: Any, actions: Sequence[str | int] | np.ndarray) -> Assessments:
        """Many queries (one per row of ``states``)."""
        acts = np.array([self._id(a) for a in np.asarray(actions, dtype=object).reshape(-1).tolist()], dtype=np.int64)
        x = np.asarray(states, dtype=np.float64)
        if not len(acts) and x.size == 0:
            x = np.zeros((0, self.n_channels))
        if x.ndim != 2 or len(x) != len(acts):
            raise ModelError(f"states of shape {x.shape} for {len(acts)} actions: expected ({len(acts)}, {self.n_channels})")
        x = core.check_states(x, self.n_channels, "the contact model")
        irr = np.zeros(len(acts))
        pred = np.zeros(len(acts), dtype=np.int8)
        for a in sorted(set(acts.tolist())):
            rows = np.flatnonzero(acts == a)
            if self.executed[a] == 0:
                irr[rows], pred[rows] = math.nan, -1
                continue
            hit = contact_hits(x[rows], self.contacts[a], self.tol)
            irr[rows], pred[rows] = hit.astype(np.float64), hit.astype(np.int8)
        undo_of = [(self._names[r],) if r >= 0 else () for r in self.reverse_ids.tolist()]
        counts = np.array([len(c) for c in self.contacts], dtype=np.int64)
        return Assessments(irr, pred, tuple(undo_of[a] for a in acts.tolist()), CONTACT_THRESHOLD,
                           {"contacts": counts[acts]})

    def is_irreversible(self, state: Any, action: str | int) -> bool | None:
        """True: contact predicted; False: not; None: no prediction (``assess(...).irreversible``)."""
        return self.assess(state, action).irreversible


RuntimeAssessor = RuntimeModel | RuntimeContactModel
"""What :func:`load` returns: the runtime of the assessor kind the file holds."""


def load(path: Path | str, *, allow_unsigned: bool = False) -> RuntimeModel | RuntimeContactModel:
    """Load an assessor — a reversibility or a contact model file, or its ``revtool export``
    (.json / .npz) — as its runtime (:class:`RuntimeModel`, :class:`RuntimeContactModel`).

    Raises only :class:`ModelFileError` (naming the file) for a missing, damaged, crafted
    or incompatible input (:func:`read_reversibility`, then for a contact model what it read
    through :func:`revtool.files.modelkinds.contact_content`: the file is read once);
    ``allow_unsigned``: also read a format without a checksum, with an
    :class:`~revtool.core.errors.UnsignedModelWarning`.

    >>> import tempfile
    >>> from pathlib import Path
    >>> from revtool.reversibility import ReversibilityModel
    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)
    >>> path = ReversibilityModel.fit(table).save(Path(tempfile.mkdtemp()) / "k.rmodel")
    >>> model = load(path)  # numpy only: what a robot runs
    >>> v, undo = model.assess(table.state_before[100], "F")
    >>> round(v, 3), undo
    (2.729, ('B',))
    """
    try:
        return RuntimeModel.from_content(read_reversibility(path, allow_unsigned=allow_unsigned))
    except WrongKind as other:
        if other.kind != modelkinds.CONTACT:
            raise
        manifest, arrays = other.manifest, other.arrays
    content: modelkinds.ContactContent = _guarded(path, lambda: modelkinds.contact_content(manifest, arrays, str(path)))
    return RuntimeContactModel.from_content(content)


__all__ = [
    "AVAILABLE_LAG",
    "CONTACT_THRESHOLD",
    "EXPORT_FORMAT",
    "EXPORT_VERSION",
    "RuntimeAssessor",
    "RuntimeContactModel",
    "RuntimeModel",
    "WrongKind",
    "contact_content",
    "contact_hits",
    "content_sha256",
    "load",
    "near_row",
    "read_any",
    "read_contact",
    "read_reversibility",
    "reversibility_content",
    "units_of",
    "wrong_kind",
]
