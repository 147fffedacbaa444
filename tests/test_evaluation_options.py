"""The registry's option contract (issue 28 item 1) and Q-learning's --tile auto (item 5)."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

from revtool import evaluation as ev
from revtool.core.errors import UsageError
from revtool.evaluation.registry import MethodContext

ROOT = Path(__file__).resolve().parents[1]
GENERIC = ("revtool/evaluation/runner.py", "revtool/evaluation/from_logs.py", "revtool/evaluation/registry.py",
           "revtool/evaluation/outputs.py", "revtool/evaluation/metrics.py", "revtool/evaluation/scoring.py",
           "revtool/evaluation/prequential.py", "revtool/evaluation/__init__.py", "revtool/cli/evaluate.py")
PRIOR_KINDS = {"reversibility", "qtable"}  # file kinds in MethodContext.priors (a model file's kind, not a method)


def _literal_method_names(path: Path) -> list[tuple[int, str]]:
    """String constants (docstrings and doctests aside) equal to a registered method name, except a
    prior kind as the key of a ``(kind, value)`` pair (the priors mapping)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)) and n.body
            and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    keys = {id(n.elts[0]) for n in ast.walk(tree) if isinstance(n, ast.Tuple) and len(n.elts) == 2
            and isinstance(n.elts[0], ast.Constant) and n.elts[0].value in PRIOR_KINDS}
    return [(n.lineno, n.value) for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
            and n.value in ev.names() and id(n) not in docs and id(n) not in keys]


@pytest.mark.parametrize("path", GENERIC)
def test_no_method_name_outside_its_module(path):
    """The evaluation package outside methods/ and the CLI name no method: what trivial and Q-learning need
    goes through the registry's contract (reference, options, prepare, artefacts, notes, warnings)."""
    assert _literal_method_names(ROOT / path) == []


def test_the_check_sees_a_literal_name(tmp_path):
    f = tmp_path / "x.py"
    f.write_text('"""doc: qlearning"""\nif name == "trivial":\n    pass\npriors = (("reversibility", 1),)\n')
    assert _literal_method_names(f) == [(2, "trivial")]


def test_methods_declare_their_options():
    opts = ev.registry.options()
    assert {"tile", "q_variant", "reward", "alpha"} <= set(opts) and opts["tile"][1] == ("qlearning",)
    assert opts["unimodal"][0].choices == ("global", "robust") and opts["unimodal"][1] == ("per-action-thresholds",)
    assert opts["channel_weights"][0].default == "noise"
    for opt, _ in opts.values():
        assert opt.help and opt.flag.startswith("--")
    assert ev.parse_options({"tile": "100,168", "q_variant": "appA", "alpha": "0.5"}) == {
        "tile": (100.0, 168.0), "q_variant": "appA", "alpha": 0.5}
    with pytest.raises(UsageError, match=r"--alpha: expected a learning rate in \(0, 1\]"):
        ev.parse_options({"alpha": 1e308})
    with pytest.raises(UsageError, match="--unimodal: choose global, robust"):
        ev.parse_options({"unimodal": "both"})


def test_a_new_methods_option_reaches_it_and_the_help(monkeypatch, cli):
    """A method declares an option: evaluate --help shows it, and its value reaches the method's context."""
    from revtool.evaluation import registry

    seen = {}

    def run(table, context):
        seen["bias"] = context.option("bias")
        n = len(table)
        return ev.MethodOutput(np.zeros(n, np.int8), np.zeros(n), "score", np.zeros(n))

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    ev.register(ev.Method("biased", "biased", "tab:gray", uses_labels=False, run=run, default=False,
                          options=(ev.MethodOption("bias", float, 0.25, "How biased."),)))
    from revtool.reversibility.synthetic import khepera_like

    t = khepera_like(60, seed=1)
    ev.evaluate(t, methods=["biased"])
    assert seen["bias"] == 0.25
    ev.evaluate(t, methods=["biased"], context=MethodContext(options=ev.parse_options({"bias": "0.75"})))
    assert seen["bias"] == 0.75
    from revtool.cli.evaluate import method_option_parameters

    assert "opt_bias" in [p.name for p in method_option_parameters()]


def test_help_lists_the_method_options(cli, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")
    code, out, _ = cli("evaluate", "--help")
    assert code == 0 and "Method options" in out
    flat = out.replace(" ", "")
    for flag in ("--tile", "--q-variant", "--reward", "--alpha", "--unimodal", "--channel-weights"):
        assert flag in out, flag
    assert "<appA|appB>" in flat and "<global|robust>" in flat and "Default:168." in flat


# ----------------------------------------------------------------------------- --tile auto


@pytest.fixture(scope="module")
def khepera(tmp_path_factory):
    """A simulated Khepera pairs run (readings 0-100 mm: tile 168 is one cell per action) and its training run."""
    from sim_logger.run import run

    d = tmp_path_factory.mktemp("kh")
    run("khepera-triangle-v1", "pairs", 600, 1001, d / "train.mcap")
    run("khepera-triangle-v1", "pairs", 600, 1, d / "test.mcap")
    return d / "train.mcap", d / "test.mcap"


def test_tile_auto_beats_the_degenerate_thesis_tile(khepera):
    from revtool.evaluation.qlearning import choose_tile
    from revtool.logs import read_steps

    train, test = (read_steps(p) for p in khepera)
    thesis = ev.evaluate(test, methods=["qlearning"], train=train).summary()
    assert thesis["methods"]["qlearning"]["balanced_accuracy"] == 0.5  # 168 on Khepera: the trivial predictor
    ctx = MethodContext(train=train, options=ev.parse_options({"tile": "auto"}))
    auto = ev.evaluate(test, methods=["qlearning", "trivial"], context=ctx)
    s = auto.summary()
    chosen = s["qlearning"]["tile_auto"]
    assert s["qlearning"]["tile"] == chosen["chosen"] < 168 and chosen["scores"][0] == 0.5
    assert s["methods"]["qlearning"]["balanced_accuracy"] > 0.55  # beats trivial on the scored log
    assert "--tile auto chose tile" in auto.runs["qlearning"].notes[0] and not auto.runs["qlearning"].warnings
    # deterministic, and chosen on the training log only: a different test log does not change the choice
    assert choose_tile(train) == choose_tile(train)
    again = ev.evaluate(test.select(np.arange(300)), methods=["qlearning"], context=ctx).summary()
    assert again["qlearning"]["tile_auto"] == chosen


def test_tile_auto_on_the_command_line(cli, khepera):
    train, test = khepera
    code, out, err = cli("evaluate", str(test), "--train", str(train), "--methods", "qlearning,trivial", "--tile", "auto",
                         "--json", "--quiet")
    assert code == 0, err
    s = json.loads(out)
    assert s["qlearning"]["tile_auto"]["chosen"] == s["qlearning"]["tile"] < 168
    code, _, err = cli("evaluate", str(test), "--train", str(train), "--methods", "qlearning", "--tile", "auto")
    assert code == 0 and "--tile auto chose tile" in err
    code, _, err = cli("evaluate", str(test), "--methods", "qlearning", "--tile", "auto", "--quiet")
    assert code != 0 and "--tile auto chooses the tile on the --train logs" in err and "Traceback" not in err
