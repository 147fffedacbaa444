"""No import cycles among the modules of revtool and sim_logger (an ast walk of the sources).

Edges: ``import a.b`` and ``from a.b import c`` inside the two packages, pointing at the
module named (``a.b.c`` when ``c`` is a submodule, else ``a.b``); relative imports are
resolved. A package's implicit import of its parents is not an edge. ``revtool.cli`` imports
its command modules by name when a command runs (``revtool.cli.COMMANDS``): those count as
function-level edges. Two graphs are checked:

- *module-level*: the imports that run when a module is imported;
- *all*: those plus the imports inside functions and under ``if TYPE_CHECKING:`` (a cycle
  there is a design cycle even when it never deadlocks, e.g. a command importing the demo
  that calls the command line, or a model and the pass that assesses with it naming each
  other).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("revtool", "sim_logger")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(name: str, path: Path, modules: dict[str, Path]) -> tuple[set[str], set[str]]:
    """(module-level targets, function-level and type-checking targets) of one module."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    top: set[str] = set()
    inner: set[str] = set()

    def targets(node: ast.Import | ast.ImportFrom) -> set[str]:
        found: set[str] = set()
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in modules:
                    found.add(a.name)
            return found
        base = node.module or ""
        if node.level:
            up = here[: len(here) - (node.level - 1)]
            base = ".".join([*up, base] if base else up)
        for a in node.names:
            sub = f"{base}.{a.name}"
            if sub in modules:
                found.add(sub)
            elif base in modules:
                found.add(base)
        return found

    def walk(nodes: list[ast.stmt], in_function: bool) -> None:
        for node in nodes:
            if isinstance(node, ast.Import | ast.ImportFrom):
                (inner if in_function else top).update(targets(node))
            elif isinstance(node, ast.If) and _is_type_checking(node):
                walk(node.body, True)
                walk(node.orelse, in_function)
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                walk(node.body, True)
            else:
                for field in ("body", "orelse", "finalbody", "handlers"):
                    sub = getattr(node, field, None)
                    if isinstance(sub, list):
                        walk([s for s in sub if isinstance(s, ast.stmt | ast.ExceptHandler)], in_function)
                if isinstance(node, ast.ExceptHandler):
                    walk(node.body, in_function)

    walk(tree.body, False)
    top.discard(name)
    inner.discard(name)
    return top, inner


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _graphs() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    modules = _modules()
    top: dict[str, set[str]] = {}
    both: dict[str, set[str]] = {}
    for name, path in modules.items():
        t, i = _imports(name, path, modules)
        top[name] = t
        both[name] = t | i
    from revtool.cli import COMMANDS

    both["revtool.cli"] |= {f"revtool.cli.{m}" for m in COMMANDS.values()}
    return top, both


@pytest.mark.parametrize("which", ["module-level", "all"])
def test_no_import_cycles(which):
    top, both = _graphs()
    assert _cycles(top if which == "module-level" else both) == []


def test_the_walk_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    top, _ = _graphs()
    assert "revtool.core.steptable" in top["revtool.logs.steps"]  # edges are really collected
