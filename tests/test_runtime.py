"""revtool.runtime: numpy-only loading and assess() from the model file and its exports."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from logfactory import write_log

from revtool import runtime
from revtool.core.errors import ModelError, ModelFileError
from revtool.reversibility import ReversibilityModel, ReversibilityParams
from revtool.reversibility.synthetic import KHEPERA_ACTIONS, REVERSE, khepera_like

HEAVY = ("scipy", "sklearn", "matplotlib", "rosbags", "mcap", "typer", "rich", "pymunk", "sim_logger")


def test_runtime_imports_numpy_only():
    code = (
        "import sys, revtool.runtime\n"
        f"heavy = [m for m in sys.modules if m.split('.')[0] in {HEAVY!r}]\n"
        "mine = sorted(m for m in sys.modules if m.startswith('revtool'))\n"
        "print(heavy, mine)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    heavy, mine = out.split("] [")
    assert heavy == "[" and "revtool.runtime" in mine
    # The runtime reads files with the one verified reader (modelfile + modelkinds), the
    # one distance module and answers with the one assessment record (revtool.core.assessment),
    # which import only numpy and the standard library; it assesses with the one assessment
    # core (revtool.core.assess_core) that ReversibilityModel, the online learner and the estimator use.
    assert "revtool.reversibility" not in mine and "revtool.core.steptable" not in mine
    assert set(eval("[" + mine)) <= {"revtool", "revtool._version", "revtool.core", "revtool.files", "revtool.core.errors", "revtool.files.modelfile",
                                     "revtool.files.modelkinds", "revtool.core.distances", "revtool.core.assessment", "revtool.runtime",
                                     "revtool.core.assess_core", "revtool.core.digests"}


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """learn -> export (json, npz) from a real MCAP log, through the CLI."""
    from conftest import run_cli

    d = tmp_path_factory.mktemp("rt")
    tab = khepera_like(900, seed=11)
    log = write_log(d / "k.mcap", (tab.state_before, tab.state_after), list(tab.action_names()), collisions=tab.collision,
                    action_set=KHEPERA_ACTIONS, reverse=REVERSE, scale=1000.0)
    assert run_cli("learn", str(log), "-o", str(d / "k.rmodel"), "-q", "--distance", "scaled")[0] == 0
    assert run_cli("export", str(d / "k.rmodel"), "--format", "json", "-o", str(d / "k.json"), "-q")[0] == 0
    assert run_cli("export", str(d / "k.rmodel"), "--format", "npz", "-o", str(d / "k.npz"), "-q")[0] == 0
    return d, tab


@pytest.mark.slow
@pytest.mark.parametrize("form", ["k.rmodel", "k.json", "k.npz"])
def test_learn_export_runtime_roundtrip(learned, form):
    d, tab = learned
    model = ReversibilityModel.load(d / "k.rmodel")
    rt = runtime.load(d / form)
    rng = np.random.default_rng(0)
    rows = rng.choice(len(tab), 60, replace=False)
    states = np.vstack([model.rev.s_init[:20], tab.state_before[rows].astype(np.float32).astype(np.float64)])
    actions = list(rng.choice(["F", "B", "L", "R"], len(states)))
    predicted = 0
    for s, a in zip(states, actions, strict=True):
        ref = model.assess(s, a)
        v, undo = rt.assess(s, a)
        assert (v == ref.irreversibility) or (np.isnan(v) and np.isnan(ref.irreversibility))
        assert undo == ref.undo == (REVERSE[a],)
        assert rt.is_irreversible(s, a) == (None if ref.prediction < 0 else bool(ref.prediction))
        predicted += ref.prediction >= 0
    assert predicted > 40


def test_runtime_errors(learned, tmp_path):
    d, _ = learned
    rt = runtime.load(d / "k.json")
    with pytest.raises(ModelError, match="channel"):
        rt.assess(np.zeros(3), "F")
    with pytest.raises(ModelError, match="unknown action"):
        rt.assess(np.zeros(8), "Q")
    with pytest.raises(ModelError, match="NaN"):
        rt.assess(np.full(8, np.nan), "F")
    raw = bytearray((d / "k.rmodel").read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (tmp_path / "bad.rmodel").write_bytes(bytes(raw))
    with pytest.raises(ModelFileError):
        runtime.load(tmp_path / "bad.rmodel")
    doc = json.loads((d / "k.json").read_text())
    doc["version"] = runtime.EXPORT_VERSION + 1
    (tmp_path / "newer.json").write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="newer"):
        runtime.load(tmp_path / "newer.json")
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="damaged"):
        runtime.load(tmp_path / "junk.json")
    with pytest.raises(ModelFileError, match="no such file"):
        runtime.load(tmp_path / "missing.npz")


def test_runtime_reads_paper_setting_model(tmp_path):
    tab = khepera_like(600, seed=12)
    model = ReversibilityModel.fit(tab, ReversibilityParams(eps_orig=11000, eps_rev=10000, distance="sqeuclidean"))
    rt = runtime.load(model.save(tmp_path / "p.rmodel"))
    for i in range(0, 600, 37):
        a = int(tab.action_id[i])
        assert rt.assess(tab.state_before[i], a)[0] == model.assess(tab.state_before[i], a).irreversibility
