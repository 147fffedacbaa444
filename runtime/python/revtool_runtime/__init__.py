"""revtool-runtime: revtool's numpy-only runtime on its own (docs/runtime.md).

``revtool_runtime.load(path).assess(state, action)`` is ``revtool.runtime.load(path).assess(state,
action)``: the same code, for both assessor kinds (a reversibility model, a contact model). The wheel carries ``revtool/runtime.py`` and the revtool modules it
imports (errors, modelfile, modelkinds, assess_core, ...) in ``revtool_runtime/_revtool``; where the
full ``revtool`` is not installed, that folder is imported as the package ``revtool`` (so the
modules' own ``from revtool import ...`` work unchanged), otherwise the installed revtool is used.
Needs only numpy.

>>> import revtool_runtime
>>> callable(revtool_runtime.load)
True
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

_BUNDLED = Path(__file__).resolve().parent / "_revtool"


def _runtime() -> ModuleType:
    """revtool.runtime: the installed revtool's, else the copy this wheel carries."""
    if "revtool" not in sys.modules and importlib.util.find_spec("revtool") is None:
        spec = importlib.util.spec_from_file_location("revtool", _BUNDLED / "__init__.py",
                                                      submodule_search_locations=[str(_BUNDLED)])
        if spec is None or spec.loader is None:
            raise ImportError(f"revtool_runtime: the bundled runtime at {_BUNDLED} is missing")
        package = importlib.util.module_from_spec(spec)
        sys.modules["revtool"] = package
        spec.loader.exec_module(package)
    return importlib.import_module("revtool.runtime")


runtime = _runtime()
errors = importlib.import_module("revtool.core.errors")
load = runtime.load
RuntimeModel = runtime.RuntimeModel
RuntimeContactModel = runtime.RuntimeContactModel  # a contact model (kind "contact"): load() returns it for one
read_any = runtime.read_any
content_sha256 = runtime.content_sha256
ModelError = errors.ModelError
ModelFileError = errors.ModelFileError
__version__: str = importlib.import_module("revtool").__version__

__all__ = ["ModelError", "ModelFileError", "RuntimeContactModel", "RuntimeModel", "__version__", "content_sha256", "errors", "load", "read_any",
           "runtime"]
