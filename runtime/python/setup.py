"""Build of revtool-runtime (pyproject.toml): the wheel's ``revtool_runtime/_revtool/`` holds
revtool's own ``runtime.py`` and every revtool module it imports at import time, found by reading
the import statements (``ast``) from ``revtool/runtime.py`` outward, so the list follows the code
and no file is kept twice. Needs the checkout (``../../revtool``): build with
``python -m build --wheel runtime/python``."""

from __future__ import annotations

import ast
import re
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
PACKAGE = HERE.parents[1] / "revtool"
ENTRY = "runtime"


def _module_file(name: str) -> Path | None:
    """The source file of ``revtool.<name>`` (a module or a package's __init__), or None."""
    base = PACKAGE.joinpath(*name.split(".")) if name else PACKAGE
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(path: Path, name: str) -> set[str]:
    """revtool modules (dotted, relative to revtool) that ``path`` imports when it is imported
    (module level, not inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    stack: list[ast.AST] = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            continue
        if isinstance(node, ast.Import):
            found.update(a.name.removeprefix("revtool").lstrip(".") for a in node.names
                         if a.name == "revtool" or a.name.startswith("revtool."))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".") if package else []
                parts = parts[: len(parts) - (node.level - 1)] if node.level > 1 else parts
                mod = ".".join([*parts, *([node.module] if node.module else [])])
            elif node.module == "revtool" or (node.module or "").startswith("revtool."):
                mod = (node.module or "").removeprefix("revtool").lstrip(".")
            else:
                continue
            found.add(mod)
            found.update(f"{mod}.{a.name}".lstrip(".") for a in node.names)  # `from revtool import modelfile`
        stack.extend(ast.iter_child_nodes(node))
    return found


def runtime_modules() -> dict[str, Path]:
    """{dotted name relative to revtool ('' = the package itself): source file} the runtime needs."""
    if _module_file(ENTRY) is None:
        raise SystemExit(f"revtool-runtime: {PACKAGE / 'runtime.py'} not found; build the wheel from the revtool "
                         "checkout: python -m build --wheel runtime/python")
    todo, seen = ["", ENTRY], {}
    while todo:
        name = todo.pop()
        path = _module_file(name)
        if name in seen or path is None:
            continue
        seen[name] = path
        parts = name.split(".") if name else []
        todo.extend(".".join(parts[:i]) for i in range(len(parts)))  # the parent packages' __init__
        todo.extend(_imports(path, name))
    return seen


class BuildPy(build_py):  # type: ignore[misc]  # setuptools is untyped here
    def run(self) -> None:
        super().run()
        target = Path(self.build_lib) / "revtool_runtime" / "_revtool"
        for path in runtime_modules().values():
            dest = target / path.relative_to(PACKAGE)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, dest)
        if (PACKAGE / "py.typed").is_file():
            shutil.copyfile(PACKAGE / "py.typed", target / "py.typed")


def version() -> str:
    text = (PACKAGE / "_version.py").read_text(encoding="utf-8")
    match = re.search(r"""__version__\s*=\s*["']([^"']+)["']""", text)
    if match is None:
        raise SystemExit("revtool-runtime: no __version__ in revtool/_version.py")
    return match.group(1)


setup(version=version(), cmdclass={"build_py": BuildPy})
