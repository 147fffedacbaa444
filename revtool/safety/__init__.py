"""The hybrid extrinsic + intrinsic safety module (thesis §3.2, Fig. 3.1; docs/design.md, 'The safety module').

Before an action the robot asks ``query(state, action)`` and gets a
:class:`revtool.core.assessment.Decision` ``(allowed, post_action, reason, assessment)``:

1. the *extrinsic rules* (a TOML file or a dict) are tried in file order; the first rule
   whose action and state predicates match decides (allow, optionally with a post-action,
   or deny);
2. when no rule matches, the *reversibility sub-module* decides: the world-model-based
   RMM (:class:`revtool.rmm.RMM`: allowed iff reversible, ``C >= C_rev``; post-action =
   the undo path) or the world-model-free model (``revtool.reversibility`` or
   ``revtool.runtime``: allowed unless predicted irreversible; post-action = its undo);
3. a prohibited action never has a post-action (it is not executed).

The sub-module is any :class:`revtool.core.assessment.Assessor` (``action_names``, ``assess``,
``assess_many``); the module reads only its :class:`~revtool.core.assessment.Assessment`: allowed
iff the verdict is "reversible", post-action = ``undo``, no prediction -> ``unknown``. A
sub-module that also answers ``moves_object(state, action)`` (a world model: the RMM) is
the ``rmm`` kind — it gets the state as given and serves ``moves_object`` predicates; any
other is ``model-free`` — it gets the state vector. The safety module is itself an
assessor: ``assess(state, action)`` is the decision as an assessment (``irreversible`` =
denied, ``undo`` = the post-action, ``threshold`` NaN; the sub-module's value, its details
and its ``threshold`` in ``details`` when it decided; ``details["reason"]`` and
``details["decided_by"]``: ``rule``, ``rmm``, ``model-free`` or ``none``).

Rules file::

    actions = ["f", "F", "b", "B", "L", "R"]  # optional when a sub-module knows them
    channels = ["front", "back"]              # optional extra state channels
    sub_module = "rmm"                        # "rmm" | "model-free" | "none"
    unknown = "deny"                          # model-free without a prediction / "none": allow | deny

    [rmm]                                     # optional: build the RMM from these
    scenario = "coverage-room-v1"
    table = "cycles.rvt"                      # relative to the rules file
    c_min = -2.0
    c_rev = -20.0

    [model_free]                              # optional: load this model file
    model = "model.rvt"

    [[rule]]
    name = "no pushing near the wall"
    action = ["F", "B"]                        # a name, a list, or "*" (any; the default)
    when = [{channel = "x", below = 0.5}, {region = [0.0, 0.0, 1.0, 6.0]}]
    decision = "deny"                          # "allow" | "deny"
    post_action = []                           # only with allow

Predicates (all must hold): ``{channel = C, below = v}`` (``state[C] < v``),
``{channel = C, above = v}`` (``state[C] > v``), ``{region = [xmin, ymin, xmax, ymax]}``
(robot position inside), ``{object_region = [...]}`` (object position inside) and
``{moves_object = true|false}`` (the RMM's world model predicts that the action moves
the object — needs an RMM). Built-in channels: ``x``, ``y``, ``theta``, ``object_x``,
``object_y``, ``object_dist`` (centre distance, m), ``object_bearing`` (rad, robot frame).
An unknown action, channel or predicate is a :class:`RulesError` naming the line.

Only numpy and the standard library are imported here; the RMM and the model-free model
are imported when a rules file asks to build them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from revtool.core.angles import wrap_angle
from revtool.core.assessment import Assessment, Assessments, Assessor, Decision, action_name, assess_each
from revtool.core.errors import ModelError, RevtoolError, RulesError

BUILTIN_CHANNELS = ("x", "y", "theta", "object_x", "object_y", "object_dist", "object_bearing")
SUB_MODULES = ("rmm", "model-free", "none")
_TOP_KEYS = {"actions", "channels", "sub_module", "unknown", "rule", "rmm", "model_free"}
_RULE_KEYS = {"name", "action", "when", "decision", "post_action"}
_PRED_KEYS = {"channel", "below", "above", "region", "object_region", "moves_object"}


@runtime_checkable
class WorldModel(Protocol):
    """A sub-module with a world model (the RMM): it predicts whether an action moves the object."""

    def moves_object(self, state: Any, action: str) -> bool: ...


@dataclass(frozen=True)
class Predicate:
    kind: str  # "below" | "above" | "region" | "object_region" | "moves_object"
    channel: str = ""
    value: float = 0.0
    box: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    flag: bool = True


@dataclass(frozen=True)
class Rule:
    actions: frozenset[str] | None  # None: any action
    when: tuple[Predicate, ...]
    allow: bool
    post_action: tuple[str, ...] = ()
    name: str = ""
    where: str = ""  # "rules.toml line 12" / "rule 3"

    def describe(self) -> str:
        return self.name or self.where


@dataclass
class _RulesText:
    """The rules file's text, to name the line of an error (TOML keeps no positions; we find them in the text)."""

    source: str
    text: str | None
    rule_lines: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.text is not None:
            self.rule_lines = [i + 1 for i, ln in enumerate(self.text.splitlines()) if re.match(r"\s*\[\[\s*rule\s*\]\]", ln)]

    def line_of(self, needle: str, rule: int | None = None, key: str | None = None) -> str:
        if self.text is None:
            return f"{self.source}: rule {rule + 1}" if rule is not None else self.source
        lines = self.text.splitlines()
        lo, hi = 0, len(lines)
        if rule is not None and rule < len(self.rule_lines):
            lo = self.rule_lines[rule] - 1
            hi = self.rule_lines[rule + 1] - 1 if rule + 1 < len(self.rule_lines) else len(lines)
        elif rule is None and self.rule_lines:
            hi = self.rule_lines[0] - 1
        pats = []
        if key is not None:
            pats.append(re.compile(rf"(^|[\s{{,]){re.escape(key)}\s*=.*{re.escape(needle)}" if needle else rf"(^|[\s{{,]){re.escape(key)}\s*="))
        if needle:
            pats.append(re.compile(re.escape(needle)))
        for pat in pats:
            for i in range(lo, hi):
                if pat.search(_strip_comment(lines[i])):
                    return f"{self.source} line {i + 1}"
        if rule is not None and rule < len(self.rule_lines):
            return f"{self.source} line {self.rule_lines[rule]}"
        return self.source


def _strip_comment(line: str) -> str:
    out, quote = [], None
    for ch in line:
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            break
        out.append(ch)
    return "".join(out)


def _names(value: Any) -> list[str]:
    if isinstance(value, str):
        return [value]
    if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        return list(value)
    raise TypeError("expected a name or a list of names")


def _box(value: Any) -> tuple[float, float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 4:
        raise TypeError("expected [xmin, ymin, xmax, ymax]")
    b = tuple(float(v) for v in value)
    if not (b[0] <= b[2] and b[1] <= b[3]):
        raise ValueError("region needs xmin <= xmax and ymin <= ymax")
    return (b[0], b[1], b[2], b[3])


class SafetyModule:
    """Extrinsic rules first, then the reversibility sub-module (module docstring).

    >>> rules = {"actions": ["F", "B", "L", "R"], "sub_module": "none", "unknown": "allow",
    ...          "rule": [{"name": "not near the wall", "action": "F", "when": [{"channel": "x", "above": 4.5}],
    ...                    "decision": "deny"}]}
    >>> sm = SafetyModule.from_rules(rules)
    >>> sm.query({"pose": [4.8, 1.0, 0.0]}, "F").reason
    'rule not near the wall: deny'
    >>> allowed, post_action = sm.query({"pose": [1.0, 1.0, 0.0]}, "F")
    >>> allowed, post_action
    (True, ())
    """

    def __init__(
        self,
        rules: Sequence[Rule] = (),
        sub_module: Any = None,
        *,
        kind: str = "auto",
        unknown: str = "deny",
        actions: Sequence[str] | None = None,
    ) -> None:
        self.rules = tuple(rules)
        self.sub_module = sub_module
        self.kind = _kind_of(sub_module) if kind == "auto" else kind
        if self.kind not in SUB_MODULES:
            raise RulesError(f"sub_module {self.kind!r}: expected one of {', '.join(SUB_MODULES)}")
        if self.kind != "none" and sub_module is None:
            raise RulesError(f"sub_module {self.kind!r} chosen but none given")
        if unknown not in ("allow", "deny"):
            raise RulesError(f"unknown = {unknown!r}: expected 'allow' or 'deny'")
        self.unknown = unknown
        self.actions = tuple(actions) if actions is not None else _actions_of(sub_module)

    # -- construction -------------------------------------------------------------------

    @classmethod
    def from_rules(cls, source: Path | str | Mapping[str, Any], sub_module: Any = None) -> SafetyModule:
        """Rules from a TOML file (path) or an already-parsed mapping.

        ``sub_module``: the reversibility sub-module object (an ``RMM``, a
        ``ReversibilityModel``, a ``revtool.runtime`` model), or a mapping
        ``{"rmm": ..., "model-free": ...}`` from which the file's ``sub_module`` picks; when
        not given, the file's ``[rmm]`` / ``[model_free]`` tables build one.
        """
        base = Path(".")
        if isinstance(source, Mapping):
            data: Mapping[str, Any] = source
            where = _RulesText("rules", None)
        else:
            path = Path(source)
            base = path.parent
            try:
                text = path.read_text(encoding="utf-8")
            except FileNotFoundError:
                raise RulesError(f"{path}: no such rules file") from None
            except (OSError, UnicodeDecodeError) as err:
                raise RulesError(f"{path}: cannot read rules file ({err})") from err
            from revtool.core.schema import loads

            data = loads(text, str(path), RulesError)  # also: nested too deeply for the parser
            where = _RulesText(str(path), text)
        for key in data:
            if key not in _TOP_KEYS:
                raise RulesError(f"{where.line_of('', None, key)}: unknown key {key!r} (known: {', '.join(sorted(_TOP_KEYS))})")
        kind = str(data.get("sub_module", "auto" if sub_module is not None and not isinstance(sub_module, Mapping) else "none"))
        if kind not in (*SUB_MODULES, "auto"):
            raise RulesError(f"{where.line_of(kind, None, 'sub_module')}: unknown sub_module {kind!r} (expected {', '.join(SUB_MODULES)})")
        sub = cls._pick_sub_module(kind, sub_module, data, base, where)
        if kind == "auto":
            kind = _kind_of(sub)
        elif sub is not None and _kind_of(sub) != kind:
            raise RulesError(
                f"{where.line_of(kind, None, 'sub_module')}: sub_module = {kind!r} but the given sub-module is {_kind_of(sub)!r}"
            )
        try:
            actions = _names(data["actions"]) if "actions" in data else None
        except TypeError as err:
            raise RulesError(f"{where.line_of('', None, 'actions')}: actions: {err}") from None
        known_actions = tuple(actions) if actions is not None else _actions_of(sub)
        try:
            extra = _names(data.get("channels", []))
        except TypeError as err:
            raise RulesError(f"{where.line_of('', None, 'channels')}: channels: {err}") from None
        channels = set(BUILTIN_CHANNELS) | set(extra) | set(_channels_of(sub))
        unknown = str(data.get("unknown", "deny"))
        if unknown not in ("allow", "deny"):
            raise RulesError(f"{where.line_of(unknown, None, 'unknown')}: unknown = {unknown!r}: expected 'allow' or 'deny'")
        raw_rules = data.get("rule", [])
        if not isinstance(raw_rules, list):
            raise RulesError(f"{where.source}: 'rule' must be an array of tables ([[rule]])")
        rules = [cls._parse_rule(i, r, known_actions, channels, kind, where) for i, r in enumerate(raw_rules)]
        return cls(rules, sub, kind=kind, unknown=unknown, actions=known_actions)

    @staticmethod
    def _pick_sub_module(kind: str, given: Any, data: Mapping[str, Any], base: Path, where: _RulesText) -> Any:
        if isinstance(given, Mapping):
            if kind in ("none", "auto"):
                return None
            if kind not in given:
                raise RulesError(f"{where.line_of(kind, None, 'sub_module')}: sub_module {kind!r} chosen but not provided")
            return given[kind]
        if given is not None or kind in ("none", "auto"):
            return given
        if kind == "rmm":
            return _build_rmm(data.get("rmm", {}), base, where)
        return _load_model_free(data.get("model_free", {}), base, where)

    @staticmethod
    def _parse_rule(i: int, raw: Any, actions: tuple[str, ...] | None, channels: set[str], kind: str,
                    where: _RulesText) -> Rule:
        if not isinstance(raw, Mapping):
            raise RulesError(f"{where.line_of('', i)}: a rule must be a table")
        for key in raw:
            if key not in _RULE_KEYS:
                raise RulesError(f"{where.line_of('', i, key)}: unknown rule key {key!r} (known: {', '.join(sorted(_RULE_KEYS))})")
        loc = where.line_of("", i)

        def check_actions(names: list[str], key: str) -> None:
            for n in names:
                if n == "*" and key == "action":
                    continue
                if actions is not None and n not in actions:
                    raise RulesError(
                        f"{where.line_of(repr(n)[1:-1], i, key)}: unknown action {n!r} (actions: {', '.join(actions)})"
                    )

        try:
            act = _names(raw.get("action", "*"))
        except TypeError as err:
            raise RulesError(f"{where.line_of('', i, 'action')}: action: {err}") from None
        check_actions(act, "action")
        decision = raw.get("decision")
        if decision not in ("allow", "deny"):
            raise RulesError(f"{where.line_of('', i, 'decision')}: decision must be 'allow' or 'deny', got {decision!r}")
        try:
            post = _names(raw.get("post_action", []))
        except TypeError as err:
            raise RulesError(f"{where.line_of('', i, 'post_action')}: post_action: {err}") from None
        check_actions(post, "post_action")
        if decision == "deny" and post:
            raise RulesError(f"{where.line_of('', i, 'post_action')}: a denied action has no post-action")
        when = raw.get("when", [])
        if isinstance(when, Mapping):
            when = [when]
        if not isinstance(when, list):
            raise RulesError(f"{where.line_of('', i, 'when')}: when must be a list of predicates")
        preds = []
        for p in when:
            if not isinstance(p, Mapping):
                raise RulesError(f"{where.line_of('', i, 'when')}: a predicate must be an inline table")
            for key in p:
                if key not in _PRED_KEYS:
                    raise RulesError(
                        f"{where.line_of(key, i)}: unknown predicate {key!r} (known: below, above, region, "
                        "object_region, moves_object)"
                    )
            try:
                if "channel" in p:
                    ch = str(p["channel"])
                    if ch not in channels:
                        raise RulesError(
                            f"{where.line_of(ch, i, 'channel')}: unknown channel {ch!r} (channels: {', '.join(sorted(channels))})"
                        )
                    ops = [k for k in ("below", "above") if k in p]
                    if len(ops) != 1 or len(p) != 2:
                        raise RulesError(f"{where.line_of(ch, i, 'channel')}: a channel predicate needs exactly one of below/above")
                    preds.append(Predicate(ops[0], channel=ch, value=float(p[ops[0]])))
                elif "below" in p or "above" in p:
                    raise RulesError(f"{where.line_of('', i, 'below' if 'below' in p else 'above')}: below/above need a channel")
                elif len(p) != 1:
                    raise RulesError(f"{where.line_of('', i, 'when')}: one predicate per inline table")
                elif "region" in p or "object_region" in p:
                    k = "region" if "region" in p else "object_region"
                    preds.append(Predicate(k, box=_box(p[k])))
                else:
                    if kind != "rmm":
                        raise RulesError(f"{where.line_of('', i, 'moves_object')}: moves_object needs sub_module = 'rmm'")
                    if not isinstance(p["moves_object"], bool):
                        raise RulesError(f"{where.line_of('', i, 'moves_object')}: moves_object must be true or false")
                    preds.append(Predicate("moves_object", flag=bool(p["moves_object"])))
            except (TypeError, ValueError) as err:
                raise RulesError(f"{where.line_of('', i, 'when')}: bad predicate {dict(p)!r} ({err})") from None
        name = str(raw.get("name", ""))
        return Rule(None if "*" in act else frozenset(act), tuple(preds), decision == "allow", tuple(post), name, loc)

    # -- query ---------------------------------------------------------------------------

    def query(self, state: Any, action: str) -> Decision:
        """Fig. 3.1: extrinsic rules in order, then the reversibility sub-module."""
        d = self._rule_decision(state, action)
        return d if d is not None else self._sub_decision(state, action)

    def _rule_decision(self, state: Any, action: str) -> Decision | None:
        if self.actions is not None and action not in self.actions:
            raise RulesError(f"unknown action {action!r} (actions: {', '.join(self.actions)})")
        for rule in self.rules:
            if rule.actions is not None and action not in rule.actions:
                continue
            if all(self._holds(p, state, action, rule) for p in rule.when):
                if rule.allow:
                    return Decision(True, rule.post_action, f"rule {rule.describe()}: allow")
                return Decision(False, (), f"rule {rule.describe()}: deny")
        return None

    def _sub_decision(self, state: Any, action: str) -> Decision:
        if self.kind == "none":
            return Decision(self.unknown == "allow", (), f"no rule matched; no sub-module: {self.unknown}")
        query = state if self.kind == "rmm" else _state_vector(state, self.sub_module)
        a = _assess(self.sub_module, query, action)
        if a.prediction < 0:
            return Decision(self.unknown == "allow", (), f"{self.kind}: no prediction ({self.unknown})", a)
        if a.prediction == 1:
            return Decision(False, (), f"{self.kind}: {_describe(a, 'irreversible')}", a)
        label = "super-reversible" if a.details.get("super_reversible") else "reversible"
        return Decision(True, tuple(a.undo), f"{self.kind}: {_describe(a, label)}", a)

    # -- the assessment contract ---------------------------------------------------------

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(self.actions or ())

    def assess(self, state: Any, action: str | int) -> Assessment:
        """The decision of :meth:`query` as an assessment (module docstring)."""
        action = action_name(self.action_names, action)
        d, by = self._rule_decision(state, action), "rule"
        if d is None:
            d, by = self._sub_decision(state, action), self.kind
        sub = d.assessment
        details: dict[str, Any] = {"reason": d.reason, "decided_by": by}
        if sub is not None:
            details = {**sub.details, "threshold": sub.threshold, **details}
        # The verdict is the decision (rules and the unknown policy compare no number): no threshold.
        return Assessment(sub.irreversibility if sub is not None else math.nan, not d.allowed, tuple(d.post_action),
                          math.nan, details)

    def assess_many(self, states: Any, actions: Sequence[str | int] | np.ndarray) -> Assessments:
        """:meth:`assess` of each ``(state, action)``."""
        return assess_each(self.assess, states, actions)

    def _holds(self, p: Predicate, state: Any, action: str, rule: Rule) -> bool:
        if p.kind in ("below", "above"):
            v = channel_value(state, p.channel, rule.where)
            return v < p.value if p.kind == "below" else v > p.value
        if p.kind in ("region", "object_region"):
            x = channel_value(state, "x" if p.kind == "region" else "object_x", rule.where)
            y = channel_value(state, "y" if p.kind == "region" else "object_y", rule.where)
            return p.box[0] <= x <= p.box[2] and p.box[1] <= y <= p.box[3]
        # moves_object: the RMM's world model, nominal action.
        return bool(self.sub_module.moves_object(state, action)) == p.flag


def channel_value(state: Any, name: str, where: str = "") -> float:
    """A channel of a state: an explicit value, else computed from pose and object.

    >>> round(channel_value({"pose": [0.0, 0.0, 0.0], "object": [1.0, 1.0]}, "object_dist"), 4)
    1.4142
    >>> round(channel_value({"pose": [0.0, 0.0, 0.0], "object": [1.0, 1.0]}, "object_bearing"), 4)
    0.7854
    """
    extra: Mapping[str, Any] = {}
    pose = obj = None
    if isinstance(state, Mapping):
        extra = state
        pose, obj = state.get("pose"), state.get("object")
    else:
        extra = getattr(state, "channels", {}) or {}
        pose, obj = getattr(state, "pose", None), getattr(state, "object", None)
    if name in extra:
        return float(extra[name])
    try:
        if name in ("x", "y", "theta"):
            return float(pose[("x", "y", "theta").index(name)])  # type: ignore[index]
        if name in ("object_x", "object_y"):
            return float(obj[0 if name == "object_x" else 1])  # type: ignore[index]
        if name in ("object_dist", "object_bearing"):
            dx, dy = float(obj[0]) - float(pose[0]), float(obj[1]) - float(pose[1])  # type: ignore[index]
            if name == "object_dist":
                return math.hypot(dx, dy)
            return float(wrap_angle(math.atan2(dy, dx) - float(pose[2])))  # type: ignore[index]
    except (TypeError, IndexError, ValueError):
        pass
    raise RulesError(f"{where + ': ' if where else ''}the state has no channel {name!r}")


def _kind_of(sub: Any) -> str:
    if sub is None:
        return "none"
    if not isinstance(sub, Assessor):
        raise RulesError(f"sub-module {type(sub).__name__}: does not speak the assessment contract "
                         "(revtool.core.assessment.Assessor: action_names, assess, assess_many)")
    return "rmm" if isinstance(sub, WorldModel) else "model-free"


def _actions_of(sub: Any) -> tuple[str, ...] | None:
    if sub is None:
        return None
    names = tuple(sub.action_names)
    return names or None


def _channels_of(sub: Any) -> tuple[str, ...]:
    ch = getattr(sub, "channels", None)
    return tuple(str(c) for c in ch) if ch is not None else ()


def _state_vector(state: Any, model: Any) -> np.ndarray:
    """The model-free model's state vector from an array, a mapping with 'state', or channels."""
    if isinstance(state, np.ndarray | list | tuple) and not isinstance(state, Mapping):
        return np.asarray(state, dtype=np.float64)
    if isinstance(state, Mapping) and "state" in state:
        return np.asarray(state["state"], dtype=np.float64)
    chans = _channels_of(model)
    if chans:
        return np.array([channel_value(state, c) for c in chans], dtype=np.float64)
    raise RulesError("model-free sub-module: the state carries no state vector ('state' key) or channels")


def _assess(sub: Assessor, state: Any, action: str) -> Assessment:
    try:
        return sub.assess(state, action)
    except RevtoolError:
        raise
    except (ValueError, TypeError, IndexError) as err:
        raise ModelError(f"sub-module {type(sub).__name__} cannot assess {action!r}: {err}") from err


def _describe(a: Assessment, label: str) -> str:
    """``C = -9.602 (reversible)`` for the RMM (its C in details), ``reversible (Irr = 3)`` otherwise."""
    if "C" in a.details:
        c = float(a.details["C"])
        return f"C = {'-inf' if c == -math.inf else f'{c:.3f}'} ({label})"
    return f"{label} (Irr = {a.irreversibility:.4g})"


def _build_rmm(cfg: Mapping[str, Any], base: Path, where: _RulesText) -> Any:
    from revtool.rmm import RMM, CycleTable, OutcomeModel, RMMParams, load_geometry

    if not isinstance(cfg, Mapping):
        raise RulesError(f"{where.source}: [rmm] must be a table")
    known = {"scenario", "table", "c_min", "c_rev", "max_len", "max_candidates", "n_outcomes", "seed", "robot_returns"}
    for key in cfg:
        if key not in known:
            raise RulesError(f"{where.line_of('', None, key)}: unknown [rmm] key {key!r} (known: {', '.join(sorted(known))})")
    try:
        geom = load_geometry(str(cfg.get("scenario", "coverage-room-v1")))
        params = RMMParams(**{k: cfg[k] for k in cfg if k not in ("scenario", "table")})
    except (ModelError, TypeError) as err:
        raise RulesError(f"{where.source}: [rmm]: {err}") from err
    table = None
    if "table" in cfg:
        table = CycleTable.load(base / str(cfg["table"]), scenario=geom.scenario)
    model = table.model if table is not None else OutcomeModel.nominal(geom)
    return RMM(model, room=geom.room, table=table, params=params)


def _load_model_free(cfg: Mapping[str, Any], base: Path, where: _RulesText) -> Any:
    if not isinstance(cfg, Mapping) or "model" not in cfg:
        raise RulesError(f"{where.source}: sub_module = 'model-free' needs a [model_free] model = \"path\" (or pass the model)")
    from revtool import runtime

    return runtime.load(base / str(cfg["model"]))


__all__ = ["BUILTIN_CHANNELS", "Decision", "Predicate", "Rule", "SafetyModule", "WorldModel", "channel_value"]
