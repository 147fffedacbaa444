"""What ``revtool --help`` does not need to import.

typer's help formatter (``typer.rich_utils``) imports, at its top, two rich modules that
revtool's help never uses:

- ``rich.markdown`` (and with it markdown-it, about 0.1 s of an idle 0.45 s start-up), for
  the ``"markdown"`` markup mode; revtool's help uses the ``"rich"`` mode;
- ``rich.traceback`` (and with it pygments, about 0.05 s), for typer's pretty exceptions,
  which revtool turns off (``pretty_exceptions_enable=False``: errors are one ``error:`` line).

:func:`defer_rich_help_imports` puts a stand-in module under each name before typer is
imported. The one class typer takes from it (``Markdown``, ``Traceback``) is a stand-in too:
calling it, or any of its attributes (``Traceback.from_exception``), loads the real module
and uses the real class. Any other attribute of the module loads the real module, which then
replaces the stand-in. ``benchmarks/bench_cli_startup.py`` measures the gain;
``tests/test_cli_imports.py`` checks that the stand-ins behave like the modules.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

DEFERRED: dict[str, str] = {"rich.markdown": "Markdown", "rich.traceback": "Traceback"}
"""Module -> the one name ``typer.rich_utils`` imports from it."""


def _real(module: str) -> types.ModuleType:
    if isinstance(sys.modules.get(module), _DeferredModule):
        del sys.modules[module]
    return importlib.import_module(module)


class _DeferredClassType(type):
    """Metaclass of a stand-in class: its attributes are the real class's."""

    _module: str
    _name: str

    def _target(cls) -> Any:
        return getattr(_real(cls._module), cls._name)

    def __getattr__(cls, attr: str) -> Any:
        if attr.startswith("__"):
            raise AttributeError(attr)
        return getattr(cls._target(), attr)

    def __call__(cls, *args: Any, **kwargs: Any) -> Any:
        return cls._target()(*args, **kwargs)


def _deferred_class(module: str, name: str) -> type:
    return _DeferredClassType(name, (), {"_module": module, "_name": name, "__module__": module})


class _DeferredModule(types.ModuleType):
    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):  # the import system's probes (__path__, ...): not a use of the module
            raise AttributeError(name)
        return getattr(_real(self.__name__), name)


def defer_rich_help_imports() -> None:
    """Install the stand-in for each module of :data:`DEFERRED` that is not loaded already."""
    for module, name in DEFERRED.items():
        if module not in sys.modules:
            stand_in = _DeferredModule(module, __doc__)
            setattr(stand_in, name, _deferred_class(module, name))
            sys.modules[module] = stand_in
