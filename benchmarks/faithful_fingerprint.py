"""A fingerprint of the faithful reversibility predictor's output (issue 14: "unchanged").

Simulates the reproduction's seed-1 runs (``khepera-triangle-v1`` and ``scitos-box-v1``,
``pairs``, 5200 steps: Figs. 4.4/4.5), reads them, runs the faithful model online with
automatic thresholds (``online_assess``, ``eps_orig="auto"``, ``eps_rev="auto"``) and prints
the first 12 hex digits of the SHA-256 of its predictions and v_rev values. Equal
fingerprints from two checkouts mean byte-identical predictions; to fingerprint another
checkout with this one's environment, put it first on the path:

    .venv/bin/python benchmarks/faithful_fingerprint.py
    PYTHONPATH=/path/to/other/checkout .venv/bin/python benchmarks/faithful_fingerprint.py
"""

from __future__ import annotations

import hashlib
import sys
import tempfile
from pathlib import Path

import numpy as np

RUNS = (("khepera-triangle-v1", 5200, 1), ("scitos-box-v1", 5200, 1))


def main() -> int:
    import revtool
    from revtool.logs import read_steps
    from revtool.reversibility import ReversibilityParams, online_assess
    from sim_logger import run

    print(f"revtool from {Path(revtool.__file__).parent}")
    with tempfile.TemporaryDirectory() as tmp:
        for scenario, steps, seed in RUNS:
            log = Path(tmp) / f"{scenario}-s{seed}.mcap"
            run(scenario, "pairs", steps, seed, log)
            res = online_assess(read_steps(log), ReversibilityParams(eps_orig="auto", eps_rev="auto"))
            data = np.asarray(res.prediction).tobytes() + np.asarray(res.v_rev, np.float64).tobytes()
            print(f"{scenario} pairs {steps} steps seed {seed}: {hashlib.sha256(data).hexdigest()[:12]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
