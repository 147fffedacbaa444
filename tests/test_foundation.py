"""The foundation pieces: atomic writes, model-file format, reverse-pair table, step table."""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from revtool.core.atomic import atomic_path, write_text
from revtool.core.errors import ModelFileError, OutputExistsError, PairsError, StepTableError
from revtool.core.steptable import Action, ActionSet, StepTable, concat
from revtool.files import modelfile, reverse_pairs


def test_atomic_write_refuses_overwrite(tmp_path: Path):
    target = tmp_path / "out.txt"
    write_text(target, "one")
    with pytest.raises(OutputExistsError):
        write_text(target, "two")
    assert target.read_text() == "one"
    write_text(target, "two", force=True)
    assert target.read_text() == "two"


def test_atomic_write_leaves_nothing_on_failure(tmp_path: Path):
    target = tmp_path / "out.bin"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("writer died")
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_atomic_directory(tmp_path: Path):
    target = tmp_path / "report"
    with atomic_path(target) as tmp:
        tmp.mkdir()
        (tmp / "a.txt").write_text("x")
    assert (target / "a.txt").read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def _model(tmp_path: Path) -> Path:
    return modelfile.save(
        tmp_path / "m.revmodel", "reversibility", {"params": {"eps": 1.0}}, {"a": np.arange(6.0).reshape(2, 3)}
    )


def test_modelfile_roundtrip_is_deterministic(tmp_path: Path):
    p = _model(tmp_path)
    manifest, arrays = modelfile.load(p, "reversibility")
    assert manifest["format"] == "revtool-model" and manifest["params"] == {"eps": 1.0}
    np.testing.assert_array_equal(arrays["a"], np.arange(6.0).reshape(2, 3))
    q = modelfile.save(tmp_path / "n.revmodel", "reversibility", {"params": {"eps": 1.0}}, {"a": np.arange(6.0).reshape(2, 3)})
    assert p.read_bytes() == q.read_bytes()


def test_modelfile_streams_the_arrays_into_the_zip(tmp_path: Path):
    """save() streams the arrays through an unnamed temporary file: the zip's arrays member is
    exactly npz_bytes() (the same bytes as writing it in one piece), its SHA-256 is the
    manifest's, and nothing but the model is left in the folder."""
    arrays = {"a": np.random.default_rng(0).normal(size=(50_000, 8)), "b": np.arange(7), "e": np.zeros((0, 3))}
    p = modelfile.save(tmp_path / "big.rmodel", "reversibility", {"params": {}}, arrays)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["big.rmodel"]
    with zipfile.ZipFile(p) as zf:
        assert [i.filename for i in zf.infolist()] == ["manifest.json", "arrays.npz", "manifest.sha256"]
        raw = zf.read("arrays.npz")
        assert raw == modelfile.npz_bytes(arrays)
        assert json.loads(zf.read("manifest.json"))["arrays_sha256"] == hashlib.sha256(raw).hexdigest()
    _, back = modelfile.load(p, "reversibility")
    assert all(np.array_equal(back[k], v) for k, v in arrays.items())


def _rewrite(src: Path, dst: Path, manifest_edit=None, arrays_bytes=None) -> Path:
    with zipfile.ZipFile(src) as zf:
        man = json.loads(zf.read("manifest.json"))
        arr = zf.read("arrays.npz")
    if manifest_edit:
        manifest_edit(man)
    with zipfile.ZipFile(dst, "w") as zf:
        zf.writestr("manifest.json", json.dumps(man))
        zf.writestr("arrays.npz", arr if arrays_bytes is None else arrays_bytes(arr))
    return dst


def test_modelfile_rejects_newer_major(tmp_path: Path):
    bad = _rewrite(_model(tmp_path), tmp_path / "new.revmodel", lambda m: m.update(format_version="2.0.0"))
    with pytest.raises(ModelFileError, match="newer"):
        modelfile.load(bad)


def test_modelfile_rejects_checksum_mismatch(tmp_path: Path):
    def flip(b: bytes) -> bytes:
        ba = bytearray(b)
        ba[len(ba) // 2] ^= 0xFF
        return bytes(ba)

    bad = _rewrite(_model(tmp_path), tmp_path / "flip.revmodel", arrays_bytes=flip)
    with pytest.raises(ModelFileError, match="checksum"):
        modelfile.load(bad)


def test_modelfile_rejects_wrong_kind_and_garbage(tmp_path: Path):
    p = _model(tmp_path)
    with pytest.raises(ModelFileError, match="expected a 'qtable'"):
        modelfile.load(p, "qtable")
    junk = tmp_path / "junk.revmodel"
    junk.write_text("not a zip")
    with pytest.raises(ModelFileError, match="damaged"):
        modelfile.load(junk)
    with pytest.raises(ModelFileError, match="no such file"):
        modelfile.load(tmp_path / "missing.revmodel")


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_modelfile_flipped_bytes_never_crash(tmp_path_factory, data):
    tmp = tmp_path_factory.mktemp("flip")
    raw = bytearray(_model(tmp).read_bytes())
    pos = data.draw(st.integers(0, len(raw) - 1))
    raw[pos] ^= data.draw(st.integers(1, 255))
    bad = tmp / "bad.revmodel"
    bad.write_bytes(bytes(raw))
    try:
        modelfile.load(bad)
    except ModelFileError:
        pass


def test_reverse_pairs_roundtrip_and_errors(tmp_path: Path):
    rp = reverse_pairs.ReversePairs("discrete", reverse={"F": "B", "B": "F"})
    path = tmp_path / "rp.json"
    path.write_text(json.dumps(rp.to_dict()))
    assert reverse_pairs.read(path).reverse == {"F": "B", "B": "F"}
    with pytest.raises(PairsError, match="unknown action"):
        rp.check_actions(["F", "L"])
    path.write_text("{")
    with pytest.raises(PairsError, match="not a readable"):
        reverse_pairs.read(path)
    cont = reverse_pairs.parse(
        {"format": "revtool-reverse-pairs", "version": 1, "kind": "continuous",
         "rule": {"translation": {"slope": -1, "intercept": 0}}, "tolerance": {"translation": 0.01}}
    )
    p = np.array([[0.5, 0.0], [0.5, 0.0], [0.0, 0.3]])
    q = np.array([[-0.5, 0.0], [0.2, 0.0], [0.0, -0.3]])
    assert cont.is_reverse(p, q).tolist() == [True, False, False]


def _table(n: int, d: int = 3, episode=None) -> StepTable:
    rng = np.random.default_rng(0)
    aset = ActionSet((Action("F", (0.1, 0.0)), Action("B", (-0.1, 0.0))), {"F": "B", "B": "F"})
    return StepTable(
        state_before=rng.random((n, d)), state_after=rng.random((n, d)), action_id=rng.integers(0, 2, n),
        action_vec=np.zeros((n, 2)), collision=np.zeros(n, bool), collision_known=np.ones(n, bool),
        t=np.arange(n), episode=np.zeros(n) if episode is None else episode,
        channels=tuple(f"s{i}" for i in range(d)), action_set=aset,
    )


def test_steptable_validates_and_concats():
    a, b = _table(4), _table(3)
    both = concat([a, b])
    assert len(both) == 7
    assert both.episode.tolist() == [0, 0, 0, 0, 1, 1, 1]
    assert both.action_names().tolist()[:1][0] in ("F", "B")
    assert both.action_set.reverse_ids().tolist() == [1, 0]
    with pytest.raises(StepTableError, match="channel"):
        concat([a, _table(2, d=4)])
    with pytest.raises(StepTableError, match="unknown action"):
        ActionSet((Action("F", (0.1, 0.0)),), {"F": "X"})
    with pytest.raises(ValueError):
        a.state_before[0, 0] = 1.0  # read-only arrays
