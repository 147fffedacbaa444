"""Hostile CLI use, round 2 (issue 26 items 5, 12, 13, 14, 16, 17, 18).

Usage errors are one click-style ``error:`` line and exit 2 whatever the option's values
come from (a fixed choice or a registry); sizes, ranges and files given for later stages
are checked before any work; extreme numbers give an error or a finite answer, never an
internal error or a RuntimeWarning; a stop signal at any point ends a command with exit
130 and one ``error: interrupted`` line.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any, get_args, get_origin

import numpy as np
import pytest

from revtool.cli import COMMANDS

REVTOOL = Path(sys.executable).with_name("revtool")
K = "khepera-triangle-v1"


def one_error_line(code: int, err: str, expect: int = 1) -> str:
    assert code == expect, err
    assert "Traceback" not in err and "internal error" not in err, err
    lines = [line for line in err.strip().splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and err.strip().splitlines()[-1] == lines[0], err
    return lines[0]


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> Path:
    """k.mcap (`collect --scenario khepera-triangle-v1 --steps 400 --seed 1`) and a copy of it."""
    from conftest import run_cli

    d = tmp_path_factory.mktemp("round2")
    code, _, err = run_cli("collect", "--scenario", K, "--steps", "400", "--seed", "1", "-o", str(d / "k.mcap"), "-q")
    assert code == 0, err
    (d / "copy.mcap").write_bytes((d / "k.mcap").read_bytes())
    return d


# -- item 5: one exit code and one message for every bad option value ------------------------


def _command(name: str) -> Any:
    import typer

    from revtool.cli import app

    group = typer.main.get_command(app)
    return group.resolve_command(typer.Context(group), [name])[1]  # loads the command's module


def _choices(param: Any) -> tuple[str, ...] | None:
    """The valid values of an option: its OneOf registry's, or its Literal's; None for others."""
    from revtool.cli.common import OneOf

    info = param.type_descriptor.parameter_info
    if isinstance(info.parser, OneOf):
        return info.parser.choices()
    ann = param.type_descriptor.annotation
    for _ in range(3):  # Literal inside X | None or list[X]
        if get_origin(ann) is not None and str(get_origin(ann)) == "typing.Literal":
            return tuple(str(v) for v in get_args(ann))
        args = [a for a in get_args(ann) if a is not type(None)]
        if not args:
            return None
        ann = args[0]
    return None


def test_every_option_with_named_values_refuses_others_alike(cli):
    """Walk every command's options: each that takes names (a Literal or a registry) refuses an
    unknown one with exit 2 and click's message listing every valid value, before any work."""
    from revtool.cli.common import OneOf

    registry_backed = set()
    checked = 0
    for name in COMMANDS:
        for param in _command(name).params:
            choices = _choices(param)
            if choices is None or not getattr(param, "opts", None):
                continue
            if isinstance(param.type_descriptor.parameter_info.parser, OneOf):
                registry_backed.add((name, param.opts[0]))
            flag = param.opts[0]
            code, _, err = cli(name, flag, "no-such-value")
            line = one_error_line(code, err, expect=2)
            shown = " / ".join(f"'{o}'" for o in param.opts)
            assert line.startswith(f"error: Invalid value for {shown}: Value error, 'no-such-value' is not one of "), line
            assert all(repr(c) in line for c in choices), (name, flag, line)
            checked += 1
    assert registry_backed >= {("evaluate", "--methods"), ("coverage", "--governor"), ("shield", "--scenario"),
                               ("shield", "--agent"), ("shield", "--condition"), ("collect", "--scenario"),
                               ("collect", "--recipe"), ("cycles", "--scenario")}
    assert checked >= 30


@pytest.mark.parametrize("args", [
    ["evaluate", "{d}/k.mcap", "--methods", "foo"],
    ["evaluate", "{d}/k.mcap", "--methods", "trivial,foo"],
    ["coverage", "-g", "yolo", "-o", "{d}/cov"],
    ["shield", "--scenario", "mars-v1", "-o", "{d}/sh"],
    ["collect", "--scenario", "mars-v1", "--steps", "5", "-o", "{d}/m.mcap"],
    ["cycles", "--scenario", "mars-v1", "-o", "{d}/m.rvt"],
    ["collect", "--recipe", "no-such-recipe", "-o", "{d}/runs"],
], ids=["methods", "methods-list", "governor", "shield-scenario", "collect-scenario", "cycles-scenario", "recipe"])
def test_registry_values_are_usage_errors_like_a_fixed_choice(cli, logs, args):
    args = [a.format(d=logs) for a in args]
    code, _, err = cli(*args)
    line = one_error_line(code, err, expect=2)
    bad = next(a for a in ("foo", "yolo", "mars-v1", "no-such-recipe") if a in " ".join(args))
    assert re.match(rf"error: Invalid value for '--[a-z]+'( / '-[a-z]')?: Value error, '{bad}' is not one of '", line), line
    assert line.endswith(f" (see 'revtool {args[0]} --help')")
    # the same shape as a fixed choice's (a Literal option)
    code, _, fixed = cli("collect", "--pattern", "foo", "-o", str(logs / "p.mcap"))
    assert code == 2 and fixed.startswith("error: Invalid value for '--pattern': Value error, 'foo' is not one of 'pairs'")
    assert not any((logs / n).exists() for n in ("cov", "sh", "m.mcap", "m.rvt", "runs", "p.mcap"))


def test_scenario_files_still_pass_the_registry_check(cli, tmp_path):
    code, _, err = cli("collect", "--scenario", str(tmp_path / "mine.toml"), "--steps", "5", "-o", str(tmp_path / "x.mcap"))
    assert "mine.toml: no such scenario file" in one_error_line(code, err, expect=1)


# -- item 12: the size of a collection is checked from the numbers ------------------------------


def test_many_runs_are_refused_before_the_job_list_is_built(cli, tmp_path):
    import tracemalloc

    tracemalloc.start()
    t0 = time.perf_counter()
    code, _, err = cli("collect", "--scenario", K, "--steps", "40", "--runs", "300000", "-o", str(tmp_path / "runs"))
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert re.search(r"for 300000 run\(s\) of 40 steps .*add --yes", one_error_line(code, err, expect=2))
    assert seconds < 10 and peak < 50e6, (seconds, peak)
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_a_recipe_of_10_to_the_8_runs_is_refused_at_once(tmp_path):
    """In a process limited to 1 GB: building 10^8 jobs first (1.5 GB after 25 s) cannot pass."""
    recipe = tmp_path / "huge.toml"
    recipe.write_text(f'scenario = "{K}"\npattern = "pairs"\nsteps = 40\nruns = 100000000\n')
    limit = "import resource; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
    for extra in ([], ["--yes"]):
        code = (f"{limit}import sys; from revtool.cli import main; "
                f"sys.exit(main(['collect', '--recipe', {str(recipe)!r}, '-o', {str(tmp_path / 'runs')!r}, *{extra!r}]))")
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert time.perf_counter() - t0 < 60
        # over the free space (exit 1), or without --yes over 2 GB (exit 2) where a disk holds 5 TB
        line = one_error_line(p.returncode, p.stderr, expect=p.returncode if p.returncode in (1, 2) else 1)
        assert "for 100000000 run(s) of 40 steps" in line, line
    assert not (tmp_path / "runs").exists()


# -- item 13: no internal error for a user's input ----------------------------------------------


def test_alpha_beyond_a_rate_is_a_usage_error(cli, logs):
    for value in ("1e308", "-1", "0", "nan"):
        code, _, err = cli("evaluate", str(logs / "k.mcap"), "--alpha", value, "-q")
        assert "--alpha: expected a learning rate in (0, 1]" in one_error_line(code, err, expect=2)
    code, _, err = cli("evaluate", str(logs / "k.mcap"), "--alpha", "0.5", "--methods", "qlearning", "-q")
    assert code == 0, err


def test_cycles_grid_inf_is_refused_before_any_work(cli, tmp_path):
    from revtool.core.errors import ModelError
    from revtool.rmm import CycleTable, OutcomeModel, load_geometry

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for grid in ("inf", "2"):
            code, _, err = cli("cycles", "--grid", grid, "--max-depth", "2", "-o", str(tmp_path / "t.rvt"))
            assert "--grid" in one_error_line(code, err, expect=2)
        code, _, err = cli("cycles", "--c-min", "-inf", "--max-depth", "2", "-o", str(tmp_path / "t.rvt"))
        assert "--c-min" in one_error_line(code, err, expect=2)
        for grid in (math.inf, math.nan, 1e-9):
            with pytest.raises(ModelError, match="grid must be in"):
                CycleTable.build(OutcomeModel.nominal(load_geometry("coverage-room-v1")), max_len=2, grid=grid)
    assert not (tmp_path / "t.rvt").exists()


def test_a_name_too_long_is_one_error_line_for_every_command(cli, logs, tmp_path):
    from conftest import run_cli

    assert run_cli("learn", str(logs / "k.mcap"), "-o", str(tmp_path / "k.rmodel"), "-q")[0] == 0
    long = str(tmp_path / ("a" * 5000))
    deep = str(tmp_path / ("d/" * 2100)) + "x.rmodel"
    for args in (["learn", str(logs / "k.mcap"), "-o", long], ["learn", str(logs / "k.mcap"), "-o", f"{tmp_path}/{'b' * 250}.rmodel"],
                 ["export", str(tmp_path / "k.rmodel"), "-o", long + ".json"], ["identify-pairs", str(logs / "k.mcap"), "-o", long],
                 ["collect", "--scenario", K, "--steps", "3", "-o", long + ".mcap"],
                 ["collect", "--scenario", K, "--steps", "3", "--runs", "2", "-o", long],
                 ["evaluate", str(logs / "k.mcap"), "--predictions", long + ".csv"], ["cycles", "--max-depth", "1", "-o", long],
                 ["coverage", "-g", "no-safety", "-o", long], ["learn", str(logs / "k.mcap"), "-o", deep]):
        code, _, err = cli(*args, "-q")
        line = one_error_line(code, err)
        assert re.search(r"(file name|path) too long \(", line) and len(line) < 300, line
    for args in (["inspect", long], ["learn", long, "-o", str(tmp_path / "m.rmodel")], ["export", long],
                 ["evaluate", long], ["collect", "--scenario", long + ".toml", "--steps", "3", "-o", str(tmp_path / "c.mcap")]):
        code, _, err = cli(*args, "-q")
        line = one_error_line(code, err)
        assert "file name too long" in line and len(line) < 300, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.rmodel"]


def _scenario_with(tmp_path: Path, name: str, extra: str = "", replace: tuple[str, str] | None = None) -> Path:
    from sim_logger.scenario import _builtin_dir

    text = _builtin_dir().joinpath(f"{K}.toml").read_text()
    text = text.replace(f'id = "{K}"', f'id = "{name}-v1"')
    if replace is not None:
        assert replace[0] in text
        text = text.replace(*replace)
    path = tmp_path / f"{name}.toml"
    path.write_text(text + extra)
    return path


def test_an_unknown_table_holding_a_deep_array_is_an_unknown_key(cli, tmp_path):
    from sim_logger import load_scenario
    from sim_logger.errors import RecipeError, ScenarioError
    from sim_logger.recipes import load_recipe

    deep = _scenario_with(tmp_path, "deep", "\n[extra]\nx = " + "[" * 500 + "]" * 500 + "\n")
    with pytest.raises(ScenarioError, match=r"deep\.toml: extra: unknown key \(known: actions, area, "):
        load_scenario(deep)
    code, _, err = cli("collect", "--scenario", str(deep), "--steps", "5", "-o", str(tmp_path / "d.mcap"))
    assert "extra: unknown key" in one_error_line(code, err)
    deeper = _scenario_with(tmp_path, "deeper", "\n[robot2]\nx = " + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = cli("collect", "--scenario", str(deeper), "--steps", "5", "-o", str(tmp_path / "d.mcap"))
    assert "nested too deeply" in one_error_line(code, err)
    recipe = tmp_path / "r.toml"
    recipe.write_text(f'scenario = "{K}"\npattern = "pairs"\nsteps = 10\n[junk]\nx = ' + "[" * 500 + "]" * 500 + "\n")
    with pytest.raises(RecipeError, match=r"r\.toml: junk: unknown key"):
        load_recipe(recipe)
    rules = tmp_path / "rules.toml"
    rules.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = cli("cycles", "--rules", str(rules), "--state", "3,3,0,5,5", "--action", "F")
    assert "nested too deeply" in one_error_line(code, err)
    assert not (tmp_path / "d.mcap").exists()


def test_extreme_arrays_give_finite_answers_or_errors_never_runtime_warnings():
    """The numeric layers beyond any log's range (readings x scale stay below 1e45): the
    distances, the automatic thresholds, the ray cast. RuntimeWarnings are errors here."""
    import dataclasses

    from revtool.core.distances import Distance
    from revtool.reversibility import ReversibilityModel, ReversibilityParams
    from revtool.reversibility.memory import extract
    from revtool.reversibility.synthetic import khepera_like
    from revtool.reversibility.thresholds import auto_eps_orig, noise_weights
    from sim_logger import load_scenario
    from sim_logger.errors import SimError
    from sim_logger.sensors import RayCaster

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        m = np.array([[3e200, 4e200], [3.0, 4.0], [1e308, -1e308]])
        d = Distance("euclidean")
        assert d.to_point(m, np.zeros(2)).tolist() == pytest.approx([5e200, 5.0, math.sqrt(2) * 1e308])
        assert d.rowwise(m, np.zeros((3, 2))).tolist() == d.to_point(m, np.zeros(2)).tolist()
        assert d.gathered(m, np.ascontiguousarray(m.T), np.arange(3), np.zeros((1, 2)), np.zeros(3, dtype=int)).tolist() == \
            d.to_point(m, np.zeros(2)).tolist()
        assert Distance("sqeuclidean").to_point(m, np.zeros(2)).tolist() == [math.inf, 25.0, math.inf]
        assert Distance("scaled", np.array([1e-200, 1.0])).to_point(m, np.zeros(2))[0] == pytest.approx(4e200)
        assert Distance("manhattan").to_point(m, np.zeros(2)).tolist() == pytest.approx([7e200, 7.0, math.inf])
        tab = khepera_like(300, seed=1)
        for f in (1e160, 1e300):
            big = dataclasses.replace(tab, state_before=tab.state_before * f, state_after=tab.state_after * f)
            rev = extract(big, big.action_set.reverse_ids())
            for name in ("euclidean", "sqeuclidean", "manhattan"):
                eps, _ = auto_eps_orig(rev, Distance(name))
                assert eps > 0 and not math.isnan(eps)
            w, _ = noise_weights(rev)
            assert np.isfinite(w).all()
            for pred in ("faithful", "noise-aware"):
                ReversibilityModel.fit(big, ReversibilityParams(predictor=pred))
        tiny = dataclasses.replace(tab, state_before=tab.state_before * 1e-310, state_after=tab.state_after * 1e-310)
        assert np.isfinite(noise_weights(extract(tiny, tiny.action_set.reverse_ids()))[0]).all()
        for scenario in ("scitos-room-v1", "coverage-room-v1", K):
            caster = RayCaster(load_scenario(scenario))
            for pose in ((1e200, 1e200, 0.0), (1e160, 0.0, 0.0), (math.nan, 0.0, 0.0), (3.0, 3.0, math.inf)):
                with pytest.raises(SimError, match="outside the simulated world"):
                    caster.cast(*pose)
            with pytest.raises(SimError, match="outside the simulated world"):
                caster.cast(3.0, 3.0, 1e300, extra_circle=(1e200, 1e200, 0.1))
            assert caster.cast(3.0, 3.0, 1e300).shape == (len(caster.angles),)


def test_scenario_bodies_too_small_for_the_physics_are_refused(cli, tmp_path):
    path = _scenario_with(tmp_path, "speck", replace=("radius = 0.035", "radius = 1e-300"))
    code, _, err = cli("collect", "--scenario", str(path), "--steps", "3", "-o", str(tmp_path / "s.mcap"))
    assert "robot.radius: input should be greater than or equal to 0.001" in one_error_line(code, err)


# -- item 14: no minutes of work before a refusal -----------------------------------------------


def test_a_physics_step_too_small_for_the_actions_is_refused_when_read(cli, tmp_path):
    path = _scenario_with(tmp_path, "tiny-dt", replace=("dt = 0.1", "dt = 1e-9"))
    t0 = time.perf_counter()
    code, _, err = cli("collect", "--scenario", str(path), "--steps", "20", "-o", str(tmp_path / "t.mcap"))
    assert time.perf_counter() - t0 < 10
    line = one_error_line(code, err)
    assert "physics.dt: 1e-09 s is too small for action 'F'" in line and "at most 10000" in line
    slow = _scenario_with(tmp_path, "patient", replace=("timeout_factor = 2.0", "timeout_factor = 1000.0"))
    code, _, err = cli("collect", "--scenario", str(slow), "--steps", "3", "-o", str(tmp_path / "p.mcap"), "-q")
    assert code == 0, err  # its actions are fine; only the continuous pattern's largest motion is not
    code, _, err = cli("collect", "--scenario", str(slow), "--steps", "3", "--pattern", "continuous", "-o",
                       str(tmp_path / "c.mcap"), "-q")
    assert "patterns.continuous" in one_error_line(code, err)
    assert not (tmp_path / "t.mcap").exists() and not (tmp_path / "c.mcap").exists()


@pytest.mark.slow
def test_files_and_depths_for_later_stages_are_checked_first(logs, tmp_path):
    """In a subprocess with a time limit: the old order built a cycle table (minutes) first."""
    cases = [(["coverage", "--model", str(logs / "k.mcap"), "-o", str(tmp_path / "c1")], 1, str(logs / "k.mcap")),
             (["coverage", "--cycle-table", str(logs / "k.mcap"), "-o", str(tmp_path / "c2")], 1, str(logs / "k.mcap")),
             (["shield", "--rmm-depth", "0", "-s", "coverage-room-v1", "-c", "rmm,preloaded", "-o", str(tmp_path / "s")], 2,
              "--rmm-depth: must be in [1, 20]")]
    for args, expect, word in cases:
        t0 = time.perf_counter()
        p = subprocess.run([str(REVTOOL), *args, "-q"], capture_output=True, text=True, timeout=120)
        assert time.perf_counter() - t0 < 30, args
        assert word in one_error_line(p.returncode, p.stderr, expect=expect)
    assert list(tmp_path.iterdir()) == []


# -- item 16: answers that looked fine -------------------------------------------------------


def test_training_on_the_test_log_is_warned_about(cli, logs):
    for train in ("copy.mcap", "k.mcap"):
        code, out, err = cli("evaluate", str(logs / "k.mcap"), "--train", str(logs / train), "--methods", "trivial,reversibility")
        assert code == 0, err
        warned = [line for line in err.splitlines() if line.startswith("warning: --train")]
        assert len(warned) == 1 and f"is the test log {logs / 'k.mcap'}" in warned[0], err
        code, out, _ = cli("evaluate", str(logs / "k.mcap"), "--train", str(logs / train), "--methods", "trivial", "--json")
        assert code == 0 and any("is the test log" in w for w in json.loads(out)["warnings"])
    other = logs / "other.mcap"
    from conftest import run_cli

    assert run_cli("collect", "--scenario", K, "--steps", "100", "--seed", "2", "-o", str(other), "-q")[0] == 0
    code, out, _ = cli("evaluate", str(logs / "k.mcap"), "--train", str(other), "--methods", "trivial", "--json")
    assert code == 0 and not any("is the test log" in w for w in json.loads(out).get("warnings", []))


def test_rules_queries_refuse_what_they_cannot_answer(cli, tmp_path):
    rules = tmp_path / "rules.toml"
    rules.write_text('[[rule]]\nname = "all"\ndecision = "allow"\n')
    for state in ("nan,3,0,5,5", "3,inf,0,5,5"):
        code, _, err = cli("cycles", "--rules", str(rules), "--state", state, "--action", "F")
        assert "--state: expected five finite numbers" in one_error_line(code, err, expect=2)
    code, _, err = cli("cycles", "--rules", str(rules), "--state", "3,3,0,5,5", "--action", "Z")
    assert "--action 'Z': unknown action (actions: f, F, b, B, L, R)" in one_error_line(code, err, expect=2)
    code, out, err = cli("cycles", "--rules", str(rules), "--state", "3,3,0,5,5", "--action", "F")
    assert code == 0 and out.startswith("F: allowed"), err


@pytest.mark.parametrize("flag", ["-a", "-c", "-s", "--agent", "--condition", "--scenario"])
@pytest.mark.parametrize("value", ["", ",", " "])
def test_an_empty_list_value_is_a_usage_error(cli, tmp_path, flag, value):
    code, _, err = cli("shield", flag, value, "--seeds", "1", "--steps", "100", "-o", str(tmp_path / "sh"))
    assert f"Value error, {value!r} is not one of '" in one_error_line(code, err, expect=2)
    assert not (tmp_path / "sh").exists()


# -- item 18: messages name the options of the command that printed them -------------------------


def test_shield_messages_name_shields_options(cli, tmp_path):
    from revtool.core.errors import UsageError
    from revtool.shield.benchmark import train_prior

    code, _, err = cli("shield", "--steps", "30", "-o", str(tmp_path / "a"))
    line = one_error_line(code, err, expect=2)
    assert "--steps: must be at least 100" in line and "window >=" not in line and "--window" not in line
    code, _, err = cli("shield", "--seeds", "0", "-o", str(tmp_path / "b"))
    assert "--seeds: must be at least 1" in one_error_line(code, err, expect=2)
    code, _, err = cli("shield", "--train-steps", "2", "-o", str(tmp_path / "c"))
    line = one_error_line(code, err, expect=2)
    assert "--train-steps: must be at least 100" in line and "--eps-orig" not in line
    with pytest.raises(UsageError, match=r"--train-steps 2: the pre-loaded model of khepera-triangle-v1 cannot be learned") as e:
        train_prior(K, 2, 1000)
    assert "--eps-orig" not in str(e.value) and "revtool-shield-" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


# -- item 17: a stop signal at any point: exit 130 and one error line -------------------------------


def _interrupt_at(point: str, args: list[str], folder: Path, sig: int = signal.SIGINT, swallow: bool = False
                  ) -> tuple[int, str]:
    """Run ``revtool ARGS`` until it reaches pause point ``point`` (revtool.core.interrupts.pause_point),
    send ``sig`` there; return (exit code, stderr)."""
    env = {**os.environ, "REVTOOL_PAUSE_AT": point, "REVTOOL_PAUSE_DIR": str(folder)}
    if swallow:
        env["REVTOOL_PAUSE_SWALLOW"] = "1"
    p = subprocess.Popen([str(REVTOOL), *args], env=env, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    deadline = time.monotonic() + 120
    while not (folder / point).exists() and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    reached = (folder / point).exists()
    if p.poll() is None:
        p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert reached, f"{point} not reached: {err}"
    return p.returncode, err


def _assert_interrupted(code: int, err: str) -> None:
    assert code == 130, (code, err)
    assert "Traceback" not in err and "From cffi callback" not in err, err
    assert [line for line in err.splitlines() if line.startswith("error:")] == ["error: interrupted"], err
    assert err.strip().splitlines()[-1] == "error: interrupted", err


@pytest.mark.slow
@pytest.mark.parametrize(("point", "sig", "swallow"), [
    ("progress", signal.SIGINT, False),
    ("progress", signal.SIGINT, True),  # swallowed where it was raised, as a C callback does
    ("progress", signal.SIGTERM, True),
    ("commit", signal.SIGINT, False),  # held while the outputs are moved into place
    ("committed", signal.SIGINT, False),  # after the outputs are in place, before the final lines
    ("finished", signal.SIGINT, False),  # after the command's last line, before the process ends
    ("finished", signal.SIGTERM, False),
], ids=["progress", "progress-swallowed", "progress-swallowed-term", "commit", "committed", "finished", "finished-term"])
def test_a_signal_at_any_point_ends_with_exit_130_and_one_line(logs, tmp_path, point, sig, swallow):
    out = tmp_path / "m.rmodel"
    code, err = _interrupt_at(point, ["learn", str(logs / "k.mcap"), "-o", str(out)], tmp_path, sig, swallow)
    _assert_interrupted(code, err)
    left = sorted(p.name for p in tmp_path.iterdir() if p.name != point)
    assert left in ([], ["m.rmodel"]), left  # all or nothing, no temporary, no claim file
    if point in ("progress", "commit"):
        assert not out.exists()  # interrupted before its commit, or the commit it was held through
    if point == "finished":
        assert out.exists()


@pytest.mark.slow
def test_a_signal_after_shields_last_line_is_reported(tmp_path):
    args = ["shield", "-s", K, "-a", "random", "-c", "none", "--seeds", "1", "--steps", "100", "-o", str(tmp_path / "sh")]
    code, err = _interrupt_at("finished", args, tmp_path)
    assert "wrote " in err
    _assert_interrupted(code, err)


def test_a_signal_held_by_a_failing_critical_section_is_not_lost():
    from revtool.core.interrupts import deferred, handled

    with handled(), pytest.raises(KeyboardInterrupt) as caught, deferred():
        os.kill(os.getpid(), signal.SIGINT)
        raise OSError("the rename failed")
    assert isinstance(caught.value.__cause__, OSError)
    with handled(), pytest.raises(KeyboardInterrupt), deferred():
        os.kill(os.getpid(), signal.SIGINT)


def test_importing_the_cli_leaves_the_importers_handlers():
    code = ("import signal; h = signal.getsignal(signal.SIGINT); import revtool.cli; "
            "assert signal.getsignal(signal.SIGINT) is h; print('ok')")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr
