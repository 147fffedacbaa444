"""The contact assessor as a model file (issue 29 item 2): learned from logs (`revtool learn
--assessor contact`), saved as kind ``contact``, run by the numpy-only runtime, exported.

The runtime's answers equal the in-process ``ContactAssessor``'s bit for bit on a log (values,
verdicts, undo, details; also learning while acting); the labels are the log's bumper topic,
else its stalls, and a simulator log's flag only where it has no other; a file of the new
kind is refused with one ``error:`` line by the commands that cannot use it, and a forged one
by every loader.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import sim_logger
from revtool import runtime
from revtool.core.errors import ModelFileError
from revtool.files import modelfile, modelkinds
from revtool.logs import TopicMap, read_steps
from revtool.pairs.auto_actions import read_with_actions
from revtool.reversibility.contact import ContactAssessor, learn_contact


def _same(a, b) -> None:
    """Two Assessments batches identical to the bit (NaN included)."""
    assert a.irreversibility.tobytes() == b.irreversibility.tobytes()
    assert a.prediction.tobytes() == b.prediction.tobytes()
    assert a.undo == b.undo and a.threshold == b.threshold
    assert set(a.details) == set(b.details)
    for k in a.details:
        assert np.asarray(a.details[k]).tobytes() == np.asarray(b.details[k]).tobytes(), k


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("contact")
    sim_logger.run("scitos-box-v1", "random", 400, 1, d / "train.mcap")
    sim_logger.run("scitos-box-v1", "random", 300, 2, d / "test.mcap")
    return d


@pytest.fixture(scope="module")
def learned(logs) -> tuple[ContactAssessor, Path]:
    ca, _ = learn_contact(read_steps(logs / "train.mcap"))
    return ca, ca.save(logs / "s.cmodel")


def test_runtime_answers_as_the_in_process_assessor_bit_for_bit(logs, learned, tmp_path):
    from revtool.app.export import export_model

    ca, path = learned
    test = read_steps(logs / "test.mcap")
    export_model(path, "json", tmp_path / "s.json")
    export_model(path, "npz", tmp_path / "s.npz")
    ok = test.action_id >= 0
    states, actions = test.state_before[ok], test.action_id[ok]
    want = ca.assess_many(states, actions)
    assert (want.prediction == 1).sum() > 0 and (want.prediction == 0).sum() > 0
    for form in (path, tmp_path / "s.json", tmp_path / "s.npz"):
        rt = runtime.load(form)
        assert type(rt) is runtime.RuntimeContactModel and rt.units == "mm" and rt.action_names == ca.action_names
        _same(rt.assess_many(states, actions), want)
        _same(rt.assess_many(states, [ca.action_names[a] for a in actions]), want)  # by name
        for s, a, i in zip(states[:60], actions[:60], range(60), strict=False):
            one, ref = rt.assess(s, int(a)), ca.assess(s, int(a))
            assert one == ref == want[i] and np.float64(one.irreversibility).tobytes() == np.float64(ref.irreversibility).tobytes()
    # learning while acting: the runtime from the file, and the assessor, through the test log step by step
    rt = runtime.load(path)
    assert isinstance(rt, runtime.RuntimeContactModel)
    again = ContactAssessor.load(path)
    pred = again.run_online(test)
    for t in range(len(test)):
        a = int(test.action_id[t])
        if a >= 0:
            assert rt.assess(test.state_before[t], a).prediction == pred[t]
            rt.add(test.state_before[t], a, bool(test.collision[t]))
    assert all(np.array_equal(x, y) for x, y in zip(rt.contacts, again.contacts, strict=True))
    # ... and that is `revtool evaluate`'s contact method pre-loaded with the training log
    fresh = ContactAssessor.for_table(test).fit(read_steps(logs / "train.mcap"))
    assert fresh.run_online(test).tolist() == pred.tolist()


def test_the_file_round_trips_and_is_deterministic(logs, learned, tmp_path):
    ca, path = learned
    back = ContactAssessor.load(path)
    assert back.to_dict() == ca.to_dict() and back.summary() == ca.summary()
    assert back.save(tmp_path / "again.cmodel").read_bytes() == path.read_bytes()
    manifest, arrays = modelfile.load(path)
    assert manifest["kind"] == "contact" and manifest["units"] == "mm" and manifest["scale"] == 1000.0
    assert manifest["params"] == {"near": ca.near, "tol": 0.0, "source": "auto"}
    assert manifest["labels"]["source"] == "simulator"  # a simulator log: its flag is the only label
    assert [a["name"] for a in manifest["actions"]["actions"]] == ["F", "B", "L", "R"]
    m, d = arrays["contact_value"].shape
    assert d == 4 and m == sum(len(c) for c in ca.contacts) and arrays["contact_near"].dtype == bool
    assert modelkinds.validate(manifest, arrays, "s.cmodel") == "contact"


def test_learn_cli_writes_it_and_the_same_log_gives_the_same_bytes(cli, logs, tmp_path):
    a, b = tmp_path / "a.cmodel", tmp_path / "b.cmodel"
    code, out, err = cli("learn", str(logs / "train.mcap"), "--assessor", "contact", "-o", str(a))
    assert code == 0, err
    assert "contact assessor from 400 labelled steps" in out and "online over the log" in out
    code, out, err = cli("learn", str(logs / "train.mcap"), "--assessor", "contact", "-o", str(b), "--json", "-q")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["kind"] == "contact" and summary["online"]["labelled_steps"] == 400
    assert a.read_bytes() == b.read_bytes()
    code, _, err = cli("learn", str(logs / "train.mcap"), "--assessor", "contact", "--near", "50", "--tol", "2",
                       "-o", str(tmp_path / "c.cmodel"), "-q")
    assert code == 0, err
    assert modelfile.load(tmp_path / "c.cmodel")[0]["params"] == {"near": 50.0, "tol": 2.0, "source": "auto"}


@pytest.mark.parametrize("args", [["--predictor", "relevance"], ["--eps-rev", "3"], ["--exact"], ["--distance", "scaled"]])
def test_learn_contact_refuses_the_reversibility_options(cli, logs, tmp_path, args):
    code, _, err = cli("learn", str(logs / "train.mcap"), "--assessor", "contact", *args, "-o", str(tmp_path / "x.cmodel"))
    assert code == 2 and args[0] in err and "--assessor contact" in err
    assert not (tmp_path / "x.cmodel").exists()


def test_near_and_tol_belong_to_the_contact_assessor(cli, logs, tmp_path):
    code, _, err = cli("learn", str(logs / "train.mcap"), "--near", "3", "-o", str(tmp_path / "x.rmodel"))
    assert code == 2 and "--near" in err
    code, _, err = cli("learn", str(logs / "train.mcap"), "--assessor", "contact", "--tol", "-1", "-o", str(tmp_path / "x.cmodel"))
    assert code == 2 and "--tol" in err


def test_assessor_choices_are_the_library_kinds():
    from typing import get_args

    from revtool.cli import learn

    assert sorted(get_args(learn.AssessorKind)) == sorted(modelkinds.ASSESSORS)
    assert set(learn.REVERSIBILITY_ONLY) == {"--eps-orig", "--eps-rev", "--distance", "--predictor", "--exact"}


@pytest.mark.parametrize("flags", [["--model"], ["--qtable"]])
def test_commands_that_cannot_use_it_say_so_in_one_error_line(cli, logs, learned, flags):
    _, path = learned
    code, out, err = cli("evaluate", str(logs / "test.mcap"), *flags, str(path), "-q")
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and lines[0].startswith("error: ") and "'contact'" in lines[0], err
    assert "Traceback" not in err and not out


def test_shield_model_refuses_it(cli, learned, tmp_path):
    _, path = learned
    code, _, err = cli("shield", "-s", "scitos-box-v1", "--model", str(path), "-c", "preloaded", "--seeds", "1",
                       "--steps", "100", "-o", str(tmp_path / "sh"), "-q")
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and "holds a 'contact' model, expected a 'reversibility' model" in lines[0], err


def test_loaders_of_other_kinds_refuse_it(learned):
    from revtool.evaluation.qlearning import QTable
    from revtool.reversibility import ReversibilityModel

    _, path = learned
    with pytest.raises(ModelFileError, match="holds a 'contact' model, expected a 'reversibility' model"):
        ReversibilityModel.load(path)
    with pytest.raises(ModelFileError, match="expected a 'qtable'"):
        QTable.load(path)
    with pytest.raises(ModelFileError, match="holds a 'reversibility' model, expected a 'contact' model"):
        runtime.read_contact(_reversibility_file(path.parent))


def _reversibility_file(d: Path) -> Path:
    from revtool.reversibility import ReversibilityModel
    from revtool.reversibility.synthetic import khepera_like

    out = d / "k.rmodel"
    if not out.exists():
        ReversibilityModel.fit(khepera_like(300, seed=1)).save(out)
    return out


def test_old_kinds_still_load_through_the_runtime(learned):
    _, path = learned
    rt = runtime.load(_reversibility_file(path.parent))
    assert type(rt) is runtime.RuntimeModel and rt.eps_rev > 0


def _forge(src: Path, dst: Path, *, manifest=None, arrays=None) -> Path:
    """A file of src's content edited, with valid checksums (only the kind's checks can refuse it)."""
    m, a = modelfile.load(src)
    m = {k: v for k, v in {**m, **(manifest or {})}.items()
         if k not in ("format", "format_version", "kind", "revtool_version", "arrays", "arrays_sha256")}
    return modelfile.save(dst, "contact", m, {**a, **(arrays or {})})


def _edits(a):
    v, near = a["contact_value"], a["contact_near"]
    nan = v.copy()
    nan[0, 0] = np.nan
    none = near.copy()
    none[0] = False
    far = v.copy()
    far[0, np.flatnonzero(near[0])[0]] += 1e6
    return [
        ({}, {"contact_value": nan}, "non-finite"),
        ({}, {"contact_near": none}, "no near channel"),
        ({}, {"contact_value": far}, "farther than params.near"),
        ({}, {"contact_action": np.full(len(v), 7, np.int64)}, "outside 0..3"),
        ({}, {"felt": np.zeros(4, np.int64)}, "remembered"),
        ({}, {"contact_near": near[:, :2]}, "shape"),
        ({"params": {"near": -1.0, "tol": 0.0, "source": "auto"}}, {}, "params.near"),
        ({"params": {"near": 1.0, "tol": 0.0, "source": "lidar"}}, {}, "params.source"),
        ({"reverse_ids": [1, 0, 2, 3]}, {}, "reverse_ids"),
        ({"model_version": 2}, {}, "is newer than this"),
        ({"scale": 0.0}, {}, "scale"),
    ]


def test_a_forged_file_is_refused_by_every_loader(learned, tmp_path):
    from revtool.app.export import export_model

    _, path = learned
    _, arrays = modelfile.load(path)
    for i, (man, arr, word) in enumerate(_edits(arrays)):
        bad = _forge(path, tmp_path / f"bad{i}.cmodel", manifest=man, arrays=arr)
        for load in (runtime.load, ContactAssessor.load):
            with pytest.raises(ModelFileError, match=word):
                load(bad)
        with pytest.raises(ModelFileError, match=word):
            export_model(bad, "json", tmp_path / f"bad{i}.json")


def test_robot_logs_learn_from_the_bumper_else_the_stalls(cli, tmp_path):
    bumper, stall = tmp_path / "bumper.mcap", tmp_path / "stall.mcap"
    for out, extra in ((bumper, []), (stall, ["--no-bumper"])):
        code, _, err = cli("collect", "--scenario", "scitos-box-v1", "--pattern", "random", "--steps", "160", "--seed", "3",
                           "--style", "robot", *extra, "-o", str(out), "-q")
        assert code == 0, err
    for log, source in ((bumper, "bumper"), (stall, "stall")):
        out = tmp_path / f"{source}.cmodel"
        code, _, err = cli("learn", str(log), "--assessor", "contact", "--scale", "1000", "-o", str(out), "-q")
        assert code == 0, err
        manifest = modelfile.load(out)[0]
        assert manifest["labels"]["source"] == source
        # the file holds what the log's own labels teach (never a simulator flag: a robot log has none)
        table = read_with_actions([log], TopicMap(scale=1000))
        assert table.meta["collision_source"] == source
        want = ContactAssessor.for_table(table).fit(table)
        assert [c.tolist() for c in ContactAssessor.load(out).contacts] == [c.tolist() for c in want.contacts]


def test_a_log_without_contact_labels_is_refused(cli, tmp_path):
    log = tmp_path / "r.mcap"
    code, _, err = cli("collect", "--scenario", "scitos-box-v1", "--pattern", "random", "--steps", "40", "--seed", "3",
                       "--style", "robot", "-o", str(log), "-q")
    assert code == 0, err
    tm = tmp_path / "none.toml"
    tm.write_text('collision_labels = "none"\nscale = 1000\n')
    code, _, err = cli("learn", str(log), "--assessor", "contact", "--topic-map", str(tm), "-o", str(tmp_path / "x.cmodel"))
    assert code == 1 and "no step has a contact label" in err and not (tmp_path / "x.cmodel").exists()


# -- the C++ runtime (runtime/cpp): the contact kind, against the numpy runtime -----------------

CPP = Path(__file__).resolve().parents[1] / "runtime" / "cpp"


@pytest.fixture(scope="module")
def revtool_assess(tmp_path_factory) -> Path:
    """runtime/cpp/tools/revtool_assess.cpp compiled as CMake does (C++17, -ffp-contract=off)."""
    import shutil
    import subprocess

    cxx = next((shutil.which(c) for c in ("c++", "g++", "clang++") if shutil.which(c)), None)
    if cxx is None:
        pytest.skip("the C++ runtime needs a C++ compiler (apt-get install g++ nlohmann-json3-dev)")
    out = tmp_path_factory.mktemp("cpp") / "revtool_assess"
    done = subprocess.run([cxx, "-std=c++17", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra", "-Werror",
                           f"-I{CPP / 'include'}", "-o", str(out), str(CPP / "tools" / "revtool_assess.cpp")],
                          capture_output=True, text=True)
    if done.returncode != 0 and "nlohmann/json.hpp" in done.stderr:
        pytest.skip("nlohmann/json not installed (apt-get install nlohmann-json3-dev)")
    assert done.returncode == 0, done.stderr
    return out


def _cpp(tool: Path, model: Path, states: np.ndarray, actions: list[str], tmp: Path):
    import subprocess

    csv = tmp / "states.csv"
    csv.write_text("".join([",".join(f"c{i}" for i in range(states.shape[1])) + ",action\n"]
                           + [",".join(repr(float(x)) for x in s) + f",{a}\n" for s, a in zip(states, actions, strict=True)]))
    return subprocess.run([str(tool), str(model), str(csv)], capture_output=True, text=True)


@pytest.mark.slow
def test_cpp_runtime_answers_as_the_numpy_runtime(revtool_assess, logs, learned, tmp_path):
    from revtool.app.export import export_model

    ca, path = learned
    rng = np.random.default_rng(5)
    test = read_steps(logs / "test.mcap")
    remembered = np.vstack([np.where(np.isinf(c), 5000.0, c) for c in ca.contacts])  # exact copies: ties s_i == c_i
    base = np.vstack([test.state_before, remembered])
    states = np.vstack([base * f for f in (1.0, 0.5, 0.9, 1.1)] + [rng.uniform(0, 5000, (2000, 4))])
    actions = [ca.action_names[i] for i in rng.integers(0, 4, len(states))]
    # one action never executed: no prediction (NaN) on both sides
    hand = ContactAssessor(("F", "B", "S"), {"F": "B", "B": "F"}, n_channels=4, near=ca.near, tol=1.5, scale=1000.0,
                           vectors=[(0.15, 0.0), (-0.15, 0.0), (0.0, 0.0)])
    for s in test.state_before[test.collision][:30]:
        hand.add(s, "F", True)
    hand.add(test.state_before[0], "B", False)
    hand_path = hand.save(tmp_path / "hand.cmodel")
    for model, acts in ((path, actions), (hand_path, [("F", "B", "S")[i % 3] for i in range(len(states))])):
        exported = export_model(model, "json", tmp_path / f"{model.stem}.json")["output"]
        want = runtime.load(model).assess_many(states, acts)
        done = _cpp(revtool_assess, Path(exported), states, acts, tmp_path)
        assert done.returncode == 0, done.stderr
        lines = done.stdout.splitlines()
        assert lines[0] == "row,irreversibility,decision,undo,contacts" and len(lines) == len(states) + 1
        rows = [line.split(",") for line in lines[1:]]
        words = {1: "irreversible", 0: "reversible", -1: "no-prediction"}
        assert [r[2] for r in rows] == [words[int(p)] for p in want.prediction]
        got = np.array([float(r[1]) for r in rows])
        assert got.tobytes() == want.irreversibility.tobytes()  # 1.0 / 0.0 / NaN, bit for bit
        assert [r[3] for r in rows] == [u[0] if u else "" for u in want.undo]
        assert [int(r[4]) for r in rows] == np.asarray(want.details["contacts"]).tolist()
        assert (want.prediction == 1).any() and (want.prediction == 0).any()
    assert (runtime.load(hand_path).assess_many(states[:3], ["S"] * 3).prediction == -1).all()


@pytest.mark.slow
def test_cpp_runtime_refuses_what_the_numpy_runtime_refuses(revtool_assess, learned, tmp_path):
    from revtool.app.export import export_model

    _, path = learned
    _, arrays = modelfile.load(path)
    states = np.array([[100.0, 200.0, 300.0, 400.0]])
    for i, (man, arr, word) in enumerate(_edits(arrays)):
        bad = _forge(path, tmp_path / f"bad{i}.cmodel", manifest=man, arrays=arr)
        with pytest.raises(ModelFileError, match=word):
            runtime.load(bad)
        # the edit signed into a JSON export by hand (export refuses the file): the C++ checks must catch it
        good = json.loads(Path(export_model(path, "json", tmp_path / f"good{i}.json", force=True)["output"]).read_text())
        forged_manifest, forged_arrays = modelfile.load(bad)
        from revtool.app.export import _encode

        good["manifest"] = forged_manifest
        good["arrays"] = {n: _encode(a) for n, a in forged_arrays.items()}
        good["sha256"] = runtime.content_sha256(forged_manifest, forged_arrays)
        (tmp_path / f"bad{i}.json").write_text(json.dumps(good))
        done = _cpp(revtool_assess, tmp_path / f"bad{i}.json", states, ["F"], tmp_path)
        assert done.returncode == 1 and word in done.stderr and done.stderr.startswith("error: "), (word, done.stderr)
    # the tool runs either kind (the reversibility model's CSV keeps its n_selected column)
    rev = export_model(_reversibility_file(tmp_path), "json", tmp_path / "k.json")["output"]
    done = _cpp(revtool_assess, Path(rev), np.zeros((1, 8)), ["F"], tmp_path)
    assert done.returncode == 0 and done.stdout.startswith("row,irreversibility,decision,undo,n_selected")


def test_the_slim_runtime_package_runs_it(learned, monkeypatch):
    _, path = learned
    monkeypatch.syspath_prepend(str(CPP.parent / "python"))
    import revtool_runtime

    rt = revtool_runtime.load(path)
    assert isinstance(rt, revtool_runtime.RuntimeContactModel) and rt.assess([100.0, 100.0, 100.0, 100.0], "F").prediction == 1
