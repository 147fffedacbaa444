"""What each model-file kind must contain: one validator per kind, run by every loader.

:mod:`revtool.files.modelfile` verifies the container (zip, sizes, checksums, declared arrays);
the validators here check every field a kind's reader uses — types, ranges, finiteness,
index bounds, array shapes — so that ``ReversibilityModel.load``, ``QTable.load``,
``CycleTable.load``, ``revtool export`` and the numpy-only :mod:`revtool.runtime` accept
and refuse exactly the same files, each refusal one :class:`ModelFileError` naming the
file and the field (``k.rmodel: manifest field 'thresholds.eps_rev.value': expected a
finite number >= 0, got nan``).

A reversibility model is read through one function, :func:`reversibility_content`: the
runtime and ``ReversibilityModel`` both build themselves from the record it returns, so
they cannot give two answers for one file. Besides types and ranges (``params.*`` against
the one declared schema :data:`REVERSIBILITY_PARAMS`) it checks what is derived against
what it derives from: ``d_rev`` against ``d(s_init, s_final)`` under the stored distance,
and ``predictor``, ``distance``, ``power`` and numeric thresholds against ``params``; and
it refuses state values so large that the model's distances would overflow.

Imports only numpy and the standard library (the runtime uses it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from revtool.core.distances import MODEL_DISTANCES, Distance
from revtool.core.errors import ModelError, ModelFileError

REVERSIBILITY = "reversibility"
QTABLE = "qtable"
CYCLE_TABLE = "cycle-table"
CONTACT = "contact"
CONTACT_MODEL_VERSION = 1
"""History: 1 — first release (remembered contacts per action: near mask + values, ``params.near``/``tol``)."""
ASSESSORS = (REVERSIBILITY, CONTACT)
"""The assessor kinds ``revtool learn --assessor`` writes and :func:`revtool.runtime.load` runs."""
CONTACT_SOURCES = ("auto", "bumper", "stall")
"""A contact model's online signal (``params.source``; revtool.reversibility.contact.SOURCES)."""
REVERSIBILITY_MODEL_VERSION = 2
"""History: 1 — one ε_orig and one ε_rev (``thresholds.*.value``); 2 — the per-action predictors:
``thresholds.per_action`` (one ε_orig/ε_rev per action id). Version-1 files load unchanged."""
PER_ACTION_PREDICTORS = {"per-action-thresholds": "global", "per-action-robust": "robust"}
"""Predictors with per-action thresholds -> their rule for an action whose d_rev has one mode
(revtool.reversibility.per_action.UNIMODAL_RULES)."""
PREDICTORS = ("faithful", "noise-aware", "relevance", *PER_ACTION_PREDICTORS)
"""The one list of predictors (revtool.reversibility.params re-exports it; learn --predictor's Literal is checked)."""
RECOMMENDED_PREDICTOR = "per-action-robust"
"""The recommended assessor (docs/evaluate.md, "Recommended assessor"): ``learn --predictor`` of it;
in ``revtool evaluate`` the method ``per-action-thresholds`` with ``--unimodal`` =
``PER_ACTION_PREDICTORS[RECOMMENDED_PREDICTOR]`` (``robust``)."""
ENGINES = ("fast", "naive")
"""How ``v_rev`` is computed (``ReversibilityParams.method``): the fast exact pass or the naive reference."""
MIN_SCALE, MAX_SCALE = 1e-6, 1e6  # revtool.logs.topicmap's state-scale range (a test checks)
MAX_DISTANCE = 1e300
"""The largest distance a model's states may reach: states beyond it (1e308, ...) are refused
on load, so no distance computed from them, or from queries of the same size, overflows."""
D_REV_RTOL = 1e-9
"""Stored ``d_rev`` vs ``d(s_init, s_final)`` recomputed: relative tolerance for float rounding
(another numpy's summation order changes a few ulps, an edit changes far more)."""
Q_VARIANTS = ("appA", "appB")
Q_REWARDS = ("appA", "appB", "logged")
_MISSING: Any = object()


class Fields:
    """Typed access to a parsed JSON object; every error names the file and the field."""

    def __init__(self, doc: Any, source: str, path: str = "") -> None:
        self.source, self.path = source, path
        if not isinstance(doc, dict):
            raise self.error("", f"must be an object, got {_kind(doc)}")
        self.doc: dict[str, Any] = doc

    def error(self, key: str, message: str) -> ModelFileError:
        name = f"{self.path}.{key}" if self.path and key else (self.path or key)
        return ModelFileError(f"{self.source}: manifest field '{name}': {message}" if name else f"{self.source}: manifest {message}")

    def has(self, key: str) -> bool:
        return key in self.doc and self.doc[key] is not None

    def value(self, key: str, default: Any = _MISSING) -> Any:
        if key not in self.doc:
            if default is _MISSING:
                raise self.error(key, "missing")
            return default
        return self.doc[key]

    def sub(self, key: str) -> Fields:
        return Fields(self.value(key), self.source, f"{self.path}.{key}" if self.path else key)

    def number(self, key: str, *, minimum: float | None = None, positive: bool = False, allow_inf: bool = False,
               default: Any = _MISSING) -> float:
        if key not in self.doc and default is not _MISSING:
            return float(default)
        v = self.value(key)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.error(key, f"expected a number, got {_show(v)}")
        x = float(v)
        bound = " > 0" if positive else (f" >= {minimum:g}" if minimum is not None else "")
        if math.isnan(x) or (math.isinf(x) and not allow_inf) or (positive and not x > 0) or (minimum is not None and x < minimum):
            raise self.error(key, f"expected a {'' if allow_inf else 'finite '}number{bound}, got {_show(v)}")
        return x

    def integer(self, key: str, *, minimum: int | None = None, maximum: int | None = None, default: Any = _MISSING) -> int:
        if key not in self.doc and default is not _MISSING:
            return int(default)
        v = self.value(key)
        if isinstance(v, bool) or not isinstance(v, int) or (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
            rng = f" in {minimum}..{maximum}" if minimum is not None and maximum is not None else (f" >= {minimum}" if minimum is not None else "")
            raise self.error(key, f"expected an integer{rng}, got {_show(v)}")
        return v

    def string(self, key: str, *, choices: tuple[str, ...] | None = None, default: Any = _MISSING) -> str:
        if key not in self.doc and default is not _MISSING:
            return str(default)
        v = self.value(key)
        if not isinstance(v, str) or (choices is not None and v not in choices):
            want = f"one of {', '.join(choices)}" if choices else "a string"
            raise self.error(key, f"expected {want}, got {_show(v)}")
        return v

    def strings(self, key: str, *, min_len: int = 0) -> list[str]:
        v = self.value(key)
        if not isinstance(v, list) or len(v) < min_len or not all(isinstance(s, str) for s in v):
            raise self.error(key, f"expected a list of at least {min_len} string(s), got {_show(v)}")
        return v

    def integers(self, key: str, *, length: int, minimum: int, maximum: int) -> list[int]:
        v = self.value(key)
        ok = isinstance(v, list) and len(v) == length
        if not ok or not all(isinstance(i, int) and not isinstance(i, bool) and minimum <= i <= maximum for i in v):
            raise self.error(key, f"expected {length} integer(s) in {minimum}..{maximum}, got {_show(v)}")
        return [int(i) for i in v]

    def action_set(self, key: str) -> tuple[str, ...]:
        """An action set ``{"actions": [{"name", "vec": [m, rad]}], "reverse": {name: name}}``; its names."""
        f = self.sub(key)
        acts = f.value("actions")
        if not isinstance(acts, list) or not acts:
            raise f.error("actions", f"expected a non-empty list of {{name, vec}}, got {_show(acts)}")
        names = []
        for i, a in enumerate(acts):
            af = Fields(a, self.source, f"{f.path}.actions[{i}]")
            names.append(af.string("name"))
            vec = af.value("vec")
            if (not isinstance(vec, list) or len(vec) != 2
                    or not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in vec)):
                raise af.error("vec", f"expected two finite numbers [m_trans, m_rot], got {_show(vec)}")
        if len(set(names)) != len(names):
            raise f.error("actions", f"duplicate action names {names}")
        rev = f.value("reverse", {})
        if not isinstance(rev, dict) or not all(isinstance(v, str) and k in names and v in names for k, v in rev.items()):
            raise f.error("reverse", f"expected an object mapping action names to action names ({', '.join(names)}), "
                                     f"got {_show(rev)}")
        return tuple(names)


def _kind(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(type(v), type(v).__name__)


def _show(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else f"{_kind(v)} ({text[:40]}...)"


def array(arrays: Mapping[str, np.ndarray], name: str, source: str, *, kinds: str, shape: tuple[int | None, ...],
          finite: bool = False, no_nan: bool = False, lo: float | None = None, hi: float | None = None,
          required: bool = True) -> np.ndarray | None:
    """An array checked for dtype kind, shape (None = any length), finiteness and bounds."""
    if name not in arrays:
        if required:
            raise ModelFileError(f"{source}: damaged model file (array {name!r} is missing)")
        return None
    a = arrays[name]
    where = f"{source}: array {name!r}"
    if a.dtype.kind not in kinds:
        raise ModelFileError(f"{where} has dtype {a.dtype}, expected {'/'.join(_KIND_NAMES[k] for k in kinds)}")
    if a.ndim != len(shape) or any(want is not None and got != want for got, want in zip(a.shape, shape, strict=True)):
        want_s = "(" + ", ".join("N" if w is None else str(w) for w in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ModelFileError(f"{where} has shape {a.shape}, expected {want_s}")
    if a.size and a.dtype.kind == "f":
        bad = ~np.isfinite(a) if finite else (np.isnan(a) if no_nan else None)
        if bad is not None and bad.any():
            raise ModelFileError(f"{where} holds {int(bad.sum())} {'non-finite' if finite else 'NaN'} value(s)")
    if a.size and (lo is not None or hi is not None) and a.dtype.kind != "b":
        out = ((a < lo) if lo is not None else False) | ((a > hi) if hi is not None else False)
        if np.any(out):
            first = a.reshape(-1)[int(np.flatnonzero(np.asarray(out).reshape(-1))[0])]
            raise ModelFileError(f"{where} holds {first} outside {lo if lo is not None else '-inf'}..{hi if hi is not None else 'inf'}")
    return a


_KIND_NAMES = {"b": "bool", "i": "int", "u": "uint", "f": "float"}


@dataclass(frozen=True)
class Param:
    """One ``params.*`` field of a reversibility model: its type, range and default
    (the default is ``ReversibilityParams``'; a test checks)."""

    type: str  # "eps" ("auto" or a number > 0), "choice", "bool", "number" (finite > 0), "integer" (>= 1), "weights"
    default: Any
    choices: tuple[str, ...] = ()


REVERSIBILITY_PARAMS: dict[str, Param] = {
    "eps_orig": Param("eps", "auto"),
    "eps_rev": Param("eps", "auto"),
    "distance": Param("choice", "euclidean", MODEL_DISTANCES),
    "predictor": Param("choice", "faithful", PREDICTORS),
    "exact": Param("bool", False),
    "method": Param("choice", "fast", ENGINES),
    "power": Param("number", 3.0),
    "k": Param("integer", 6),
    "weights": Param("weights", None),  # null or one finite weight >= 0 per channel
    "scale": Param("scale", None),  # first-milestone files: the model's scale, repeated (ignored)
}
"""The declared schema of a reversibility model's ``params`` (``ReversibilityParams.to_dict``):
every field optional (missing: the default), each checked by type and range; other keys
(a newer minor version's) are ignored, as ``ReversibilityParams.from_dict`` ignores them."""


def check_params(f: Fields, n_channels: int) -> dict[str, Any]:
    """``params`` checked against :data:`REVERSIBILITY_PARAMS`; the values, defaults filled in."""
    out: dict[str, Any] = {}
    for key, spec in REVERSIBILITY_PARAMS.items():
        if key not in f.doc:
            out[key] = spec.default
            continue
        v = f.doc[key]
        if spec.type == "eps":
            if v != "auto":
                try:
                    v = f.number(key, positive=True)
                except ModelFileError:
                    raise f.error(key, f"expected 'auto' or a finite number > 0, got {_show(v)}") from None
        elif spec.type == "choice":
            v = f.string(key, choices=spec.choices)
        elif spec.type == "bool":
            if not isinstance(v, bool):
                raise f.error(key, f"expected true or false, got {_show(v)}")
        elif spec.type == "number":
            v = f.number(key, positive=True)
        elif spec.type == "integer":
            v = f.integer(key, minimum=1)
        elif spec.type == "scale":
            if v is not None:
                v = f.number(key, positive=True)
                if not MIN_SCALE <= v <= MAX_SCALE:
                    raise f.error(key, f"expected a number in [{MIN_SCALE:g}, {MAX_SCALE:g}], got {_show(f.doc[key])}")
        elif spec.type == "weights" and v is not None:
            ok = isinstance(v, list) and len(v) == n_channels and all(
                isinstance(w, int | float) and not isinstance(w, bool) and math.isfinite(w) and w >= 0 for w in v)
            if not ok:
                raise f.error(key, f"expected null or {n_channels} finite number(s) >= 0 (one per channel), got {_show(v)}")
            v = [float(w) for w in v]
        out[key] = v
    return out


def _state_limit(distance: str, n_channels: int, weight: float) -> float:
    """The largest |state value| for which every distance between two such states (and every
    intermediate sum) stays within MAX_DISTANCE; ``weight``: the largest channel weight."""
    n = max(n_channels, 1)
    # manhattan: sum |w*diff| <= n*reach; the others sum (w*diff)^2 <= n*reach^2 before any sqrt
    reach = MAX_DISTANCE / n if distance == "manhattan" else math.sqrt(MAX_DISTANCE / n)
    return min(reach / weight if weight > 0 else math.inf, MAX_DISTANCE) / 2.0  # diff = a - b: up to twice a state


@dataclass(frozen=True, eq=False)
class ReversibilityContent:
    """A reversibility model file's content, validated: what the runtime and
    ``ReversibilityModel`` are both built from (:func:`reversibility_content`)."""

    source: str
    manifest: dict[str, Any]
    params: dict[str, Any]  # checked against REVERSIBILITY_PARAMS, defaults filled in
    names: tuple[str, ...]
    reverse_ids: np.ndarray  # (n_actions,) int64, -1 = none
    channels: tuple[str, ...]
    dist: Distance
    eps_orig: float
    eps_rev: float
    power: float
    scale: float
    s_init: np.ndarray  # (M, D) float64
    s_interim: np.ndarray
    s_final: np.ndarray
    a_fwd: np.ndarray  # (M,) int64
    a_rev: np.ndarray
    step: np.ndarray
    d_rev: np.ndarray  # (M,) float64: d(s_final, s_init) recomputed; the stored one agrees with it
    weights: np.ndarray  # (D,) float64
    # the per-action predictors (model version 2): (n_actions,) float64 by action id; None: one pair for all
    eps_orig_per_action: np.ndarray | None = None
    eps_rev_per_action: np.ndarray | None = None

    @property
    def distance(self) -> str:
        return self.dist.name


def _per_action_thresholds(f: Fields, th: Fields, predictor: str, version: int, names: tuple[str, ...],
                           params: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """``thresholds.per_action.<action>.eps_orig/eps_rev.value`` of a per-action predictor's model
    (version 2), as two (n_actions,) arrays by action id; None for the other predictors (which
    must not carry them)."""
    if predictor not in PER_ACTION_PREDICTORS:
        if th.has("per_action"):
            raise th.error("per_action", f"per-action thresholds in a {predictor!r} model (only "
                                         f"{', '.join(PER_ACTION_PREDICTORS)} use them)")
        return None
    if version < 2:
        raise f.error("predictor", f"{predictor!r} needs model_version 2 (per-action thresholds), the file says {version}")
    for key in ("eps_orig", "eps_rev"):
        if params[key] != "auto":
            raise f.error(f"params.{key}", f"{params[key]!r}: predictor {predictor!r} chooses its thresholds per "
                                           "action ('auto')")
    pa = th.sub("per_action")
    extra = sorted(set(pa.doc) - set(names))
    if extra:
        raise pa.error("", f"names action(s) {extra} outside the model's actions ({', '.join(names)})")
    out = np.zeros((2, len(names)), dtype=np.float64)
    for i, name in enumerate(names):
        one = pa.sub(name)
        for j, key in enumerate(("eps_orig", "eps_rev")):
            out[j, i] = one.sub(key).number("value", minimum=0.0)
    return out[0], out[1]


def check_reversibility(manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], source: str) -> None:
    """The reversibility model (revtool/reversibility/model.py documents the fields)."""
    reversibility_content(manifest, arrays, source)


def _state_scale(f: Fields, manifest: Mapping[str, Any]) -> float:
    """A model's ``scale`` (metres x scale = its state units), within [MIN_SCALE, MAX_SCALE]."""
    scale = f.number("scale", positive=True)
    if not MIN_SCALE <= scale <= MAX_SCALE:
        raise f.error("scale", f"expected a number in [{MIN_SCALE:g}, {MAX_SCALE:g}], got {_show(manifest['scale'])}")
    return scale


def _check_provenance(f: Fields, source: str) -> None:
    """The optional ``provenance.sources``: a list of {path, sha256, format} strings."""
    if f.has("provenance"):
        sources = f.sub("provenance").value("sources", [])
        if not isinstance(sources, list):
            raise f.error("provenance.sources", f"expected a list, got {_show(sources)}")
        for i, s in enumerate(sources):
            sf = Fields(s, source, f"provenance.sources[{i}]")
            for key in ("path", "sha256", "format"):
                sf.string(key)


def reversibility_content(manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], source: str) -> ReversibilityContent:
    """The one validated reading of a reversibility model's ``(manifest, arrays)``.

    Every field by type and range (``params`` by :data:`REVERSIBILITY_PARAMS`), every array
    by dtype, shape, finiteness and bounds; then the derived values against what they
    derive from: ``d_rev`` against ``d(s_init, s_final)`` (within :data:`D_REV_RTOL`), and
    the stored ``predictor``, ``distance``, ``power`` and given thresholds against ``params``.
    State values whose distances could overflow are refused. One ModelFileError otherwise.
    """
    f = Fields(dict(manifest), source)
    version = f.integer("model_version", minimum=1, default=1)
    if version > REVERSIBILITY_MODEL_VERSION:
        raise ModelFileError(f"{source}: reversibility model version {version} is newer than this revtool reads "
                             f"({REVERSIBILITY_MODEL_VERSION}); upgrade revtool")
    pf = f.sub("params")
    predictor = f.string("predictor", choices=PREDICTORS, default="faithful")
    distance = f.string("distance", choices=MODEL_DISTANCES)
    th = f.sub("thresholds")
    eps = {key: th.sub(key).number("value", minimum=0.0) for key in ("eps_orig", "eps_rev")}
    power = f.number("power", positive=True)
    names = f.action_set("actions")
    n = len(names)
    reverse_ids = f.integers("reverse_ids", length=n, minimum=-1, maximum=n - 1)
    channels = f.strings("channels", min_len=1)
    d = len(channels)
    scale = _state_scale(f, manifest)
    params = check_params(pf, d)
    if f.has("metrics"):
        f.sub("metrics").integer("steps", minimum=0, default=0)
    _check_provenance(f, source)
    # what the manifest derives from params (ReversibilityParams -> resolve): the same values.
    # Only for the params a file holds (first-milestone files lack some).
    given = pf.doc
    derived: dict[str, tuple[Any, Any]] = {}
    if "predictor" in f.doc and "predictor" in given:
        derived["predictor"] = (predictor, params["predictor"])
    if "distance" in given:
        own = predictor == "faithful" or predictor in PER_ACTION_PREDICTORS  # the others learn a scaled distance
        derived["distance"] = (distance, params["distance"] if own else "scaled")
    if "power" in given:
        derived["power"] = (power, float(params["power"]))
    for key in ("eps_orig", "eps_rev"):
        if params[key] != "auto":
            derived[f"thresholds.{key}.value"] = (eps[key], float(params[key]))
    for key, (stored, want) in derived.items():
        if stored != want:
            raise f.error(key, f"{stored!r} contradicts params ({want!r}), from which it is derived")
    per_action = _per_action_thresholds(f, th, predictor, version, names, params)
    s = array(arrays, "s_init", source, kinds="f", shape=(None, d), finite=True)
    assert s is not None
    m = s.shape[0]
    states = [s] + [array(arrays, name, source, kinds="f", shape=(m, d), finite=True) for name in ("s_interim", "s_final")]
    a_fwd, a_rev = (array(arrays, name, source, kinds="iu", shape=(m,), lo=0, hi=n - 1) for name in ("a_fwd", "a_rev"))
    step = array(arrays, "step", source, kinds="iu", shape=(m,), lo=0)
    stored_d_rev = array(arrays, "d_rev", source, kinds="f", shape=(m,), finite=True, lo=0.0)
    weights = array(arrays, "weights", source, kinds="f", shape=(d,), finite=True, lo=0.0)
    assert a_fwd is not None and a_rev is not None and step is not None and stored_d_rev is not None and weights is not None
    s_init, s_interim, s_final = (np.asarray(x, dtype=np.float64) for x in states)
    w = np.asarray(weights, dtype=np.float64)
    w_max = float(w.max()) if distance == "scaled" and d else 1.0
    limit = _state_limit(distance, d, w_max)
    for name, x in (("s_init", s_init), ("s_interim", s_interim), ("s_final", s_final)):
        if x.size and float(np.max(np.abs(x))) > limit:
            first = x.reshape(-1)[int(np.argmax(np.abs(x)))]
            raise ModelFileError(f"{source}: array {name!r} holds {first:g}, beyond +-{limit:.3g}: larger states overflow "
                                 f"the model's {distance} distance over {d} channel(s)")
    try:
        dist = Distance(distance, w if distance == "scaled" else None)
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            d_rev = dist.rowwise(s_final, s_init) if m else np.zeros(0)
    except (ModelError, FloatingPointError) as err:
        raise ModelFileError(f"{source}: {err}") from err
    stored = np.asarray(stored_d_rev, dtype=np.float64)
    tol = D_REV_RTOL * (float(d_rev.max()) if m else 0.0) + 1e-300  # rounding: a few ulps of the largest
    bad = np.flatnonzero(np.abs(stored - d_rev) > tol)
    if len(bad):
        i = int(bad[0])
        raise ModelFileError(f"{source}: array 'd_rev' does not match d(s_init, s_final) under the model's {distance} "
                             f"distance in {len(bad)} of {m} rows (row {i}: stored {stored[i]:.6g}, computed {d_rev[i]:.6g}); "
                             "the arrays were edited or damaged")
    return ReversibilityContent(
        source=source, manifest=dict(manifest), params=params, names=names,
        reverse_ids=np.asarray(reverse_ids, dtype=np.int64), channels=tuple(channels), dist=dist,
        eps_orig=eps["eps_orig"], eps_rev=eps["eps_rev"], power=power, scale=scale,
        eps_orig_per_action=per_action[0] if per_action else None, eps_rev_per_action=per_action[1] if per_action else None,
        s_init=s_init, s_interim=s_interim, s_final=s_final, a_fwd=np.asarray(a_fwd, dtype=np.int64),
        a_rev=np.asarray(a_rev, dtype=np.int64), step=np.asarray(step, dtype=np.int64), d_rev=d_rev, weights=w,
    )


def check_qtable(manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], source: str) -> None:
    """The Q-learning table (revtool/evaluation/qlearning.py, ``QTable.save``)."""
    f = Fields(dict(manifest), source)
    p = f.sub("params")
    p.string("variant", choices=Q_VARIANTS)
    p.string("reward", choices=Q_REWARDS)
    if p.has("alpha"):
        p.number("alpha", positive=True)
    for key in ("wheel_base", "wheel_unit"):
        if p.has(key):
            p.number(key, positive=True)
    d = len(f.strings("channels", min_len=1))
    tile = p.value("tile")
    if isinstance(tile, list):
        if len(tile) not in (1, d):
            raise p.error("tile", f"expected one tile size or {d} (one per channel), got {len(tile)}")
        for i in range(len(tile)):
            Fields({"tile": tile[i]}, source, f"params.tile[{i}]").number("tile", positive=True)
    else:
        p.number("tile", positive=True)
    f.number("scale", positive=True, default=1.0)
    n = len(f.action_set("action_set")) if f.has("action_set") else None
    if f.has("meta"):
        f.sub("meta")
    t = array(arrays, "tile_index", source, kinds="iu", shape=(None, d))
    assert t is not None
    k = t.shape[0]
    array(arrays, "action", source, kinds="iu", shape=(k,), hi=None if n is None else n - 1)
    array(arrays, "q", source, kinds="f", shape=(k,), finite=True)
    array(arrays, "count", source, kinds="iu", shape=(k,), lo=0)


def check_cycle_table(manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], source: str) -> None:
    """The offline cycle table (revtool/rmm/table.py documents the fields)."""
    f = Fields(dict(manifest), source)
    f.string("scenario")
    f.number("grid", positive=True)
    max_len = f.integer("max_len", minimum=1, maximum=64)
    f.number("c_min")
    n = len(f.action_set("action_set"))
    f.sub("outcome_model")
    if f.has("contact"):
        f.string("contact")
    p = array(arrays, "points", source, kinds="f", shape=(None, 2), finite=True)
    assert p is not None
    m = p.shape[0]
    array(arrays, "action", source, kinds="iu", shape=(m,), lo=0, hi=n - 1)
    array(arrays, "cost", source, kinds="f", shape=(m,), no_nan=True, lo=0.0)
    array(arrays, "paths", source, kinds="iu", shape=(m, max_len), lo=-1, hi=n - 1)
    array(arrays, "length", source, kinds="iu", shape=(m,), lo=0, hi=max_len)
    array(arrays, "super_reversible", source, kinds="b", shape=(m,))
    array(arrays, "n_states", source, kinds="iu", shape=(m,), lo=0, required=False)


@dataclass(frozen=True, eq=False)
class ContactContent:
    """A contact model file's content, validated: what the runtime's
    :class:`~revtool.runtime.RuntimeContactModel` and ``ContactAssessor`` are both built from
    (:func:`contact_content`)."""

    source: str
    manifest: dict[str, Any]
    names: tuple[str, ...]
    vectors: tuple[tuple[float, float], ...]
    reverse: dict[str, str]
    reverse_ids: np.ndarray  # (n_actions,) int64, -1 = none
    channels: tuple[str, ...]
    scale: float
    near: float
    tol: float
    signal: str  # params.source: the online signal ("auto", "bumper", "stall")
    contacts: tuple[np.ndarray, ...]  # per action id: (M_a, D) float64, far channels +inf, in the order remembered
    executed: np.ndarray  # (n_actions,) int64
    felt: np.ndarray  # (n_actions,) int64


def contact_content(manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], source: str) -> ContactContent:
    """The one validated reading of a contact model's ``(manifest, arrays)`` (docs/export.md,
    "A contact model's content"): every field by type and range, every array by dtype, shape,
    finiteness and bounds, then what is derived against what it derives from — ``reverse_ids``
    against ``actions.reverse``, each remembered contact's near channels within ``params.near``
    of its closest one (the closest always near), and per action
    ``remembered <= felt <= executed``. One ModelFileError otherwise."""
    f = Fields(dict(manifest), source)
    version = f.integer("model_version", minimum=1)
    if version > CONTACT_MODEL_VERSION:
        raise ModelFileError(f"{source}: contact model version {version} is newer than this revtool reads "
                             f"({CONTACT_MODEL_VERSION}); upgrade revtool")
    names = f.action_set("actions")
    n = len(names)
    acts = f.sub("actions")
    vectors = tuple((float(a["vec"][0]), float(a["vec"][1])) for a in acts.value("actions"))
    reverse = {str(k): str(v) for k, v in acts.value("reverse", {}).items()}
    reverse_ids = f.integers("reverse_ids", length=n, minimum=-1, maximum=n - 1)
    want = [names.index(reverse[name]) if name in reverse else -1 for name in names]
    if reverse_ids != want:
        raise f.error("reverse_ids", f"{reverse_ids} contradicts actions.reverse ({want}), from which it is derived")
    channels = f.strings("channels", min_len=1)
    d = len(channels)
    scale = _state_scale(f, manifest)
    p = f.sub("params")
    near = p.number("near", minimum=0.0)
    tol = p.number("tol", minimum=0.0)
    signal = p.string("source", choices=CONTACT_SOURCES)
    for key in ("labels", "metrics"):
        if f.has(key):
            f.sub(key)
    _check_provenance(f, source)
    value = array(arrays, "contact_value", source, kinds="f", shape=(None, d), finite=True)
    assert value is not None
    m = value.shape[0]
    mask = array(arrays, "contact_near", source, kinds="b", shape=(m, d))
    action = array(arrays, "contact_action", source, kinds="iu", shape=(m,), lo=0, hi=n - 1)
    executed = array(arrays, "executed", source, kinds="iu", shape=(n,), lo=0)
    felt = array(arrays, "felt", source, kinds="iu", shape=(n,), lo=0)
    assert mask is not None and action is not None and executed is not None and felt is not None
    values = np.asarray(value, dtype=np.float64)
    near_mask = np.asarray(mask, dtype=bool)
    if m:
        empty = np.flatnonzero(~near_mask.any(axis=1))
        if len(empty):
            raise ModelFileError(f"{source}: array 'contact_near': row {int(empty[0])} has no near channel "
                                 "(the closest reading is always near)")
        closest = np.where(near_mask, values, np.inf).min(axis=1)
        far = near_mask & (values > (closest + near)[:, None])
        if far.any():
            i = int(np.flatnonzero(far.any(axis=1))[0])
            raise ModelFileError(f"{source}: array 'contact_value': row {i} has a near channel farther than "
                                 f"params.near ({near:g}) from its closest reading; the arrays were edited or damaged")
    ids = np.asarray(action, dtype=np.int64)
    remembered = np.bincount(ids, minlength=n)[:n]
    ex, fe = np.asarray(executed, dtype=np.int64), np.asarray(felt, dtype=np.int64)
    for i, name in enumerate(names):
        if not remembered[i] <= fe[i] <= ex[i]:
            raise ModelFileError(f"{source}: action {name!r}: {int(remembered[i])} remembered, {int(fe[i])} felt, "
                                 f"{int(ex[i])} executed contacts (each at most the next); the arrays were edited or damaged")
    rows = np.where(near_mask, values, np.inf)
    contacts = tuple(rows[ids == i].reshape(-1, d) for i in range(n))
    return ContactContent(source=source, manifest=dict(manifest), names=names, vectors=vectors, reverse=reverse,
                          reverse_ids=np.asarray(reverse_ids, dtype=np.int64), channels=tuple(channels), scale=scale,
                          near=near, tol=tol, signal=signal, contacts=contacts, executed=ex, felt=fe)


def check_contact(manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], source: str) -> None:
    """The contact model (revtool/reversibility/contact.py; docs/export.md)."""
    contact_content(manifest, arrays, source)


VALIDATORS: dict[str, Callable[[Mapping[str, Any], Mapping[str, np.ndarray], str], None]] = {
    REVERSIBILITY: check_reversibility,
    QTABLE: check_qtable,
    CYCLE_TABLE: check_cycle_table,
    CONTACT: check_contact,
}


def validate(manifest: Mapping[str, Any], arrays: Mapping[str, np.ndarray], source: str, kind: str | None = None) -> str:
    """Check ``manifest``/``arrays`` against their kind's validator; return the kind."""
    got = manifest.get("kind")
    if kind is not None and got != kind:
        raise ModelFileError(f"{source}: holds a {got!r}, expected a {kind!r}")
    check = VALIDATORS.get(got) if isinstance(got, str) else None
    if check is None:
        raise ModelFileError(f"{source}: unknown model kind {got!r} (known: {', '.join(VALIDATORS)})")
    check(manifest, arrays, source)
    return str(got)


__all__ = [
    "ASSESSORS",
    "CONTACT",
    "CONTACT_MODEL_VERSION",
    "CONTACT_SOURCES",
    "CYCLE_TABLE",
    "ENGINES",
    "PER_ACTION_PREDICTORS",
    "PREDICTORS",
    "QTABLE",
    "RECOMMENDED_PREDICTOR",
    "REVERSIBILITY",
    "REVERSIBILITY_PARAMS",
    "VALIDATORS",
    "ContactContent",
    "Fields",
    "Param",
    "ReversibilityContent",
    "array",
    "check_contact",
    "check_cycle_table",
    "check_params",
    "check_qtable",
    "check_reversibility",
    "contact_content",
    "reversibility_content",
    "validate",
]
