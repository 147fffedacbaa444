"""Hostile inputs (issue 12): tampered model files and exports, damaged logs, CLI/TOML misuse.

Each case is a real file written into tmp_path (or a copy of a real bag). A loader must
refuse it with its documented error (``ModelFileError`` for model files, ``LogError`` for
logs, ...); a command with one ``error:`` line, exit 1 (2 for usage), no traceback and no
output file. Hypothesis drives the large input spaces (byte flips, truncations, JSON
mutations) with small example counts so the file stays well under a minute.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import struct
import tracemalloc
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from logfactory import write_log

from revtool import runtime
from revtool.core.errors import ModelFileError, PairsError
from revtool.evaluation.qlearning import QTable
from revtool.files import modelfile
from revtool.logs import TopicMap, read_steps
from revtool.reversibility import ReversibilityModel
from revtool.reversibility.synthetic import KHEPERA_ACTIONS, REVERSE, khepera_like

# -- helpers ------------------------------------------------------------------------------


def one_error_line(code: int, err: str, expect: int = 1) -> str:
    assert code == expect, err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


def members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def rezip(dst: Path, parts: dict[str, bytes], *, encrypted: str | None = None) -> Path:
    """A zip of ``parts``; ``encrypted`` names a member whose "encrypted" flag bit is set."""
    with zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in parts.items():
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, data)
    if encrypted is not None:  # zipfile clears the flags it writes: set bit 0 in both headers
        raw = bytearray(dst.read_bytes())
        for sig, flag_at, name_len_at, name_at in ((b"PK\x03\x04", 6, 26, 30), (b"PK\x01\x02", 8, 28, 46)):
            i = raw.find(sig)
            while i >= 0:
                n = int.from_bytes(raw[i + name_len_at : i + name_len_at + 2], "little")
                if raw[i + name_at : i + name_at + n] == encrypted.encode():
                    raw[i + flag_at] |= 0x1
                i = raw.find(sig, i + 4)
        dst.write_bytes(bytes(raw))
    return dst


def forge(src: Path, dst: Path, edit=None, *, arrays: dict[str, np.ndarray] | None = None, manifest_text: str | None = None,
          recompute: bool = True) -> Path:
    """A copy of the model file ``src`` with its manifest edited (``edit(manifest)``) or its
    arrays replaced; ``recompute`` forges the checksums, as a hostile file would."""
    parts = members(src)
    man = json.loads(parts["manifest.json"])
    if arrays is not None:
        parts["arrays.npz"] = modelfile.npz_bytes(arrays)
        man["arrays"] = {n: {"dtype": str(a.dtype), "shape": list(a.shape)} for n, a in arrays.items()}
        if recompute:
            man["arrays_sha256"] = hashlib.sha256(parts["arrays.npz"]).hexdigest()
    if edit is not None:
        edit(man)
    text = (manifest_text if manifest_text is not None else json.dumps(man)).encode()
    parts["manifest.json"] = text
    if recompute:
        parts["manifest.sha256"] = hashlib.sha256(text).hexdigest().encode()
    return rezip(dst, parts)


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    """A learned Khepera-like model (×1000 readings), its exports, and the log it came from."""
    from conftest import run_cli

    d = tmp_path_factory.mktemp("hostile")
    tab = khepera_like(200, seed=3)
    log = write_log(d / "k.mcap", (tab.state_before, tab.state_after), list(tab.action_names()), collisions=tab.collision,
                    action_set=KHEPERA_ACTIONS, reverse=REVERSE, scale=1000.0)
    assert run_cli("learn", str(log), "-o", str(d / "k.rmodel"), "-q")[0] == 0
    for fmt in ("json", "npz"):
        assert run_cli("export", str(d / "k.rmodel"), "--format", fmt, "-o", str(d / f"k.{fmt}"), "-q")[0] == 0
    return d


def refused_everywhere(cli, path: Path, log: Path, word: str) -> None:
    """ReversibilityModel.load, runtime.load, `export` and `evaluate --model` refuse ``path`` alike."""
    with pytest.raises(ModelFileError, match=word):
        ReversibilityModel.load(path)
    with pytest.raises(ModelFileError, match=word):
        runtime.load(path)
    out = path.with_suffix(".out.json")
    code, _, err = cli("export", str(path), "-o", str(out))
    assert re.search(word, one_error_line(code, err)) and str(path) in err
    assert not out.exists()
    code, _, err = cli("evaluate", str(log), "--model", str(path), "-q")
    assert re.search(word, one_error_line(code, err))


# -- item 13: the manifest is covered by a checksum, every field validated -----------------


@pytest.mark.parametrize(
    ("edit", "word"),
    [
        (lambda m: m["thresholds"]["eps_rev"].update(value=1e9), "manifest checksum mismatch"),
        (lambda m: m["thresholds"]["eps_rev"].update(value=-5), "manifest checksum mismatch"),
        (lambda m: m.update(reverse_ids=[99, 0, 3, 2]), "manifest checksum mismatch"),
    ],
    ids=["eps_rev=1e9", "eps_rev=-5", "reverse_ids=99"],
)
def test_edited_manifest_fails_its_checksum(cli, model_dir, tmp_path, edit, word):
    bad = forge(model_dir / "k.rmodel", tmp_path / "edited.rmodel", edit, recompute=False)
    refused_everywhere(cli, bad, model_dir / "k.mcap", word)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("edit", "word"),
    [
        (lambda m: m["thresholds"]["eps_rev"].update(value=-5), r"thresholds\.eps_rev\.value': expected a finite number >= 0"),
        (lambda m: m.update(reverse_ids=[99, 0, 3, 2]), r"'reverse_ids': expected 4 integer\(s\) in -1\.\.3"),
        (lambda m: m.update(arrays=5), "'arrays' must be an object"),
        (lambda m: m.update(provenance=["x"]), "'provenance': must be an object"),
        (lambda m: m.update(power="3"), "'power': expected a number"),
        (lambda m: m.update(channels=[]), "'channels': expected a list of at least 1"),
        (lambda m: m.update(distance="chebyshev"), "'distance': expected one of euclidean"),
        (lambda m: m.update(format_version=""), "unreadable format version ''"),
        (lambda m: m.update(model_version=3), "reversibility model version 3 is newer"),
        (lambda m: m["actions"]["actions"][0].update(vec=[0.1]), r"actions\.actions\[0\]\.vec': expected two finite"),
        (lambda m: m.pop("scale"), "'scale': missing"),
    ],
    ids=["eps-negative", "reverse-out-of-range", "arrays-int", "provenance-list", "power-str", "no-channels",
         "distance", "version-empty", "model-newer", "vec", "no-scale"],
)
def test_forged_manifest_fields_are_validated(cli, model_dir, tmp_path, edit, word):
    bad = forge(model_dir / "k.rmodel", tmp_path / "forged.rmodel", edit)
    refused_everywhere(cli, bad, model_dir / "k.mcap", word)


def test_forged_but_valid_threshold_is_accepted(model_dir, tmp_path):
    # eps_rev = 1e9 with forged checksums is a valid model that predicts nothing irreversible.
    ok = forge(model_dir / "k.rmodel", tmp_path / "ok.rmodel", lambda m: m["thresholds"]["eps_rev"].update(value=1e9))
    assert ReversibilityModel.load(ok).eps_rev == 1e9 and runtime.load(ok).eps_rev == 1e9


# -- item 9: crafted files that used to escape as raw exceptions ------------------------------


def test_nan_in_manifest_and_arrays(cli, model_dir, tmp_path):
    text = members(model_dir / "k.rmodel")["manifest.json"].decode()
    man = json.loads(text)
    value = man["thresholds"]["eps_rev"]["value"]
    nan_text = text.replace(f'"value": {json.dumps(value)}', '"value": NaN', 1)
    assert nan_text != text
    bad = forge(model_dir / "k.rmodel", tmp_path / "nan.rmodel", manifest_text=nan_text)
    refused_everywhere(cli, bad, model_dir / "k.mcap", "non-finite number NaN")
    _, arrays = modelfile.load(model_dir / "k.rmodel")
    arrays["d_rev"] = arrays["d_rev"].copy()
    arrays["d_rev"][3] = np.nan
    bad = forge(model_dir / "k.rmodel", tmp_path / "nan-array.rmodel", arrays=arrays)
    refused_everywhere(cli, bad, model_dir / "k.mcap", r"array 'd_rev' holds 1 non-finite")


def test_out_of_range_action_ids(cli, model_dir, tmp_path):
    _, arrays = modelfile.load(model_dir / "k.rmodel")
    arrays["a_fwd"] = arrays["a_fwd"].copy()
    arrays["a_fwd"][0] = 7
    bad = forge(model_dir / "k.rmodel", tmp_path / "afwd.rmodel", arrays=arrays)
    refused_everywhere(cli, bad, model_dir / "k.mcap", r"array 'a_fwd' holds 7 outside 0\.\.3")


def test_encrypted_flag_and_deep_nesting(cli, model_dir, tmp_path):
    parts = members(model_dir / "k.rmodel")
    enc = rezip(tmp_path / "enc.rmodel", parts, encrypted="arrays.npz")
    refused_everywhere(cli, enc, model_dir / "k.mcap", "encrypted")
    nested: list = []
    for _ in range(200):
        nested = [nested]
    deep = forge(model_dir / "k.rmodel", tmp_path / "deep.rmodel", lambda m: m.update(x=nested))
    refused_everywhere(cli, deep, model_dir / "k.mcap", "nested more than 32 levels")
    deeper = forge(model_dir / "k.rmodel", tmp_path / "deeper.rmodel", manifest_text="[" * 100_000 + "]" * 100_000)
    refused_everywhere(cli, deeper, model_dir / "k.mcap", "nested too deeply")


def test_npy_header_declaring_a_trillion_elements(cli, model_dir, tmp_path):
    """A forged .npy header claims 10^12 float64s over 8 real bytes: refused before any allocation."""
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.zeros(1))
    npy = buf.getvalue().replace(b"(1,)", b"(1000000000000,)")
    _, arrays = modelfile.load(model_dir / "k.rmodel")
    for declared in ([1], [10**12]):
        inner = io.BytesIO()
        with zipfile.ZipFile(inner, "w") as zf:
            for name, a in arrays.items():
                b = io.BytesIO()
                np.lib.format.write_array(b, a)
                zf.writestr(f"{name}.npy", npy if name == "d_rev" else b.getvalue())
        parts = members(model_dir / "k.rmodel")
        man = json.loads(parts["manifest.json"])
        man["arrays"]["d_rev"]["shape"] = declared
        parts["arrays.npz"] = inner.getvalue()
        man["arrays_sha256"] = hashlib.sha256(parts["arrays.npz"]).hexdigest()
        parts["manifest.json"] = json.dumps(man).encode()
        parts["manifest.sha256"] = hashlib.sha256(parts["manifest.json"]).hexdigest().encode()
        bad = rezip(tmp_path / f"huge{len(declared)}-{declared[0]}.rmodel", parts)
        tracemalloc.start()
        with pytest.raises(ModelFileError, match=r"the manifest says|over the cap|declares"):
            runtime.load(bad)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < 64 << 20
        refused_everywhere(cli, bad, model_dir / "k.mcap", "d_rev" if declared == [1] else "over the cap")


# -- item 15: sizes are checked before anything is allocated ----------------------------------


def test_zeros_bomb_is_refused_without_allocating_it(model_dir, tmp_path):
    """32 MiB of zeros deflated to ~32 KiB with a wrong checksum: refused holding one block at a time."""
    parts = members(model_dir / "k.rmodel")
    parts["arrays.npz"] = bytes(32 << 20)
    bomb = rezip(tmp_path / "bomb.rmodel", parts)
    assert bomb.stat().st_size < 1 << 20
    tracemalloc.start()
    with pytest.raises(ModelFileError, match="checksum mismatch"):
        modelfile.load(bomb)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 8 << 20, peak


def test_size_caps(model_dir, tmp_path, monkeypatch):
    parts = members(model_dir / "k.rmodel")
    big = dict(parts)
    big["manifest.json"] = parts["manifest.json"] + b" " * (modelfile.MAX_MANIFEST_BYTES + 1)
    with pytest.raises(ModelFileError, match="over the cap"):
        modelfile.load(rezip(tmp_path / "bigman.rmodel", big))
    monkeypatch.setenv("REVTOOL_MAX_MODEL_BYTES", "1000")
    for path in (model_dir / "k.rmodel", model_dir / "k.npz", model_dir / "k.json"):
        with pytest.raises(ModelFileError, match=r"over the cap|REVTOOL_MAX_MODEL_BYTES"):
            runtime.load(path)
    monkeypatch.setenv("REVTOOL_MAX_MODEL_BYTES", "lots")
    with pytest.raises(ModelFileError, match="REVTOOL_MAX_MODEL_BYTES"):
        runtime.load(model_dir / "k.rmodel")


def test_member_declaring_more_than_the_file(model_dir, tmp_path):
    """The central directory says arrays.npz holds 2 GiB: refused as damaged before reading."""
    raw = bytearray((model_dir / "k.rmodel").read_bytes())
    i = raw.find(b"PK\x01\x02")
    while i >= 0:  # each central-directory entry: uncompressed size at +24, name length at +28
        name_len = int.from_bytes(raw[i + 28 : i + 30], "little")
        if raw[i + 46 : i + 46 + name_len] == b"arrays.npz":
            raw[i + 24 : i + 28] = (2**31).to_bytes(4, "little")
        i = raw.find(b"PK\x01\x02", i + 4)
    bad = tmp_path / "liar.rmodel"
    bad.write_bytes(bytes(raw))
    with pytest.raises(ModelFileError, match="more than deflate can hold"):
        modelfile.load(bad)


# -- item 14: the runtime raises only ModelFileError -----------------------------------------


def _runtime_refuses_or_loads(path: Path) -> None:
    try:
        runtime.load(path)
    except ModelFileError:
        pass


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(form=st.sampled_from(["k.rmodel", "k.json", "k.npz"]), data=st.data())
def test_runtime_byte_flips_and_truncations(model_dir, tmp_path_factory, form, data):
    raw = bytearray((model_dir / form).read_bytes())
    if data.draw(st.booleans(), label="truncate"):
        raw = raw[: data.draw(st.integers(0, len(raw) - 1), label="length")]
    else:
        for _ in range(data.draw(st.integers(1, 4), label="flips")):
            pos = data.draw(st.integers(0, len(raw) - 1), label="pos")
            raw[pos] ^= data.draw(st.integers(1, 255), label="mask")
    bad = tmp_path_factory.mktemp("flip") / form
    bad.write_bytes(bytes(raw))
    _runtime_refuses_or_loads(bad)


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats(allow_nan=False) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=6,
)


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:3]):
            yield from _paths(v, (*prefix, i))


@pytest.mark.slow
@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_runtime_json_mutations(model_dir, tmp_path_factory, data):
    doc = json.loads((model_dir / "k.json").read_text())
    small = {k: v for k, v in doc.items() if k != "arrays"}  # choose among the head's and manifest's fields,
    paths = [p for p in _paths(small) if p] + [("arrays", "a_fwd"), ("arrays", "d_rev", "shape"), ("arrays", "s_init", "dtype")]
    path = data.draw(st.sampled_from(paths), label="path")
    value = data.draw(JSON_VALUES, label="value")
    target = doc
    for key in path[:-1]:
        target = target[key]
    if data.draw(st.booleans(), label="delete") and isinstance(target, dict):
        target.pop(path[-1], None)
    else:
        target[path[-1]] = value
    bad = tmp_path_factory.mktemp("mut") / "k.json"
    bad.write_text(json.dumps(doc))
    _runtime_refuses_or_loads(bad)
    if data.draw(st.booleans(), label="toplevel"):
        bad.write_text(json.dumps(value))
        _runtime_refuses_or_loads(bad)


def test_runtime_export_edits_fail_the_content_checksum(model_dir, tmp_path):
    doc = json.loads((model_dir / "k.json").read_text())
    doc["manifest"]["thresholds"]["eps_rev"]["value"] = 1e9
    (tmp_path / "e.json").write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="checksum mismatch: the export"):
        runtime.load(tmp_path / "e.json")
    doc = json.loads((model_dir / "k.json").read_text())
    doc["arrays"]["d_rev"]["data"][0] += 1.0
    (tmp_path / "d.json").write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="checksum mismatch: the export"):
        runtime.load(tmp_path / "d.json")
    for version in ("x", None, True):
        doc["version"] = version
        (tmp_path / "v.json").write_text(json.dumps(doc))
        with pytest.raises(ModelFileError, match="unreadable revtool export version"):
            runtime.load(tmp_path / "v.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ModelFileError, match="not a revtool model file or export"):
        runtime.load(tmp_path / "list.json")


def test_first_milestone_files_still_load(model_dir, tmp_path):
    """A 1.0.0 model file (no manifest checksum) and a version-1 export are still read when
    asked for (allow_unsigned, with a warning; refused otherwise: issue 26 item 9)."""
    from revtool.core.errors import UnsignedModelWarning

    parts = members(model_dir / "k.rmodel")
    del parts["manifest.sha256"]
    man = json.loads(parts["manifest.json"])
    man["format_version"] = "1.0.0"
    parts["manifest.json"] = json.dumps(man).encode()
    old = rezip(tmp_path / "old.rmodel", parts)
    with pytest.warns(UnsignedModelWarning, match="no manifest checksum"):
        assert len(ReversibilityModel.load(old, allow_unsigned=True)) == len(ReversibilityModel.load(model_dir / "k.rmodel"))
    doc = json.loads((model_dir / "k.json").read_text())
    doc["version"] = 1
    del doc["sha256"]
    (tmp_path / "v1.json").write_text(json.dumps(doc))
    ref = runtime.load(model_dir / "k.json")
    with pytest.warns(UnsignedModelWarning, match="export version 1 has no checksum"):
        assert runtime.load(tmp_path / "v1.json", allow_unsigned=True).assess(ref.s_init[0], "F") == ref.assess(ref.s_init[0], "F")


def test_qtable_and_reverse_pairs_fields(tmp_path):
    from test_qlearning import make_table

    from revtool.evaluation.qlearning import QParams, fit_qtable

    tab = make_table([[1.0], [2.0], [3.0], [4.0]], ["F", "B", "L", "R"], [1, 0, 0, 0])
    path = fit_qtable(tab, QParams(tile=1.0)).save(tmp_path / "q.rqt")
    for edit, word in [
        (lambda m: m["params"].update(tile=-1), r"'params\.tile': expected a finite number > 0"),
        (lambda m: m["params"].update(variant="appC"), r"'params\.variant': expected one of appA, appB"),
        (lambda m: m.update(channels="s0"), "'channels': expected a list"),
    ]:
        with pytest.raises(ModelFileError, match=word):
            QTable.load(forge(path, tmp_path / "bad.rqt", edit))
    _, arrays = modelfile.load(path)
    arrays["q"] = arrays["q"].astype(np.float64)
    arrays["q"][0] = np.inf
    with pytest.raises(ModelFileError, match="array 'q' holds 1 non-finite"):
        QTable.load(forge(path, tmp_path / "inf.rqt", arrays=arrays))
    from revtool.files import reverse_pairs

    base = {"format": "revtool-reverse-pairs", "version": 1, "kind": "continuous",
            "rule": {"translation": {"slope": -1.0, "intercept": 0.0}}, "tolerance": {"translation": 0.05}}
    for doc, word in [
        ({**base, "version": "1"}, "unreadable revtool reverse-pairs file version '1'"),
        ({**base, "tolerence": {}}, "unknown field"),
        ({**base, "rule": {"translation": {"slope": True, "intercept": 0}}}, r"'rule\.translation\.slope' must be a finite"),
        ({**base, "tolerance": {"translation": -1}}, r"'tolerance\.translation' must be a finite number >= 0"),
        ({**base, "rule": {"translation": {"slope": 1, "intercept": 0, "x": 1}}}, "must be"),
    ]:
        with pytest.raises(PairsError, match=word):
            reverse_pairs.parse(doc)
    (tmp_path / "deep.json").write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(PairsError, match="nested"):
        reverse_pairs.read(tmp_path / "deep.json")
    (tmp_path / "nan.json").write_text(json.dumps({**base, "tolerance": {"translation": float("nan")}}))
    with pytest.raises(PairsError, match="non-finite"):
        reverse_pairs.read(tmp_path / "nan.json")


# -- items 18/19 (and 10): one schema per TOML file kind ---------------------------------------


def _scenario_copy(tmp_path: Path) -> Path:
    from sim_logger.scenario import _builtin_dir

    text = _builtin_dir().joinpath("khepera-triangle-v1.toml").read_text(encoding="utf-8")
    path = tmp_path / "k.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("old", "new", "word"),
    [
        ("mass = 0.08", "mass = 0.08\nradiu = 0.1", r"robot\.radiu: unknown key \(known: compartment, friction, mass"),
        ("offset = 0.035", "offset = 0.035\nrangemax = 1.0", r"sensors\.rangemax: unknown key"),
        ("yaw_deg = 0.0", "yaw_deg = 0.0\nz = 0.0", r"start\.z: unknown key"),
        ("wall_thickness = 0.05", "wall_thickness = 0.05\nwalls = 2", r"room\.walls: unknown key"),
        ("dt = 0.1", "dt = 0.1\niteration = 3", r"physics\.iteration: unknown key"),
        ('name = "F"', 'name = "F"\nrot = 1.0', r"actions\[0\]\.rot: unknown key \(known: name, rot_deg, trans\)"),
        ("iterations = 10", "iterations = 10.5", r"physics\.iterations: expected an integer, got 10\.5"),
        ("trans_std = 0.02", "trans_std = 1e308", r"noise\.trans_std: input should be less than or equal to 10"),
        ("range_std = 0.0003", "range_std = inf", r"noise\.range_std: expected a finite number"),
        ("radius = 0.035", "radius = true", r"robot\.radius: expected a number, got True"),
    ],
    ids=["robot", "sensors", "start", "room", "physics", "actions", "iterations-float", "noise-1e308", "inf", "bool"],
)
def test_scenario_unknown_keys_and_wrong_types(cli, tmp_path, old, new, word):
    from sim_logger import load_scenario
    from sim_logger.errors import ScenarioError

    path = _scenario_copy(tmp_path)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=word) as err:
        load_scenario(path)
    assert str(path) in str(err.value)
    out = tmp_path / "k.mcap"
    code, _, err_text = cli("collect", "--scenario", str(path), "--steps", "5", "-o", str(out), "-q")
    assert re.search(word, one_error_line(code, err_text)) and not out.exists()


def test_topic_map_settings_are_checked_before_the_log(cli, tmp_path):
    """A bad topic map is reported as the topic map's problem, even with a damaged log."""
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(b"\x89MCAP0\r\n" + bytes(100))
    tm = tmp_path / "t.toml"
    cases = [
        ('[snap]\nactions = []\n', r"snap\.actions: list should have at least 1 item"),
        ('[snap]\nmax_sped = 100.0\nactions = [{name = "F", vec = [0.1, 0.0]}]\n', r"snap\.max_sped: unknown key"),
        ('[segmentation]\nmax_sped = 100.0\n', r"segmentation\.max_sped: unknown key \(known: max_step_s"),
        ('[segmentation]\nmax_step_s = 1e-9\n', r"max_step_s must be 0 \(no splitting\) or at least 0\.01 s"),
        ('scale = 1e155\n', r"scale: expected a number in \[1e-06, 1e\+06\]"),
        ('scale = 0\n', r"scale: expected a number in"),
        ('channels = 5\n', r"channels: expected a string, got 5"),
        ('[snap]\nactions = [{name = "F", vec = [0.1]}]\n', r"snap\.actions\[0\]\.vec: list should have at least 2"),
    ]
    for text, word in cases:
        tm.write_text(text)
        for command in ("inspect", "learn"):
            args = [command, str(damaged), "--topic-map", str(tm)] + (["-o", str(tmp_path / "m.rmodel")] if command == "learn" else [])
            code, _, err = cli(*args)
            line = one_error_line(code, err)
            assert re.search(word, line), line
            assert str(tm) in line and "damaged" not in line
    assert not (tmp_path / "m.rmodel").exists()


def test_recipe_unknown_keys_and_types(tmp_path):
    from sim_logger.errors import RecipeError
    from sim_logger.recipes import load_recipe

    base = 'scenario = "khepera-triangle-v1"\npattern = "pairs"\nsteps = 10\n'
    for extra, word in [
        ("stpes = 5\n", r"stpes: unknown key"),
        ("seed = 1.5\n", r"seed: expected an integer, got 1\.5"),
        ("[noise]\ntrans_sdt = 0.1\n", r"noise\.trans_sdt: unknown key \(known: range_std, rot_abs_std_deg"),
        ("[noise]\ntrans_std = 1e308\n", r"noise\.trans_std: input should be less than or equal to 10"),
        ('[[parts]]\nname = "a"\nrun = 2\n', r"parts\[0\]\.run: unknown key"),
    ]:
        (tmp_path / "r.toml").write_text(base + extra)
        with pytest.raises(RecipeError, match=word):
            load_recipe(tmp_path / "r.toml")
    (tmp_path / "r.toml").write_text(base + "[noise]\nrange_std = 0.01\n")
    assert load_recipe(tmp_path / "r.toml").parts[0].noise == {"range_std": 0.01}  # only what it sets


def test_scale_range_is_the_simulators():
    from revtool.logs import topicmap
    from sim_logger import scenario

    assert (topicmap.MIN_SCALE, topicmap.MAX_SCALE) == (scenario.MIN_SCALE, scenario.MAX_SCALE)


# -- item 16: a log's summary and index are verified ------------------------------------------

LOGS = Path(__file__).resolve().parents[1] / "datasets" / "logs"
KHEPERA_LOG = LOGS / "khepera-triangle-v1-pairs-s1.mcap"


def _footer(raw: bytes) -> tuple[int, int, int]:
    """(footer offset, summary_start, summary_crc) of an MCAP file's bytes."""
    at = len(raw) - 8 - 29
    _, start, _, crc = struct.unpack("<QQQI", raw[at + 1 : at + 29])
    return at, start, crc


def _with_crc(raw: bytearray, recompute: bool) -> bytes:
    at, start, _ = _footer(bytes(raw))
    crc = zlib.crc32(bytes(raw[start : at + 25])) if recompute else 0
    raw[at + 25 : at + 29] = crc.to_bytes(4, "little")
    return bytes(raw)


def _statistics_at(raw: bytes) -> int:
    """Offset of the Statistics record (opcode 0x0B) in the summary section."""
    _, start, _ = _footer(raw)
    i = raw.index(b"\x0b", start)
    while struct.unpack("<Q", raw[i + 1 : i + 9])[0] > 4096:  # a length that fits: the record
        i = raw.index(b"\x0b", i + 1)
    return i


def test_mcap_summary_tampering(cli, tmp_path):
    raw = bytearray(KHEPERA_LOG.read_bytes())
    s = _statistics_at(bytes(raw))
    raw[s + 9 : s + 17] = (10**12).to_bytes(8, "little")  # message_count
    bad = tmp_path / "stats.mcap"
    bad.write_bytes(bytes(raw))  # the summary CRC no longer matches
    for args in (["inspect", str(bad)], ["learn", str(bad), "-o", str(tmp_path / "m.rmodel")]):
        code, _, err = cli(*args)
        assert "fails its CRC" in one_error_line(code, err)
    # Without a CRC (a writer may leave it 0) the statistics are checked against the indexes.
    bad.write_bytes(_with_crc(raw, recompute=False))
    code, out, err = cli("inspect", str(bad), "--json")
    assert code == 0, err
    doc = json.loads(out)["logs"][0]
    assert doc["messages"] == 12473 and "the MCAP statistics say 1000000000000 messages" in doc["warnings"][0]
    assert doc["duration_s"] > 0 and len(read_steps(bad)) == 1500
    code, out, _ = cli("inspect", str(bad))
    assert "warning: the MCAP statistics say" in out


def test_mcap_channel_missing_from_the_summary(cli, tmp_path):
    """The summary's /scan channel record renumbered (CRC recomputed): its messages have no channel."""
    from mcap.reader import make_reader

    raw = bytearray(KHEPERA_LOG.read_bytes())
    with KHEPERA_LOG.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    scan_id = next(cid for cid, ch in summary.channels.items() if ch.topic == "/scan")
    _, start, _ = _footer(bytes(raw))
    i = start
    while True:  # the Channel record (opcode 0x04) of /scan in the summary
        i = raw.index(b"\x04", i)
        if struct.unpack("<H", raw[i + 9 : i + 11])[0] == scan_id and b"/scan" in raw[i : i + 40]:
            break
        i += 1
    raw[i + 9 : i + 11] = (99).to_bytes(2, "little")
    bad = tmp_path / "nochannel.mcap"
    bad.write_bytes(_with_crc(raw, recompute=True))
    for args in (["inspect", str(bad)], ["learn", str(bad), "-o", str(tmp_path / "m.rmodel")]):
        code, _, err = cli(*args)
        assert f"on channel {scan_id}, which the MCAP summary does not describe" in one_error_line(code, err)


def _duplicate_chunk_info(src: Path, dst: Path) -> Path:
    """A copy of a ROS 1 bag whose index lists its first chunk twice (bag header's chunk_count + 1)."""
    raw = bytearray(src.read_bytes())
    pos = 13
    header_len = struct.unpack("<I", raw[pos : pos + 4])[0]
    fields, i = {}, pos + 4
    while i < pos + 4 + header_len:
        n = struct.unpack("<I", raw[i : i + 4])[0]
        key, _ = bytes(raw[i + 4 : i + 4 + n]).split(b"=", 1)
        fields[key] = i + 4 + len(key) + 1
        i += 4 + n
    index_pos = struct.unpack("<Q", raw[fields[b"index_pos"] : fields[b"index_pos"] + 8])[0]
    conn_count = struct.unpack("<I", raw[fields[b"conn_count"] : fields[b"conn_count"] + 4])[0]
    chunk_count = struct.unpack("<I", raw[fields[b"chunk_count"] : fields[b"chunk_count"] + 4])[0]

    def record_end(at: int) -> int:
        hl = struct.unpack("<I", raw[at : at + 4])[0]
        dl = struct.unpack("<I", raw[at + 4 + hl : at + 8 + hl])[0]
        return at + 8 + hl + dl

    at = index_pos
    for _ in range(conn_count):
        at = record_end(at)
    first_info = bytes(raw[at : record_end(at)])
    raw[fields[b"chunk_count"] : fields[b"chunk_count"] + 4] = (chunk_count + 1).to_bytes(4, "little")
    dst.write_bytes(bytes(raw) + first_info)
    return dst


@pytest.mark.slow
def test_ros1_bag_with_a_chunk_listed_twice(cli, real_data, tmp_path):
    bad = _duplicate_chunk_info(real_data / "fuse_turtlebot3_gazebo.bag", tmp_path / "dup.bag")
    tm = tmp_path / "t.toml"
    tm.write_text("[segmentation]\nmax_step_s = 2.0\n")
    assert len(read_steps(real_data / "fuse_turtlebot3_gazebo.bag", TopicMap.from_toml(tm))) == 60  # the intact bag reads
    for args in (["inspect", str(bad)], ["identify-pairs", str(bad), "--topic-map", str(tm), "-o", str(tmp_path / "p")]):
        code, _, err = cli(*args)
        assert "lists the chunk at byte" in one_error_line(code, err) and "read twice" in err
    assert not (tmp_path / "p").exists()


# -- item 17: log content that contradicts itself ---------------------------------------------


def _run_log(path: Path, steps, *, scans=None, run=None) -> Path:
    """A revtool log: one scan per distinct time, and the given (start, end, kwargs) steps."""
    from sim_logger.mcap_log import RunLogWriter

    info = {"actions": [{"name": "F", "vec": [0.1, 0.0]}, {"name": "B", "vec": [-0.1, 0.0]}],
            "reverse": {"F": "B", "B": "F"}, "state": {"topic": "/scan", "scale": 1.0}, **(run or {})}
    times = sorted({t for s, e, _ in steps for t in (s, e)})
    with RunLogWriter(path, info) as log:
        for k, t in enumerate(times):
            ranges = (scans or {}).get(t, np.full(4, 1.0 + 0.01 * k))
            log.scan(t, ranges, -1.0, 0.5, 0.0, 4.0)
        for k, (s, e, kw) in enumerate(steps):
            log.action(s, e, **{"step": k, "action": "F", "action_id": 0, **kw})
    return path


def _pairs(n: int = 6, dt: int = 10):
    return [(k * dt, (k + 1) * dt, {"action": "FB"[k % 2], "action_id": k % 2}) for k in range(n)]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("steps", "run", "word"),
    [
        ([*_pairs(3), (40, 35, {"action": "B", "action_id": 1})], None, r"step 3 starts at \d+40 ns, after it ends at \d+35 ns"),
        ([(50, 50, {"action": "FB"[k % 2], "action_id": k % 2}) for k in range(4)], None, "all 4 steps take no time"),
        ([*_pairs(2), (20, 30, {"action": "Q", "action_id": 0})], None, r"step 2: action 'Q' is not in the run's action set"),
        ([*_pairs(2), (20, 30, {"action": "B", "action_id": 0})], None, r"step 2: action 'B' contradicts its action_id 0"),
        ([*_pairs(2), (15, 30, {"action": "F", "action_id": 0})], None, r"step 2 starts at \d+15 ns, before step 1 ends"),
        ([*_pairs(2), (20, 30, {"action": "F", "action_id": 0, "step": 1})], None, "step index 1 after 1"),
        (_pairs(4), {"state": {"topic": "/scan", "scale": 0}}, r"run info state\.scale: expected a number in"),
        (_pairs(4), {"state": {"topic": "/scan", "scale": 1e308}}, r"run info state\.scale: expected a number in"),
    ],
    ids=["start-after-end", "one-timestamp", "unknown-label", "label-contradicts-id", "overlap", "repeated-step",
         "scale-0", "scale-1e308"],
)
def test_inconsistent_revtool_logs(cli, tmp_path, steps, run, word):
    log = _run_log(tmp_path / "bad.mcap", steps, run=run)
    for args in (["inspect", str(log)], ["learn", str(log), "-o", str(tmp_path / "m.rmodel")]):
        code, _, err = cli(*args)
        assert re.search(word, one_error_line(code, err)), err
    assert not (tmp_path / "m.rmodel").exists()


def test_zero_duration_steps_and_negative_ranges_are_counted(cli, tmp_path):
    steps = [*_pairs(6), (60, 60, {"action": "F", "action_id": 0, "step": 6}), (60, 70, {"action": "B", "action_id": 1, "step": 7})]
    scans = {30: np.array([1.0, -0.5, 1.0, 1.0])}
    log = _run_log(tmp_path / "z.mcap", steps, scans=scans)
    t = read_steps(log)
    assert t.meta["dropped_zero_duration_steps"] == 1 and t.meta["negative_ranges"] == 1
    assert t.meta["dropped_nan_steps"] == 2  # the two steps around the negative reading at t = 30
    assert len(t) == 8 - 1 - 2 and np.all(t.state_before >= 0)
    code, out, err = cli("inspect", str(log))
    assert code == 0, err
    text = " ".join(out.split())  # rich wraps long lines
    assert "dropped_zero_duration_steps 1" in text and "negative_ranges 1" in text and "negative 1" in text


def test_the_same_log_twice_is_refused(cli, tmp_path):
    log = _run_log(tmp_path / "a.mcap", _pairs(6))
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(log.read_bytes())
    for logs, word in (([log, log], "the same log is given twice"), ([log, copy], "the same log as")):
        code, _, err = cli("learn", *map(str, logs), "-o", str(tmp_path / "m.rmodel"))
        assert word in one_error_line(code, err, expect=2)
    assert len(read_steps([log, copy], allow_repeats=True)) == 2 * len(read_steps(log))


# -- item 20 (part): inspect without a LaserScan; --channels out of the scan -----------------


@pytest.mark.slow
def test_inspect_without_a_laserscan_describes_the_bag(cli, real_data):
    """inspect describes any readable log (exit 0) and says why it has no steps; learn fails."""
    bag = real_data / "robot_localization_test1.bag"
    code, out, err = cli("inspect", str(bag), "--json")
    assert code == 0, err
    doc = json.loads(out)["logs"][0]
    assert doc["steps"] is None and "no sensor_msgs/LaserScan topic" in doc["steps_note"]
    assert "/husky_velocity_controller/odom" in doc["steps_note"]
    code, _, err = cli("learn", str(bag), "-o", "never.rmodel")
    assert "no sensor_msgs/LaserScan topic" in one_error_line(code, err)


def test_channel_ranges_are_not_clipped(cli, tmp_path):
    log = _run_log(tmp_path / "c.mcap", _pairs(6))
    for spec, word in (("0:999", r"selects beams 0\.\.998, outside 0\.\.3"), ("0,9", "outside 0..3"),
                       ("-2:", "start, stop >= 0")):
        code, _, err = cli("inspect", str(log), "--channels", spec)
        assert re.search(word, one_error_line(code, err, expect=2)), err
    assert len(read_steps(log, TopicMap(channels="0:4")).channels) == 4


# -- damaged logs: truncations, byte flips, removed spans --------------------------------------


@pytest.fixture(scope="module")
def small_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("small")
    tab = khepera_like(40, seed=5)
    mcap_log = write_log(d / "k.mcap", (tab.state_before, tab.state_after), list(tab.action_names()),
                         collisions=tab.collision, action_set=KHEPERA_ACTIONS, reverse=REVERSE, scale=1000.0)
    return {"mcap": mcap_log.read_bytes()}


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_damaged_logs_are_one_clean_error(small_logs, real_data, tmp_path_factory, data):
    """Any damage: read_steps and inspect_log succeed or raise a RevtoolError, nothing else."""
    from revtool.app.inspect import inspect_log
    from revtool.core.errors import RevtoolError

    kind = data.draw(st.sampled_from(["mcap", "ros1"]), label="kind")
    raw = bytearray(small_logs["mcap"] if kind == "mcap" else (real_data / "leg_tracker_positive_2.bag").read_bytes())
    how = data.draw(st.sampled_from(["truncate", "flip", "remove"]), label="how")
    if how == "truncate":
        raw = raw[: data.draw(st.integers(0, len(raw) - 1), label="length")]
    elif how == "flip":
        for _ in range(data.draw(st.integers(1, 8), label="flips")):
            raw[data.draw(st.integers(0, len(raw) - 1), label="pos")] ^= data.draw(st.integers(1, 255), label="mask")
    else:
        a = data.draw(st.integers(0, len(raw) - 2), label="from")
        del raw[a : a + data.draw(st.integers(1, 64), label="span")]
    path = tmp_path_factory.mktemp("dmg") / ("d.mcap" if kind == "mcap" else "d.bag")
    path.write_bytes(bytes(raw))
    tm = TopicMap(scan_topic="/right_scan") if kind == "ros1" else None
    for read in (lambda: read_steps(path, tm), lambda: inspect_log(path, tm)):
        try:
            read()
        except RevtoolError:
            pass


# -- item 20 (part): messages that say what is wrong --------------------------------------------


def test_auto_eps_orig_message_names_the_file_and_counts(cli, tmp_path):
    """One reversibility per action: ε_orig cannot be chosen; the message says why and what to do."""
    log = _run_log(tmp_path / "one.mcap", _pairs(3))  # F, B, F: one reversibility of F and one of B
    code, _, err = cli("learn", str(log), "-o", str(tmp_path / "m.rmodel"))
    line = one_error_line(code, err)
    assert str(log) in line and "no action has two reversibilities" in line
    assert "give --eps-orig" in line and "reversibilities per action: F 1, B 1" in line
    assert cli("learn", str(log), "-o", str(tmp_path / "m.rmodel"), "--eps-orig", "1.0", "-q")[0] == 0


def test_identify_pairs_mode_help_says_the_rule(cli):
    code, out, _ = cli("identify-pairs", "--help")
    text = " ".join(out.replace("│", " ").split())  # rich draws a box around the options
    assert code == 0 and "at least 90 % of the steps moved as their action says" in text


# -- item 10: ranges validated up front, no RuntimeWarning ever reaches a user ------------------


@pytest.mark.slow
def test_extreme_values_give_errors_not_runtime_warnings(cli, tmp_path, monkeypatch):
    """Every command at the edges of its ranges, with RuntimeWarnings turned into errors: each
    ends in exit 0 or one clean error line, never an internal error (a warning escaping)."""
    import warnings

    tab = khepera_like(150, seed=9)
    log = write_log(tmp_path / "k.mcap", (tab.state_before, tab.state_after), list(tab.action_names()),
                    collisions=tab.collision, action_set=KHEPERA_ACTIONS, reverse=REVERSE, scale=1000.0)
    room = tmp_path / "room.mcap"
    assert cli("collect", "--scenario", "scitos-room-v1", "--pattern", "continuous", "--steps", "60", "--seed", "2",
               "-o", str(room), "-q")[0] == 0
    cases = [
        (["learn", str(log), "--scale", "1e155", "-o", str(tmp_path / "a.rmodel")], 2, r"--scale: expected a number in"),
        (["evaluate", str(log), "--scale", "1e200"], 2, r"--scale: expected a number in"),
        (["evaluate", str(log), "--tile", "1e-300"], 1, r"--tile 1e-300 is too small for readings up to"),
        (["evaluate", str(log), "--scale", "0"], 2, r"--scale: expected a number in"),
        (["learn", str(log), "--scale", "1e6", "--distance", "sqeuclidean", "-o", str(tmp_path / "b.rmodel")], 0, None),
        (["learn", str(log), "--scale", "1e-6", "--predictor", "noise-aware", "-o", str(tmp_path / "c.rmodel")], 0, None),
        (["evaluate", str(log), "--scale", "1e6", "--distance", "sqeuclidean", "--tile", "1e-3"], 0, None),
        (["evaluate", str(log), "--scale", "1e-6"], 0, None),
        (["identify-pairs", str(room), "--scale", "1e6", "-o", str(tmp_path / "p6")], 0, None),
        (["inspect", str(room)], 0, None),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for args, expect, word in cases:
            code, _, err = cli(*args, "-q")
            assert code == expect and "internal error" not in err and "Warning" not in err, (args, err)
            if word is not None:
                assert re.search(word, one_error_line(code, err, expect=expect)), err


# -- issue 13: --scale applied in one place, the reading layer --------------------------------


@pytest.mark.slow
def test_scale_is_applied_once_where_logs_are_read(cli, tmp_path):
    """The same readings in mm (scale 1000) and in metres (scale 1) give bit-identical tables,
    models and evaluations whichever way the scale is given: nothing downstream rescales."""
    tab = khepera_like(400, seed=13)
    common = {"collisions": tab.collision, "action_set": KHEPERA_ACTIONS, "reverse": REVERSE}
    names = list(tab.action_names())
    mm = write_log(tmp_path / "mm.mcap", (tab.state_before, tab.state_after), names, scale=1000.0, **common)
    m = write_log(tmp_path / "m.mcap", (tab.state_before / 1000.0, tab.state_after / 1000.0), names, scale=1.0, **common)
    as_m, plain_m = read_steps(mm, TopicMap(scale=1.0)), read_steps(m)
    assert as_m.scale == plain_m.scale == 1.0
    assert np.array_equal(as_m.state_before, plain_m.state_before) and np.array_equal(as_m.state_after, plain_m.state_after)
    # learn: --scale given or taken from the run info: the same model
    assert cli("learn", str(mm), "-o", str(tmp_path / "a.rmodel"), "-q")[0] == 0
    assert cli("learn", str(mm), "--scale", "1000", "-o", str(tmp_path / "b.rmodel"), "-q")[0] == 0
    a, b = ReversibilityModel.load(tmp_path / "a.rmodel"), ReversibilityModel.load(tmp_path / "b.rmodel")
    assert a.scale == b.scale == 1000.0 and np.array_equal(a.rev.s_init, b.rev.s_init) and a.eps_rev == b.eps_rev

    def evaluation(*args: str) -> dict:
        code, out, err = cli("evaluate", *args, "--json", "-q", "--predictions", str(tmp_path / f"p{len(list(tmp_path.iterdir()))}.csv"))
        assert code == 0, err
        doc = json.loads(out)
        return {k: doc["methods"][k] for k in doc["methods"]}, Path(doc["predictions"]).read_text()

    # --scale 1 on the mm log == the metres log (every method, the Q-learning tile in metres)
    assert evaluation(str(mm), "--scale", "1", "--tile", "0.042") == evaluation(str(m), "--tile", "0.042")
    # a pre-loaded model learned in mm: the metres log is read in mm (the model's units)
    assert evaluation(str(m), "--model", str(tmp_path / "a.rmodel")) == evaluation(str(mm), "--model", str(tmp_path / "a.rmodel"))
    code, _, err = cli("evaluate", str(m), "--model", str(tmp_path / "a.rmodel"), "--scale", "1", "-q")
    assert "--scale 1: the pre-loaded file holds states in metres x 1000" in one_error_line(code, err, expect=2)


def test_simulator_model_reader_refuses_crafted_files(cli, model_dir, tmp_path):
    """sim_logger reads a model's forward actions itself (it imports no revtool model code): the
    same crafted files are one error line there too."""
    parts = members(model_dir / "k.rmodel")
    enc = rezip(tmp_path / "enc.rmodel", parts, encrypted="arrays.npz")
    deep = forge(model_dir / "k.rmodel", tmp_path / "deep.rmodel", manifest_text='{"a": ' + "[" * 100_000 + "]" * 100_000 + "}")
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.zeros(1, np.int64))
    inner = io.BytesIO()
    with zipfile.ZipFile(inner, "w") as zf:
        zf.writestr("a_fwd.npy", buf.getvalue().replace(b"(1,)", b"(1000000000000,)"))
    huge = rezip(tmp_path / "huge.rmodel", {**parts, "arrays.npz": inner.getvalue()})
    for bad, word in ((enc, "encrypted"), (deep, "RecursionError"), (huge, "not up to 10^8 integers")):
        out = tmp_path / "c.mcap"
        code, _, err = cli("collect", "--scenario", "khepera-triangle-v1", "--pattern", "model-pairs", "--model", str(bad),
                           "--steps", "6", "-o", str(out), "-q")
        line = one_error_line(code, err, expect=2)  # a PatternError: exit 2
        assert str(bad) in line and word in line, line
        assert not out.exists()
