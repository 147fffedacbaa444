"""The registered evaluation methods: importing this package registers them.

One module per method; each calls :func:`revtool.evaluation.registry.register` once when
imported. The import list below is the registration point, and its order is the order of
the default ``--methods`` set, of the tables, the plots' legends and the CSV columns. To
add a method, write its module and add one line here.
"""

# isort: off
from revtool.evaluation.methods import reversibility  # noqa: F401  faithful, Fig. 4.3
from revtool.evaluation.methods import reversibility_improved  # noqa: F401  noise-aware, §6.2
from revtool.evaluation.methods import qlearning  # noqa: F401  the baseline
from revtool.evaluation.methods import trivial  # noqa: F401  always "no collision"
from revtool.evaluation.methods import supervised  # noqa: F401  the ceiling: trained on the collision labels
from revtool.evaluation.methods import per_action_thresholds  # noqa: F401  ε_rev, ε_orig per action (--unimodal)
from revtool.evaluation.methods import reversibility_classifier  # noqa: F401  classifier of the log's own reversals
from revtool.evaluation.methods import temporal  # noqa: F401  precedence estimator (Grinsztajn et al. 2021)
from revtool.evaluation.methods import contact  # noqa: F401  contact assessor: bumper, else stall labels
# isort: on
