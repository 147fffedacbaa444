"""Library plotting uses matplotlib's object API: importing and plotting leave the caller's backend alone.

Each module of revtool and sim_logger that imports matplotlib is imported in a fresh process
whose backend was set to "svg" (anything but Agg), and its plotting functions are called;
afterwards the backend is still "svg" and pyplot was never imported (pyplot state is what
changes a notebook user's figures).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LEFT_OUT: tuple[str, ...] = ()

CALLS = {
    "revtool.evaluation.outputs": """
import revtool.evaluation as ev
from revtool.reversibility.synthetic import khepera_like
result = ev.evaluate(khepera_like(300, seed=1), methods=["reversibility", "trivial"])
for name, plot in (("r", ev.plot_rates), ("c", ev.plot_confusion), ("roc", ev.plot_roc)):
    plot(result, out / f"{{name}}.png")
""",
    "revtool.pairs.plots": """
import numpy as np
from revtool.pairs import identify_pairs
from revtool.pairs.plots import plot_pairs
from revtool.core.steptable import Action, ActionSet, StepTable
rng = np.random.default_rng(0)
n, aset = 200, ActionSet((Action("F", (0.1, 0.0)), Action("B", (-0.1, 0.0))))
ids = rng.integers(0, 2, n)
s = rng.random((n + 1, 4))
table = StepTable(state_before=s[:-1], state_after=s[1:], action_id=ids, action_vec=aset.vectors()[ids],
                  collision=np.zeros(n, bool), collision_known=np.ones(n, bool), t=np.arange(n) * 10**9,
                  episode=np.zeros(n, np.int64), channels=("a", "b", "c", "d"), scale=1.0, action_set=aset)
assert plot_pairs(identify_pairs(table), out) == ["fig4.7_single_actions.png", "discrete_pairs.png"]
""",
    "revtool.coverage.plots": """
from revtool.coverage.plots import plot_metrics
runs = {{"no-safety": [{{"cells_covered": 80, "object_displacement_m": 1.5, "navigation_time_s": 900, "actions": 300}}] * 2}}
plot_metrics(runs, out / "m.png")
""",
    "revtool.shield.plots": """
from revtool.shield.benchmark import run_once
from revtool.shield.plots import plot_curves
traces = [run_once("khepera-triangle-v1", "random", c, s, 40, {{}}) for c in ("none", "oracle") for s in (0, 1)]
plot_curves(traces, "khepera-triangle-v1", out / "c.png", window=20)
""",
    "sim_logger.render": """
from sim_logger import World, load_scenario
from sim_logger.render import render_rgb
world = World(load_scenario("khepera-triangle-v1"), seed=0)
assert render_rgb(world, world.scan()).ndim == 3
""",
}


def _plotting_modules() -> list[str]:
    out = []
    for pkg in ("revtool", "sim_logger"):
        for p in sorted((ROOT / pkg).rglob("*.py")):
            if re.search(r"^\s*(import matplotlib|from matplotlib)", p.read_text(encoding="utf-8"), re.M):
                parts = list(p.relative_to(ROOT).with_suffix("").parts)
                name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
                if not name.startswith(LEFT_OUT):
                    out.append(name)
    return out


def test_the_plotting_modules_are_known():
    assert set(_plotting_modules()) == set(CALLS)


@pytest.mark.slow
@pytest.mark.parametrize("module", sorted(CALLS))
def test_plotting_keeps_the_callers_backend(module, tmp_path):
    script = f"""
import sys
from pathlib import Path
import matplotlib
matplotlib.use("svg")
out = Path({str(tmp_path)!r})
import {module}
{CALLS[module].format(tests=str(ROOT / "tests"))}
assert matplotlib.get_backend().lower() == "svg", matplotlib.get_backend()
assert "matplotlib.pyplot" not in sys.modules, "pyplot was imported"
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    if module != "sim_logger.render":
        assert list(tmp_path.glob("*.png"))
