"""Lazy command imports (issue 18): ``--help`` loads only what it shows."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from revtool.cli import COMMANDS, command_doc

HEAVY = ("scipy", "sklearn", "matplotlib", "rosbags", "markdown_it", "pymunk", "joblib")

_PROBE = """
import contextlib, io, json, sys
from revtool.cli import COMMANDS, main
heavy = {heavy!r}
found = {{}}
for argv in [["--help"]] + [[c, "--help"] for c in COMMANDS]:
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    assert code == 0, (argv, code)
    found[" ".join(argv)] = [m for m in heavy if m in sys.modules]
print(json.dumps(found))
"""


@pytest.mark.slow
def test_help_imports_no_heavy_module():
    """In one fresh process, in order: the first --help that loads a heavy module is named."""
    out = subprocess.run([sys.executable, "-c", _PROBE.format(heavy=HEAVY)], capture_output=True, text=True, check=True)
    found = json.loads(out.stdout)
    assert list(found) == ["--help", *(f"{c} --help" for c in COMMANDS)]
    assert {k: v for k, v in found.items() if v} == {}


def test_root_help_imports_no_command_module():
    code = "import contextlib, io, sys\nfrom revtool.cli import main\nwith contextlib.redirect_stdout(io.StringIO()): main(['--help'])\n" \
           "print(sorted(m for m in sys.modules if m.startswith('revtool.') or m.startswith('sim_logger') or m == 'numpy'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # revtool.core.interrupts (standard library only) is the signal handler installed before the imports;
    # revtool.core.deferred_imports (standard library only) keeps typer's unused rich.markdown and
    # rich.traceback from loading
    assert out.stdout.strip() == "['revtool._version', 'revtool.cli', 'revtool.core', 'revtool.core.deferred_imports', 'revtool.core.errors', 'revtool.core.interrupts']"


def test_listed_help_is_the_command_docstring():
    """``revtool --help`` reads each docstring from the source; it must be what typer shows."""
    import importlib
    import inspect

    for name, module in COMMANDS.items():
        mod = importlib.import_module(f"revtool.cli.{module}")
        assert command_doc(module) == inspect.getdoc(mod.command), name


def test_every_command_module_is_registered():
    from pathlib import Path

    import revtool.cli

    modules = {p.stem for p in Path(revtool.cli.__file__).parent.glob("*.py")} - {"__init__", "common"}
    assert modules == set(COMMANDS.values())


_DEFERRED = """
import sys
import revtool.cli
assert type(sys.modules["rich.markdown"]).__name__ == "_DeferredModule" and "markdown_it" not in sys.modules
from rich.console import Console
from rich.markdown import Markdown
console = Console(width=40, record=True, color_system=None)
console.print(Markdown("# Title\\n\\n*some* text"))
import rich.markdown
assert rich.markdown.Heading.__name__ == "Heading"  # another name: the real module, now in place
assert type(sys.modules["rich.markdown"]).__name__ == "module" and isinstance(Markdown("x"), rich.markdown.Markdown)
print(console.export_text())
"""


def test_rich_markdown_stand_in_behaves_like_the_module():
    """revtool.core.deferred_imports defers rich.markdown (typer's unused markdown mode): using it still works."""
    out = subprocess.run([sys.executable, "-c", _DEFERRED], capture_output=True, text=True, check=True).stdout
    assert "Title" in out and "some text" in out


_DEFERRED_TRACEBACK = """
import sys
import revtool.cli
assert type(sys.modules["rich.traceback"]).__name__ == "_DeferredModule" and "pygments" not in sys.modules
from rich.console import Console
from rich.traceback import Traceback
try:
    1 / 0
except ZeroDivisionError as exc:
    tb = Traceback.from_exception(type(exc), exc, exc.__traceback__)  # a class attribute: the real class's
import rich.traceback
assert isinstance(tb, rich.traceback.Traceback) and type(sys.modules["rich.traceback"]).__name__ == "module"
console = Console(width=80, record=True, color_system=None)
console.print(tb)
print(console.export_text())
"""


def test_rich_traceback_stand_in_behaves_like_the_module():
    """typer's pretty exceptions (off in revtool) would still get a real rich Traceback."""
    out = subprocess.run([sys.executable, "-c", _DEFERRED_TRACEBACK], capture_output=True, text=True, check=True).stdout
    assert "ZeroDivisionError" in out and "division by zero" in out


def test_root_help_loads_neither_deferred_module():
    code = ("import contextlib, io, sys\nfrom revtool.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()): main(['--help'])\n"
            "print(sorted(m for m in ('rich.markdown', 'rich.traceback', 'markdown_it', 'pygments') "
            "if type(sys.modules.get(m)).__name__ == 'module'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
