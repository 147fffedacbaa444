"""The library layer's public functions carry a runnable ``>>>`` example (issue 13).

pytest runs the examples itself (``--doctest-modules`` over the ``testpaths`` in
pyproject.toml); this checks that every public function of the library layer — the names in
the ``__all__`` of reading, models, evaluation, pairs, runtime, safety — has one, and that
its module is among the paths pytest collects.
"""

from __future__ import annotations

import importlib
import inspect
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODULES = ("revtool.logs", "revtool.reversibility", "revtool.evaluation", "revtool.pairs", "revtool.evaluation.qlearning",
           "revtool.runtime", "revtool.safety", "revtool.core.steptable", "revtool.core.distances", "revtool.core.assessment")
# classes whose use is not obvious from a function's example
CLASSES = ("revtool.logs.TopicMap", "revtool.reversibility.ReversibilityModel", "revtool.reversibility.ReversibilityParams",
           "revtool.core.distances.Distance", "revtool.evaluation.qlearning.QParams", "revtool.evaluation.qlearning.QTable", "revtool.pairs.PairParams",
           "revtool.safety.SafetyModule", "revtool.core.steptable.StepTable", "revtool.core.steptable.ActionSet",
           "revtool.core.assessment.Assessment", "revtool.reversibility.estimator.ReversibilityEstimator")


def _public_functions() -> list[tuple[str, object]]:
    out = []
    for name in MODULES:
        mod = importlib.import_module(name)
        for attr in mod.__all__:
            obj = getattr(mod, attr)
            if inspect.isfunction(obj):
                out.append((f"{name}.{attr}", obj))
    return out


def _collected(module: str) -> bool:
    paths = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["testpaths"]
    where = Path(importlib.import_module(module).__file__ or "")
    return any(where == (ROOT / p) or (ROOT / p) in where.parents for p in paths)


@pytest.mark.parametrize(("name", "obj"), _public_functions(), ids=[n for n, _ in _public_functions()])
def test_public_function_has_an_example(name, obj):
    assert ">>>" in (obj.__doc__ or ""), f"{name}: no >>> example in its docstring"
    assert _collected(obj.__module__), f"{obj.__module__}: not among pyproject's pytest testpaths"


@pytest.mark.parametrize("path", CLASSES)
def test_main_classes_have_an_example(path):
    module, _, name = path.rpartition(".")
    cls = getattr(importlib.import_module(module), name)
    assert ">>>" in (cls.__doc__ or ""), f"{path}: no >>> example in its docstring"
    assert _collected(cls.__module__)


def test_doctests_are_collected():
    ini = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "--doctest-modules" in ini["addopts"].split()
