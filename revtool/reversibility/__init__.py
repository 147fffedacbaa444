"""The world-model-free reversibility model (docs/design.md, 'Reversibility'; thesis §3.3.1, Fig. 4.3, App. B §3.5).

Public API (each function's docstring has a runnable example)::

    from revtool.reversibility import ReversibilityParams, online_assess, ReversibilityModel

    res = online_assess(table, ReversibilityParams(eps_orig="auto", eps_rev="auto"))
    res.v_rev, res.prediction, res.n_selected          # per step, online semantics
    model = ReversibilityModel.fit(table, params); model.save("k.rmodel")
    ReversibilityModel.load("k.rmodel").assess(state, "F")  # -> revtool.core.assessment.Assessment

Modules: memory (reversibilities of a step table, the availability rule, what assessment
reads of them), naive (the brute-force reference), fast (the fast exact engine), online
(``online_assess``: the one pass over a log with either engine), thresholds (auto ε),
params, prepare (a table's states and reverse ids for learning), model (the model and its
file), learn (``revtool learn``), estimator (scikit-learn), synthetic (small kinematic
worlds for tests and benchmarks). The distances are :mod:`revtool.core.distances` (shared with
the runtime and the pair analysis); ``revtool export`` is :mod:`revtool.app.export`.
Names are imported on first use, so reading :class:`ReversibilityParams` (a command's
``--help``) does not load scipy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from revtool.core.distances import MODEL_DISTANCES as DISTANCES
    from revtool.core.distances import Distance
    from revtool.reversibility.memory import Reversibilities, extract
    from revtool.reversibility.model import ReversibilityModel
    from revtool.reversibility.online import OnlineResult, online_assess
    from revtool.reversibility.params import PREDICTORS, RECOMMENDED_PREDICTOR, ReversibilityParams, recommended_params

_WHERE = {  # name -> (module, its name there)
    "DISTANCES": ("revtool.core.distances", "MODEL_DISTANCES"),
    "Distance": ("revtool.core.distances", "Distance"),
    "Reversibilities": ("revtool.reversibility.memory", "Reversibilities"),
    "extract": ("revtool.reversibility.memory", "extract"),
    "ReversibilityModel": ("revtool.reversibility.model", "ReversibilityModel"),
    "OnlineResult": ("revtool.reversibility.online", "OnlineResult"),
    "online_assess": ("revtool.reversibility.online", "online_assess"),
    "PREDICTORS": ("revtool.reversibility.params", "PREDICTORS"),
    "ReversibilityParams": ("revtool.reversibility.params", "ReversibilityParams"),
    "RECOMMENDED_PREDICTOR": ("revtool.reversibility.params", "RECOMMENDED_PREDICTOR"),
    "recommended_params": ("revtool.reversibility.params", "recommended_params"),
}


def __getattr__(name: str) -> Any:
    try:
        module, attr = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'revtool.reversibility' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])


__all__ = [
    "DISTANCES",
    "PREDICTORS",
    "RECOMMENDED_PREDICTOR",
    "Distance",
    "OnlineResult",
    "Reversibilities",
    "ReversibilityModel",
    "ReversibilityParams",
    "extract",
    "online_assess",
    "recommended_params",
]
