"""The evaluation method registry: one module per method, registered once (docs/evaluate.md).

A method is a :class:`Method` — name (``--methods``), label and colour (tables, legends),
whether it reads the collision labels, and an *online* ``run(table, context) ->
MethodOutput``: the prediction at step ``t`` uses only steps before ``t`` (plus the
pre-loaded experience in the context). :mod:`revtool.evaluation.methods` imports the
method modules once (its explicit list is the registration point); tables, plots, the
predictions CSV, ``--json`` and ``--methods`` iterate :func:`names` and :func:`get`.

Adding a method is one new module under ``revtool/evaluation/methods/`` that calls
:func:`register` and one line in ``methods/__init__.py``::

    register(Method("my-method", "my method (what it changes)", "tab:olive", uses_labels=False, run=my_run))

A method that fails on a log (a :class:`~revtool.core.errors.ModelError`: "no reversal in the
log", "only 1 reversibility") is reported per method; the others still run.

**Options** (the contract through which a method gets its own settings; nothing outside
a method's module names it): a method declares :class:`MethodOption` records — name,
type, default, help, choices — in ``Method.options``. ``revtool evaluate`` shows each as
the flag ``--NAME`` (underscores as dashes) in ``--help`` under the declaring method, parses
and validates it with :meth:`MethodOption.parse`, and passes the values given in
``MethodContext.options`` (keyed by option name); the method reads them with
:meth:`MethodContext.option` (the value given, else the declared default). One name is one
flag: two methods may share an option only if they declare it identically. A method may
also check its inputs before any work (``Method.prepare(table, context)``: raise
:class:`~revtool.core.errors.UsageError` or :class:`~revtool.core.errors.EvaluationError`), declare
the artefacts it leaves (``Method.artefacts``: e.g. ``("qtable",)`` for ``--save-qtable``),
mark itself the reference the others must beat (``Method.reference``), and return
terminal notes and warnings with its output (``MethodOutput.notes`` / ``warnings``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from revtool.core.errors import EvaluationError, UsageError

if TYPE_CHECKING:
    from revtool.core.steptable import StepTable
    from revtool.evaluation.qlearning import QParams
    from revtool.reversibility import ReversibilityParams


@dataclass(frozen=True)
class MethodContext:
    """Everything a method may use besides the evaluated table.

    ``train``: pre-loaded experience (App. B test 3) as a step table — each method fits its
    own prior from it; ``priors``: already loaded files by kind (``"reversibility"``: a
    ``ReversibilityModel``, ``"qtable"``: a ``QTable``); ``reverse_ids``: the ``--pairs``
    override; ``on_progress(done, total)``: the method's own progress. States come scaled
    from the reading layer (``--scale``), never rescaled here.
    """

    rev_params: ReversibilityParams | None = None  # None: learn's defaults
    q_params: QParams | None = None  # None: the thesis' defaults
    train: StepTable | None = None
    priors: Mapping[str, Any] = field(default_factory=dict)
    reverse_ids: np.ndarray | None = None
    seed: int = 0
    on_progress: Callable[[int, int], None] | None = None
    options: Mapping[str, Any] = field(default_factory=dict)  # method options by name (MethodOption); None = not given

    def __post_init__(self) -> None:
        if self.train is not None and self.priors:
            raise EvaluationError(f"pre-load from --train logs or from files ({', '.join(self.priors)}), not both")

    def option(self, name: str) -> Any:
        """The value of the method option ``name``: the one given, else its declared default.

        >>> MethodContext().option("unimodal"), MethodContext(options={"unimodal": "robust"}).option("unimodal")
        ('global', 'robust')
        """
        value = self.options.get(name)
        return option(name).default if value is None else value

    def given(self, name: str) -> bool:
        """Whether the option ``name`` was given (not left to its default)."""
        return self.options.get(name) is not None

    def reversibility_params(self) -> ReversibilityParams:
        """The reversibility parameters (learn's defaults when none are given)."""
        from revtool.reversibility import ReversibilityParams

        return self.rev_params if self.rev_params is not None else ReversibilityParams()


@dataclass(frozen=True, eq=False)
class MethodOutput:
    """One method's online output over the N steps of the evaluated table."""

    prediction: np.ndarray  # (N,) int8: 1 collision (irreversible), 0 no collision, -1 no prediction
    value: np.ndarray  # (N,) float64: the method's own value (the predictions CSV column)
    value_name: str  # "v_rev", "q", ...
    score: np.ndarray  # (N,) float64: larger = more likely a collision; NaN = none (AUROC / AP)
    info: Mapping[str, Any] = field(default_factory=dict)  # into the JSON (thresholds, cells, notes)
    artefacts: Mapping[str, Any] = field(default_factory=dict)  # e.g. {"qtable": QTable} for --save-qtable
    value_exact: np.ndarray | None = None  # (N,) bool: value exact there (else within a certified bound); None: all exact
    notes: tuple[str, ...] = ()  # lines for the terminal (e.g. a choice the method made)
    warnings: tuple[str, ...] = ()  # warning lines (into the JSON's "warnings" too)

    def __post_init__(self) -> None:
        object.__setattr__(self, "prediction", np.asarray(self.prediction, dtype=np.int8))
        object.__setattr__(self, "value", np.asarray(self.value, dtype=np.float64))
        object.__setattr__(self, "score", np.asarray(self.score, dtype=np.float64))
        if self.value_exact is not None:
            object.__setattr__(self, "value_exact", np.asarray(self.value_exact, dtype=bool))
        n = len(self.prediction)
        if len(self.value) != n or len(self.score) != n:
            raise EvaluationError(f"method output: {n} predictions, {len(self.value)} values, {len(self.score)} scores")


@dataclass(frozen=True)
class MethodOption:
    """One option a method declares (module docstring): ``--NAME`` on ``revtool evaluate``.

    ``type``: ``str``, ``int``, ``float`` or a parser ``str -> value`` (raising ``ValueError``
    or :class:`~revtool.core.errors.UsageError` on bad text); ``choices``: the allowed values
    (strings); ``check``: a test of the parsed value (raise ``UsageError``); ``default``:
    the value a method sees when none is given (shown in ``--help``); ``metavar``: the
    value's name in ``--help``.

    >>> o = MethodOption("alpha", float, None, "a rate", check=lambda v: None)
    >>> o.flag, o.parse("0.5"), o.parse(None)
    ('--alpha', 0.5, None)
    >>> MethodOption("unimodal", str, "global", "rule", choices=("global", "robust")).parse("other")
    Traceback (most recent call last):
    ...
    revtool.core.errors.UsageError: --unimodal: choose global, robust; got 'other'
    """

    name: str
    type: Callable[[str], Any]
    default: Any
    help: str
    choices: tuple[str, ...] = ()
    check: Callable[[Any], None] | None = None
    metavar: str | None = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def parse(self, value: Any) -> Any:
        """The option's value from its text (or an already typed value); None stays None."""
        if value is None:
            return None
        if self.choices:
            if str(value) not in self.choices:
                raise UsageError(f"{self.flag}: choose {', '.join(self.choices)}; got {value!r}")
            out: Any = str(value)
        elif isinstance(value, str):
            try:
                out = self.type(value)
            except ValueError as err:
                raise UsageError(f"{self.flag}: {err}") from None
        else:
            out = value
        if self.check is not None:
            self.check(out)
        return out


@dataclass(frozen=True)
class Method:
    """A registered evaluation method (module docstring).

    ``uses_labels``: it reads the collision flag (Q-learning's reward; a supervised
    ceiling) — never a self-supervised competitor. ``needs_ground_truth``: it cannot run on
    a log without collision labels (predict-only mode skips it); default: ``uses_labels``.
    ``info_path``: where its ``info`` goes in the evaluate JSON (default
    ``methods.<name>.info``; the thesis' methods keep their first-milestone places).
    ``linestyle``: its curve on the plots (matplotlib; references dashed). ``options``,
    ``prepare``, ``artefacts``, ``reference``: the option contract (module docstring).
    """

    name: str
    label: str
    color: str
    uses_labels: bool
    run: Callable[[StepTable, MethodContext], MethodOutput]
    default: bool = True
    needs_ground_truth: bool | None = None
    info_path: tuple[str, ...] = ()
    linestyle: str = "-"
    options: tuple[MethodOption, ...] = ()
    prepare: Callable[[StepTable, MethodContext], None] | None = None  # checks before any work
    artefacts: tuple[str, ...] = ()  # kinds of MethodOutput.artefacts it leaves ("qtable")
    reference: bool = False  # the reference the others must beat (no warning about itself)

    def __post_init__(self) -> None:
        if self.needs_ground_truth is None:
            object.__setattr__(self, "needs_ground_truth", self.uses_labels)


_REGISTRY: dict[str, Method] = {}


def register(method: Method) -> Method:
    """Add ``method`` to the registry (a second method of the same name is an error).

    >>> import dataclasses
    >>> copy = dataclasses.replace(get("trivial"), label="another trivial")
    >>> register(copy)
    Traceback (most recent call last):
    ...
    revtool.core.errors.EvaluationError: evaluation method 'trivial' is registered twice
    """
    if method.name in _REGISTRY and _REGISTRY[method.name] is not method:
        raise EvaluationError(f"evaluation method {method.name!r} is registered twice")
    for opt in method.options:
        for other in _REGISTRY.values():
            same = next((o for o in other.options if o.name == opt.name), None)
            if same is not None and same != opt and other.name != method.name:
                raise EvaluationError(f"method {method.name!r} declares option {opt.flag} differently from {other.name!r}")
    _REGISTRY[method.name] = method
    return method


def options() -> dict[str, tuple[MethodOption, tuple[str, ...]]]:
    """Every declared option by name: ``(the option, the methods declaring it)``, in registration order.

    >>> options()["tile"][1]
    ('qlearning',)
    """
    out: dict[str, tuple[MethodOption, tuple[str, ...]]] = {}
    for m in _REGISTRY.values():
        for opt in m.options:
            prev = out.get(opt.name)
            out[opt.name] = (opt, (*prev[1], m.name) if prev else (m.name,))
    return out


def option(name: str) -> MethodOption:
    """The declared option ``name`` (unknown -> EvaluationError)."""
    try:
        return options()[name][0]
    except KeyError:
        raise EvaluationError(f"unknown method option {name!r} (options: {', '.join(options())})") from None


def parse_options(values: Mapping[str, Any]) -> dict[str, Any]:
    """Method option values parsed and checked (:meth:`MethodOption.parse`); None (not given) dropped.

    >>> parse_options({"alpha": "0.5", "tile": None})
    {'alpha': 0.5}
    """
    return {k: v for k, v in ((k, option(k).parse(v)) for k, v in values.items() if v is not None) if v is not None}


def names(default_only: bool = False) -> tuple[str, ...]:
    """Registered method names in registration order (``default_only``: the default ``--methods`` set).

    >>> names(default_only=True)
    ('reversibility', 'reversibility-improved', 'qlearning', 'trivial')
    >>> "supervised" in names()  # a method outside the default set (``--methods supervised`` or ``all``)
    True
    """
    return tuple(n for n, m in _REGISTRY.items() if m.default or not default_only)


def get(name: str) -> Method:
    """The method called ``name`` (unknown name -> EvaluationError listing the names).

    >>> m = get("trivial")
    >>> m.label, m.uses_labels
    ("trivial reference: always 'no collision'", False)
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise EvaluationError(f"unknown method {name!r} (methods: {', '.join(names())})") from None


def check_methods(methods: Any) -> tuple[str, ...]:
    """Validate method names, comma-separated or repeated (unknown -> EvaluationError); keep order,
    drop repeats. ``all`` stands for every registered method, ``default`` for the default set.

    >>> check_methods(["qlearning,trivial", "qlearning"])
    ('qlearning', 'trivial')
    """
    out: list[str] = []
    for m in methods:
        for name in str(m).split(","):
            name = name.strip()
            if not name:
                continue
            group = {"all": names(), "default": names(default_only=True)}.get(name)
            for one in group or (name,):
                get(one)
                if one not in out:
                    out.append(one)
    if not out:
        raise EvaluationError(f"no method given (methods: {', '.join(names())})")
    return tuple(out)


__all__ = ["Method", "MethodContext", "MethodOption", "MethodOutput", "check_methods", "get", "names", "option", "options",
           "parse_options", "register"]
