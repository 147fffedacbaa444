"""The safety module (thesis §3.2, Fig. 3.1): rules first, in order, then the sub-module."""

from __future__ import annotations

import math

import numpy as np
import pytest

from revtool.core.assessment import Assessment, assess_each
from revtool.core.errors import RevtoolError, RulesError
from revtool.rmm import RMM, OutcomeModel, load_geometry
from revtool.safety import Decision, SafetyModule, channel_value

ACTIONS = ["f", "F", "b", "B", "L", "R"]


@pytest.fixture(scope="module")
def rmm():
    g = load_geometry("coverage-room-v1")
    return RMM(OutcomeModel.nominal(g), room=g.room)


def write(tmp_path, text: str):
    p = tmp_path / "rules.toml"
    p.write_text(text)
    return p


FREE = {"pose": (3.0, 3.0, 0.0), "object": (5.0, 5.0), "front": 2.0}
WALL = {"pose": (0.8, 3.0, math.pi), "object": (0.35, 3.0), "front": 0.2}


def test_rules_apply_first_in_file_order(tmp_path, rmm):
    p = write(tmp_path, """
sub_module = "rmm"
channels = ["front"]

[[rule]]
name = "close: only backwards"
action = ["F", "f"]
when = [{channel = "front", below = 0.5}]
decision = "deny"

[[rule]]
name = "pushing allowed with a report"
action = "F"
decision = "allow"
post_action = ["B"]

[[rule]]
name = "never reached for F"
action = "F"
decision = "deny"
""")
    sm = SafetyModule.from_rules(p, rmm)
    d = sm.query(WALL, "F")
    assert d == Decision(False, (), "rule close: only backwards: deny")
    d = sm.query(FREE, "F")  # the second rule matches before the third
    assert d.allowed and d.post_action == ("B",) and "pushing allowed" in d.reason
    allowed, post = d
    assert allowed and post == ("B",)


def test_no_rule_matches_then_the_rmm_decides(tmp_path, rmm):
    sm = SafetyModule.from_rules(write(tmp_path, 'sub_module = "rmm"\n'), rmm)
    free = sm.query(FREE, "F")
    assert free.allowed and free.post_action == () and "super-reversible" in free.reason
    wall = sm.query(WALL, "F")  # pushing the object into the wall: C = -inf
    assert not wall.allowed and wall.post_action == () and "irreversible" in wall.reason


def test_prohibited_action_has_no_post_action(tmp_path, rmm):
    with pytest.raises(RulesError, match=r"rules.toml line 5: a denied action has no post-action"):
        SafetyModule.from_rules(write(tmp_path, """sub_module = "rmm"
[[rule]]
action = "F"
decision = "deny"
post_action = ["B"]
"""), rmm)


def test_region_and_moves_object_predicates(tmp_path, rmm):
    p = write(tmp_path, """
sub_module = "rmm"
[[rule]]
name = "obstacle avoidance"
when = [{moves_object = true}]
decision = "deny"
[[rule]]
name = "left strip"
when = [{region = [0.0, 0.0, 1.0, 6.0]}, {channel = "object_dist", above = 1.0}]
decision = "allow"
post_action = ["L"]
""")
    sm = SafetyModule.from_rules(p, rmm)
    push = {"pose": (3.0, 3.0, 0.0), "object": (3.5, 3.0)}
    assert sm.query(push, "F").reason == "rule obstacle avoidance: deny"
    assert sm.query(push, "L").reason.startswith("rmm:")  # rotations never move the object
    strip = {"pose": (0.5, 3.0, 0.0), "object": (4.0, 3.0)}
    assert sm.query(strip, "f") == Decision(True, ("L",), "rule left strip: allow")


class FakeModelFree:
    """Stands in for revtool.reversibility.ReversibilityModel (an Assessor): irreversible when s0 > 10."""

    channels = ("s0", "s1")
    action_names = ("F", "B")

    def assess(self, state, action):
        v = float(np.asarray(state)[0])
        if v < 0:
            return Assessment(math.nan, None, ("B",), 10.0, {"reward": math.nan, "n_selected": 0})
        return Assessment(v, v > 10.0, ("B",) if action == "F" else ("F",), 10.0, {"reward": 10.0 - v, "n_selected": 3})

    def assess_many(self, states, actions):
        return assess_each(self.assess, states, actions)


def test_model_free_sub_module(tmp_path):
    p = write(tmp_path, """
actions = ["F", "B"]
sub_module = "model-free"
unknown = "allow"
[[rule]]
action = "B"
when = [{channel = "s1", above = 5.0}]
decision = "deny"
""")
    sm = SafetyModule.from_rules(p, FakeModelFree())
    assert sm.query(np.array([3.0, 0.0]), "F") == Decision(True, ("B",), "model-free: reversible (Irr = 3)")
    assert sm.query({"state": [30.0, 0.0]}, "F").allowed is False
    assert sm.query({"s0": 30.0, "s1": 0.0}, "F").post_action == ()
    assert sm.query({"s0": -1.0, "s1": 0.0}, "F").reason == "model-free: no prediction (allow)"
    assert not sm.query({"s0": 1.0, "s1": 9.0}, "B").allowed  # the rule
    strict = SafetyModule.from_rules({"actions": ["F", "B"], "sub_module": "model-free"}, FakeModelFree())
    assert not strict.query({"s0": -1.0, "s1": 0.0}, "F").allowed  # unknown = deny by default


def test_sub_module_chosen_in_the_rules_file(tmp_path, rmm):
    both = {"rmm": rmm, "model-free": FakeModelFree()}
    assert SafetyModule.from_rules({"sub_module": "rmm"}, both).kind == "rmm"
    mf = SafetyModule.from_rules({"sub_module": "model-free", "actions": ["F", "B"]}, both)
    assert mf.kind == "model-free"
    none = SafetyModule.from_rules({"sub_module": "none", "unknown": "allow", "actions": ACTIONS})
    assert none.query(FREE, "F").allowed
    with pytest.raises(RulesError, match="sub_module = 'model-free' but the given sub-module is 'rmm'"):
        SafetyModule.from_rules({"sub_module": "model-free"}, rmm)


def test_rmm_built_from_the_rules_file(tmp_path):
    p = write(tmp_path, 'sub_module = "rmm"\n[rmm]\nscenario = "coverage-room-v1"\nc_min = -1.0\n')
    sm = SafetyModule.from_rules(p)
    assert sm.kind == "rmm" and sm.sub_module.params.c_min == -1.0
    assert sm.query(FREE, "F").allowed


@pytest.mark.parametrize(
    "text,match",
    [
        ('sub_module = "rmm"\n\n[[rule]]\naction = ["F", "X"]\ndecision = "deny"\n', r"line 4: unknown action 'X'"),
        ('sub_module = "rmm"\n[[rule]]\ndecision = "allow"\npost_action = ["Q"]\n', r"line 4: unknown action 'Q'"),
        ('sub_module = "rmm"\n[[rule]]\ndecision = "deny"\n[[rule]]\nwhen = [{channel = "lidar7", below = 1}]\n'
         'decision = "deny"\n', r"line 5: unknown channel 'lidar7'"),
        ('sub_module = "rmm"\n[[rule]]\ndecision = "deny"\nwhen = [\n  {channel = "x", between = 1},\n]\n',
         r"line 5: unknown predicate 'between'"),
        ('sub_module = "rmm"\n[[rule]]\ndecision = "maybe"\n', r"line 3: decision must be 'allow' or 'deny'"),
        ('sub_module = "quantum"\n', r"line 1: unknown sub_module 'quantum'"),
        ('sub_module = "rmm"\ncolour = 3\n', r"line 2: unknown key 'colour'"),
        ('sub_module = "rmm"\n[[rule]]\ndecision = "deny"\nwhen = [{channel = "x"}]\n', r"line 4: a channel predicate"),
        ('sub_module = "rmm"\n[[rule]\n', r"not valid TOML"),
    ],
    ids=["action", "post-action", "channel", "predicate", "decision", "sub-module", "key", "no-op", "toml"],
)
def test_rules_file_errors_name_the_line(tmp_path, rmm, text, match):
    with pytest.raises(RulesError, match=match) as err:
        SafetyModule.from_rules(write(tmp_path, text), rmm)
    assert "rules.toml" in str(err.value)
    assert isinstance(err.value, RevtoolError) and err.value.exit_code == 1


def test_dict_rules_errors_name_the_rule(rmm):
    with pytest.raises(RulesError, match="rules: rule 2: unknown action 'X'"):
        SafetyModule.from_rules({"rule": [{"decision": "deny"}, {"action": "X", "decision": "deny"}]}, rmm)


def test_query_errors(tmp_path, rmm):
    sm = SafetyModule.from_rules({"channels": ["front"], "rule": [{"when": [{"channel": "front", "below": 1}],
                                                                    "decision": "deny"}]}, rmm)
    with pytest.raises(RulesError, match="no channel 'front'"):
        sm.query({"pose": (3.0, 3.0, 0.0), "object": (5.0, 5.0)}, "F")
    with pytest.raises(RulesError, match="unknown action 'Z'"):
        sm.query(FREE, "Z")
    with pytest.raises(RulesError, match="no such rules file"):
        SafetyModule.from_rules(tmp_path / "missing.toml", rmm)


def test_builtin_channels():
    s = {"pose": (1.0, 1.0, math.pi / 2), "object": (1.0, 2.0)}
    assert channel_value(s, "object_dist") == pytest.approx(1.0)
    assert channel_value(s, "object_bearing") == pytest.approx(0.0)
    assert channel_value(s, "theta") == pytest.approx(math.pi / 2)


def test_with_the_real_model_free_model(tmp_path):
    """The learn issue's ReversibilityModel (and its numpy-only runtime) as the sub-module."""
    from revtool.reversibility.model import ReversibilityModel
    from revtool.reversibility.synthetic import khepera_like

    table = khepera_like(1500, seed=2)
    model = ReversibilityModel.fit(table)
    sm = SafetyModule.from_rules({"sub_module": "model-free", "unknown": "allow"}, model)
    assert sm.actions == tuple(table.action_set.names)
    decisions = [sm.query(table.state_before[i], table.action_set.names[table.action_id[i]]) for i in range(200)]
    for i, d in enumerate(decisions):
        a = model.assess(table.state_before[i], int(table.action_id[i]))
        if a.prediction == 1:
            assert not d.allowed and d.post_action == ()
        elif a.prediction == 0:
            assert d.allowed and d.post_action == a.undo
        else:
            assert d.allowed and d.post_action == () and "no prediction" in d.reason
    assert any(d.allowed and d.post_action for d in decisions)
    # The same through a saved model file and the numpy-only runtime, chosen in the rules file.
    model.save(tmp_path / "k.rvt")
    rules = tmp_path / "rules.toml"
    rules.write_text('sub_module = "model-free"\nunknown = "allow"\n[model_free]\nmodel = "k.rvt"\n')
    rt = SafetyModule.from_rules(rules)
    for i in range(50):
        name = table.action_set.names[table.action_id[i]]
        assert rt.query(table.state_before[i], name) == sm.query(table.state_before[i], name)


@pytest.mark.slow
def test_imports_numpy_only():
    import subprocess
    import sys

    code = ("import sys, revtool.safety; print(','.join(m for m in ('scipy', 'sklearn', 'matplotlib', 'rosbags', "
            "'typer', 'joblib', 'pymunk', 'mcap', 'revtool.rmm') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == ""
