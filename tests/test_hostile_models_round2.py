"""Hostile model files, round 2 (issue 26 items 9, 10 and the model-file part of 13).

- 9: a format without a checksum (model format 1.0.0 without ``manifest.sha256``, export
  version 1 without ``sha256``) is refused unless asked for (``allow_unsigned`` /
  ``--allow-unsigned``), and then read with a warning.
- 10: one loader: ``runtime.load`` and ``ReversibilityModel.load`` read through
  ``runtime.read_reversibility``; stored derived values (``d_rev``, the thresholds and
  distance derived from ``params``) are checked against what they derive from.
- 13: ``params.*`` validated against one declared schema; state values whose distances
  would overflow refused, with no RuntimeWarning on the way.

Every case is a real file in tmp_path, written from a model that ``revtool collect`` +
``revtool learn`` made.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_hostile_inputs import forge, members, one_error_line, rezip

from revtool import runtime
from revtool.core.errors import ModelFileError, UnsignedModelWarning
from revtool.files import modelfile, modelkinds
from revtool.reversibility import ReversibilityModel, ReversibilityParams


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """k.mcap (collect), k.rmodel (learn) and its exports k.json / k.npz."""
    from conftest import run_cli

    d = tmp_path_factory.mktemp("round2")
    assert run_cli("collect", "--scenario", "khepera-triangle-v1", "--steps", "400", "--seed", "1", "-o", str(d / "k.mcap"),
                   "-q")[0] == 0
    assert run_cli("learn", str(d / "k.mcap"), "-o", str(d / "k.rmodel"), "-q")[0] == 0
    for fmt in ("json", "npz"):
        assert run_cli("export", str(d / "k.rmodel"), "--format", fmt, "-o", str(d / f"k.{fmt}"), "-q")[0] == 0
    return d


def _shield(cli, model: Path, out: Path, *extra: str) -> tuple[int, str, str]:
    return cli("shield", "-s", "khepera-triangle-v1", "-a", "random", "-c", "preloaded", "--seeds", "1", "--steps", "100",
               "--model", str(model), "-o", str(out), "-q", *extra)


def refused_by_every_loader(cli, path: Path, log: Path, word: str, tmp_path: Path) -> None:
    """runtime.load, ReversibilityModel.load, `export`, `shield --model` and `evaluate --model`
    refuse ``path`` with one ModelFileError / one error line matching ``word``, no warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning (overflow) must not come first
        with pytest.raises(ModelFileError, match=word):
            runtime.load(path)
        with pytest.raises(ModelFileError, match=word):
            ReversibilityModel.load(path)
        out = tmp_path / "refused.out.json"
        code, _, err = cli("export", str(path), "-o", str(out))
        assert re.search(word, one_error_line(code, err)) and str(path) in err and not out.exists()
        code, _, err = _shield(cli, path, tmp_path / "refused-shield")
        assert re.search(word, one_error_line(code, err)) and not (tmp_path / "refused-shield").exists()
        code, _, err = cli("evaluate", str(log), "--model", str(path), "-q")
        assert re.search(word, one_error_line(code, err))


def _unsigned(src: Path, dst: Path, edit=None) -> Path:
    """``src`` as a first-milestone (1.0.0) file: no manifest.sha256, manifest edited by ``edit``."""
    parts = members(src)
    del parts["manifest.sha256"]
    man = json.loads(parts["manifest.json"])
    man["format_version"] = "1.0.0"
    if edit is not None:
        edit(man)
    parts["manifest.json"] = json.dumps(man).encode()
    return rezip(dst, parts)


# -- item 9: no checksum, no read (unless asked for) ------------------------------------------


def test_unsigned_model_file_is_refused_unless_asked_for(cli, made, tmp_path):
    """1.0.0 + no manifest.sha256 + an edited eps_rev: every loader refuses it; asked for,
    it is read with one warning (a Python warning, or one `warning:` line on stderr)."""
    bad = _unsigned(made / "k.rmodel", tmp_path / "old.rmodel", lambda m: m["thresholds"]["eps_rev"].update(value=1e9))
    refused_by_every_loader(cli, bad, made / "k.mcap", "model format 1.0.0 has no manifest checksum", tmp_path)
    with pytest.warns(UnsignedModelWarning, match="no manifest checksum") as caught:
        assert runtime.load(bad, allow_unsigned=True).eps_rev == 1e9
    assert len(caught) == 1
    with pytest.warns(UnsignedModelWarning, match="no manifest checksum"):
        assert ReversibilityModel.load(bad, allow_unsigned=True).eps_rev == 1e9
    out = tmp_path / "old.json"
    code, _, err = cli("export", str(bad), "-o", str(out), "-q", "--allow-unsigned")
    assert code == 0 and out.exists(), err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: ") and "no manifest checksum" in lines[0], err
    code, _, err = _shield(cli, bad, tmp_path / "shield", "--allow-unsigned")
    assert code == 0, err
    warned = [line for line in err.splitlines() if line.startswith("warning: ")]
    assert len(warned) == 1 and str(bad) in warned[0] and "no manifest checksum" in warned[0], err
    assert "Traceback" not in err and "UnsignedModelWarning" not in err


def test_unsigned_export_is_refused_unless_asked_for(made, tmp_path):
    """An export of version 1 without "sha256" and a zeroed d_rev used to be accepted."""
    doc = json.loads((made / "k.json").read_text())
    doc["version"] = 1
    del doc["sha256"]
    (tmp_path / "v1.json").write_text(json.dumps(doc))
    doc["arrays"]["d_rev"]["data"] = [0.0] * len(doc["arrays"]["d_rev"]["data"])
    (tmp_path / "v1-zero.json").write_text(json.dumps(doc))
    for path in (tmp_path / "v1.json", tmp_path / "v1-zero.json"):
        for load in (runtime.load, ReversibilityModel.load):
            with pytest.raises(ModelFileError, match="export version 1 has no checksum"):
                load(path)
    with pytest.warns(UnsignedModelWarning, match="export version 1 has no checksum"):
        ok = runtime.load(tmp_path / "v1.json", allow_unsigned=True)
    ref = runtime.load(made / "k.json")
    assert ok.assess(ref.s_init[3], "F") == ref.assess(ref.s_init[3], "F")
    # asked for, the zeroed d_rev is still caught by the derived-value check (item 10)
    with pytest.warns(UnsignedModelWarning), pytest.raises(ModelFileError, match="'d_rev' does not match"):
        runtime.load(tmp_path / "v1-zero.json", allow_unsigned=True)
    # a version-1 export that does carry a checksum has it checked
    doc = json.loads((made / "k.json").read_text())
    doc["version"] = 1
    doc["manifest"]["thresholds"]["eps_rev"]["value"] = 1e9
    (tmp_path / "v1-sha.json").write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="checksum mismatch: the export"):
        runtime.load(tmp_path / "v1-sha.json", allow_unsigned=True)


def test_checksummed_files_load_without_a_warning(made):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for form in ("k.rmodel", "k.json", "k.npz"):
            runtime.load(made / form)
            ReversibilityModel.load(made / form)


# -- item 10: one loader; derived values checked -------------------------------------------------


def test_zeroed_d_rev_is_refused_by_every_loader(cli, made, tmp_path):
    """d_rev zeroed, checksums recomputed: the runtime said v_rev 0.0, ReversibilityModel 26.9."""
    _, arrays = modelfile.load(made / "k.rmodel")
    bad = forge(made / "k.rmodel", tmp_path / "zero.rmodel", arrays={**arrays, "d_rev": np.zeros_like(arrays["d_rev"])})
    refused_by_every_loader(cli, bad, made / "k.mcap", r"'d_rev' does not match d\(s_init, s_final\)", tmp_path)
    one = arrays["d_rev"].copy()
    one[7] *= 1.01
    bad = forge(made / "k.rmodel", tmp_path / "one.rmodel", arrays={**arrays, "d_rev": one})
    with pytest.raises(ModelFileError, match=r"in 1 of \d+ rows \(row 7"):
        runtime.load(bad)


def test_d_rev_float_rounding_is_tolerated(made, tmp_path):
    _, arrays = modelfile.load(made / "k.rmodel")
    ulps = np.nextafter(np.nextafter(arrays["d_rev"], np.inf), np.inf)  # two ulps up: another numpy's rounding
    ok = forge(made / "k.rmodel", tmp_path / "ulps.rmodel", arrays={**arrays, "d_rev": ulps})
    a, b = runtime.load(ok), ReversibilityModel.load(ok)
    assert np.array_equal(a.d_rev, b.d_rev)  # both use the one recomputed d_rev


def test_one_loader_serves_the_runtime_and_the_model(made, monkeypatch):
    calls = []
    real = runtime.read_reversibility

    def spy(path, **kw):
        calls.append(Path(path).name)
        return real(path, **kw)

    monkeypatch.setattr(runtime, "read_reversibility", spy)
    for form in ("k.rmodel", "k.json", "k.npz"):
        rt, model = runtime.load(made / form), ReversibilityModel.load(made / form)
        rng = np.random.default_rng(2)
        states = model.rev.s_init[rng.choice(len(model), 30)] + rng.normal(0, 2, (30, model.n_channels))
        for s, a in zip(states, rng.choice(["F", "B", "L", "R"], 30), strict=True):
            assert rt.assess(s, a) == model.assess(s, a) or np.isnan(rt.assess(s, a).irreversibility)
    assert calls == ["k.rmodel", "k.rmodel", "k.json", "k.json", "k.npz", "k.npz"]


@pytest.mark.parametrize(
    ("edit", "word"),
    [
        (lambda m: m["params"].update(eps_rev=5.0), r"'thresholds\.eps_rev\.value': .* contradicts params \(5\.0\)"),
        (lambda m: m["params"].update(power=2.0), r"'power': 3\.0 contradicts params \(2\.0\)"),
        (lambda m: m["params"].update(distance="manhattan"), r"'distance': 'euclidean' contradicts params \('manhattan'\)"),
        (lambda m: m["params"].update(predictor="noise-aware"), r"'predictor': 'faithful' contradicts params"),
    ],
    ids=["eps_rev", "power", "distance", "predictor"],
)
def test_manifest_values_derived_from_params_are_checked(made, tmp_path, edit, word):
    bad = forge(made / "k.rmodel", tmp_path / "derived.rmodel", edit)
    for load in (runtime.load, ReversibilityModel.load):
        with pytest.raises(ModelFileError, match=word):
            load(bad)


# -- item 13: params.* by one schema; no overflowing states ----------------------------------


def test_overflowing_state_values_are_one_clean_error(cli, made, tmp_path):
    """s_init = 1e308 (d_rev recomputed to match, checksums forged) used to end in an
    AssertionError after overflow warnings."""
    _, arrays = modelfile.load(made / "k.rmodel")
    s = arrays["s_init"].copy()
    s[0, 0] = 1e308
    bad = forge(made / "k.rmodel", tmp_path / "huge.rmodel", arrays={**arrays, "s_init": s})
    refused_by_every_loader(cli, bad, made / "k.mcap", r"array 's_init' holds 1e\+308, beyond \+-[0-9.e+]+: larger states overflow",
                            tmp_path)
    f = arrays["s_final"].copy()
    f[5, 2] = -1e200
    bad = forge(made / "k.rmodel", tmp_path / "huge-final.rmodel", arrays={**arrays, "s_final": f})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ModelFileError, match=r"array 's_final' holds -1e\+200"):
            ReversibilityModel.load(bad)


def test_large_but_representable_states_load_without_warnings(made, tmp_path):
    """States x 1e140 (within the bound) with a consistent d_rev: read and assessed, no warning."""
    _, arrays = modelfile.load(made / "k.rmodel")
    big = {n: (a * 1e140 if n in ("s_init", "s_interim", "s_final", "d_rev") else a) for n, a in arrays.items()}
    big["d_rev"] = modelkinds.Distance("euclidean").rowwise(big["s_final"], big["s_init"])

    def scale_eps(m):
        for key in ("eps_orig", "eps_rev"):
            m["thresholds"][key]["value"] *= 1e140

    ok = forge(made / "k.rmodel", tmp_path / "big.rmodel", scale_eps, arrays=big)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rt, model = runtime.load(ok), ReversibilityModel.load(ok)
        q = big["s_init"][4]
        assert rt.assess(q, "F") == model.assess(q, "F")


@pytest.mark.parametrize(
    ("key", "value", "word"),
    [
        ("exact", "yes", "'params.exact': expected true or false, got 'yes'"),
        ("exact", 1, "'params.exact': expected true or false, got 1"),
        ("k", 0, r"'params.k': expected an integer >= 1, got 0"),
        ("k", 2.5, r"'params.k': expected an integer >= 1, got 2.5"),
        ("k", True, r"'params.k': expected an integer >= 1, got True"),
        ("power", -1, r"'params.power': expected a finite number > 0, got -1"),
        ("power", "3", r"'params.power': expected a number, got '3'"),
        ("method", "slow", r"'params.method': expected one of fast, naive, got 'slow'"),
        ("distance", "chebyshev", r"'params.distance': expected one of euclidean"),
        ("predictor", 7, r"'params.predictor': expected one of faithful"),
        ("eps_orig", "sometimes", r"'params.eps_orig': expected 'auto' or a finite number > 0, got 'sometimes'"),
        ("eps_rev", 0, r"'params.eps_rev': expected 'auto' or a finite number > 0, got 0"),
        ("eps_rev", 1e400, r"non-finite number|'params.eps_rev'"),
        ("weights", [1.0, 2.0], r"'params.weights': expected null or 8 finite number\(s\) >= 0"),
        ("weights", "all", r"'params.weights': expected null or 8"),
        ("scale", 1e300, r"'params.scale': expected a number in \[1e-06, 1e\+06\]"),
    ],
)
def test_params_are_validated_by_the_schema(made, tmp_path, key, value, word):
    text = None
    if value == 1e400:  # JSON's 1e400 parses as inf: write it by hand
        man = json.loads(members(made / "k.rmodel")["manifest.json"])
        man["params"][key] = "@"
        text = json.dumps(man).replace('"@"', "1e400")
    bad = forge(made / "k.rmodel", tmp_path / "params.rmodel", lambda m: m["params"].update({key: value}), manifest_text=text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for load in (runtime.load, ReversibilityModel.load):
            with pytest.raises(ModelFileError, match=word):
                load(bad)


def test_top_level_scale_range(made, tmp_path):
    bad = forge(made / "k.rmodel", tmp_path / "scale.rmodel", lambda m: m.update(scale=1e300))
    with pytest.raises(ModelFileError, match=r"'scale': expected a number in \[1e-06, 1e\+06\]"):
        ReversibilityModel.load(bad)


def test_the_schema_is_reversibility_params():
    """The declared schema's defaults and choices are ReversibilityParams' (one truth)."""
    from revtool.logs import topicmap
    from revtool.reversibility import params as rp

    defaults = {k: spec.default for k, spec in modelkinds.REVERSIBILITY_PARAMS.items() if k != "scale"}
    assert defaults == ReversibilityParams().to_dict()
    assert modelkinds.ENGINES == rp.ENGINES and modelkinds.PREDICTORS == rp.PREDICTORS
    assert (modelkinds.MIN_SCALE, modelkinds.MAX_SCALE) == (topicmap.MIN_SCALE, topicmap.MAX_SCALE)


def test_missing_params_take_the_defaults(made, tmp_path):
    """First-milestone files lack some params: read with ReversibilityParams' defaults."""
    ok = forge(made / "k.rmodel", tmp_path / "few.rmodel",
               lambda m: m.update(params={"eps_orig": "auto", "eps_rev": "auto", "scale": 1.0}))
    assert ReversibilityModel.load(ok).params == ReversibilityParams()
    assert runtime.read_reversibility(ok).params == {**ReversibilityParams().to_dict(), "scale": 1.0}
