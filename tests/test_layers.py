"""The folders are the layers (docs/ARCHITECTURE.md): imports only go down.

Every module of ``revtool`` sits in one layer's folder (the package root keeps only its
public faces), and no module imports — at the top or inside a function — from a higher
layer. ``sim_logger`` imports nothing of ``revtool`` but the two dependency-free modules
both packages share (:data:`SHARED`: the file schema and the no-clobber publishing).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "revtool"

# Lowest first. Modules of one layer may import each other.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("version", ("__init__.py", "_version.py")),
    ("core", ("core",)),  # infrastructure, records, distances, the assessment contract (numpy only)
    ("files", ("files", "runtime.py")),  # model files; the numpy-only runtime that reads them
    ("reading", ("logs",)),  # the one log-reading layer -> StepTable
    ("pairs", ("pairs",)),  # which actions undo which (a robot log's automatic actions and their reverse pairs too)
    ("models", ("reversibility", "rmm")),  # model-free and world-model-based reversibility
    ("analyses", ("evaluation", "safety")),  # the evaluation against Q-learning, the safety module
    ("benchmarks", ("coverage", "shield")),  # the coverage benchmark, the Gymnasium shield
    ("apps", ("app",)),  # collect, export, cycles, the demo and its report
    ("cli", ("cli",)),  # one thin module per command
]
FLOOR = {top: i for i, (_, tops) in enumerate(LAYERS) for top in tops}


def _top(path: Path) -> str:
    return path.relative_to(PKG).parts[0]


def _module_top(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "revtool":
        return None
    if len(parts) == 1:
        return "__init__.py"
    return parts[1] if (PKG / parts[1]).is_dir() else parts[1] + ".py"


def _imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
            if node.module == "revtool":  # from revtool import runtime
                out += [(node.lineno, f"revtool.{a.name}") for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
    return out


MODULES = sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_module_is_in_a_layer():
    loose = sorted({_top(p) for p in MODULES} - set(FLOOR))
    assert not loose, f"modules or folders of revtool/ in no layer (add them to a layer's folder): {loose}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_only_go_down(path: Path):
    mine = FLOOR[_top(path)]
    up = []
    for line, module in _imports(path):
        top = _module_top(module)
        if top is not None and top in FLOOR and FLOOR[top] > mine:
            up.append(f"line {line}: {module} ({LAYERS[FLOOR[top]][0]} above {LAYERS[mine][0]})")
    assert not up, f"{path.relative_to(ROOT)} imports from a higher layer: " + "; ".join(up)


SHARED = ("revtool.core.schema", "revtool.core.publish")


def test_sim_logger_imports_only_the_shared_modules_of_revtool():
    for path in sorted((ROOT / "sim_logger").rglob("*.py")):
        bad = [m for _, m in _imports(path) if (m == "revtool" or m.startswith("revtool.")) and m not in SHARED]
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


@pytest.mark.parametrize("module", SHARED)
def test_the_shared_modules_import_nothing_of_revtool_or_sim_logger(module):
    path = ROOT / (module.replace(".", "/") + ".py")
    bad = [m for _, m in _imports(path) if m.split(".")[0] in ("revtool", "sim_logger")]
    assert not bad, f"{module} imports {bad}"
