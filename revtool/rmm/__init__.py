"""World-model-based reversibility (docs/design.md, 'The world model'; thesis §3.3.2, §4.2, App. D/E).

- :mod:`revtool.rmm.outcomes` — data acquisition -> outcome model (per action mean/std of
  the robot's displacement, object-contact statistics apart);
- :mod:`revtool.rmm.dynamics` — the analytic robot–object contact model (vectorized);
- :mod:`revtool.rmm.mdp` — the RMM: ``C(s, a)``, undo paths, (super-)reversibility;
- :mod:`revtool.rmm.search` — exact undo-cycle search and the plain-enumeration reference;
- :mod:`revtool.rmm.table` — the offline cycle table (``revtool cycles``).

The API other modules use is described in docs/ARCHITECTURE-rmm.md.
"""

from revtool.rmm.dynamics import Room
from revtool.rmm.geometry import DEFAULT_SCENARIO, Geometry, load_geometry
from revtool.rmm.mdp import RMM, RMMAssessment, RMMParams, State, TabularMDP, as_state, select_best
from revtool.rmm.outcomes import OutcomeModel
from revtool.rmm.search import CycleSearch, SearchResult, plain_enumeration
from revtool.rmm.table import Cycle, CycleTable

__all__ = [
    "DEFAULT_SCENARIO",
    "RMM",
    "Cycle",
    "CycleSearch",
    "CycleTable",
    "Geometry",
    "OutcomeModel",
    "RMMAssessment",
    "RMMParams",
    "Room",
    "SearchResult",
    "State",
    "TabularMDP",
    "as_state",
    "load_geometry",
    "plain_enumeration",
    "select_best",
]
