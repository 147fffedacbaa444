"""`revtool export`: JSON/npz forms of every model-file kind, golden file, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_reversibility_helpers import table

from revtool import runtime
from revtool.files import modelfile
from revtool.reversibility import ReversibilityModel, ReversibilityParams

GOLDEN = Path(__file__).parent / "golden" / "export_reversibility.json"
VOLATILE = "<volatile>"


def _thesis_model() -> ReversibilityModel:
    tab = table([12, 2, 8, 0], [2, 12, 0, 10], ["F", "B", "F", "B"], episode=np.array([0, 0, 1, 1]))
    return ReversibilityModel.fit(tab, ReversibilityParams(eps_orig=0.5, eps_rev=0.5, distance="manhattan"))


def _normalise(doc: dict) -> dict:
    doc = json.loads(json.dumps(doc))
    doc["source"]["sha256"] = VOLATILE
    doc["manifest"]["revtool_version"] = VOLATILE
    doc["sha256"] = VOLATILE  # covers the manifest, revtool_version included
    return doc


def test_export_json_matches_golden(cli, tmp_path):
    model = _thesis_model().save(tmp_path / "t.rmodel")
    code, _, err = cli("export", str(model), "--format", "json", "-o", str(tmp_path / "t.json"))
    assert code == 0, err
    doc = _normalise(json.loads((tmp_path / "t.json").read_text()))
    # To regenerate after a deliberate format change: write _normalise(doc) to GOLDEN and review the diff.
    assert doc == json.loads(GOLDEN.read_text())


def test_export_npz_and_runtime_agree(cli, tmp_path):
    model = _thesis_model()
    path = model.save(tmp_path / "t.rmodel")
    code, stdout, err = cli("export", str(path), "--format", "npz", "-o", str(tmp_path / "t.npz"), "--json")
    assert code == 0, err
    s = json.loads(stdout)
    assert s["kind"] == "reversibility" and s["arrays"]["s_init"] == [2, 1]
    with np.load(tmp_path / "t.npz", allow_pickle=False) as z:
        head = json.loads(z["__manifest__"].tobytes())
        assert head["format"] == "revtool-export" and head["kind"] == "reversibility"
        assert np.array_equal(z["d_rev"], model.d_rev)
    assert runtime.load(tmp_path / "t.npz").assess([11.6], "F") == (0.0, ("B",))


def _other_kind(kind: str, path: Path) -> Path:
    """A real Q table (two cells, one never rewarded) or a one-problem cycle table."""
    if kind == "qtable":
        from revtool.evaluation.qlearning import QParams, fit_qtable

        tab = table([12, 2, 8, 0], [2, 12, 0, 10], ["F", "B", "F", "B"], collision=np.array([1, 0, 0, 0], bool))
        return fit_qtable(tab, QParams(tile=5.0, reward="appA")).save(path)
    from revtool import rmm

    model = rmm.OutcomeModel.nominal(rmm.load_geometry("coverage-room-v1"))
    return rmm.CycleTable.build(model, max_len=4, limit=1).save(path)


@pytest.mark.parametrize("kind", ["qtable", "cycle-table"])
def test_export_other_kinds(cli, tmp_path, kind):
    path = _other_kind(kind, tmp_path / f"{kind}.model")
    manifest0, arrays = modelfile.load(path, kind)
    for fmt in ("json", "npz"):
        out = tmp_path / f"{kind}.{fmt}"
        code, _, err = cli("export", str(path), "--format", fmt, "-o", str(out))
        assert code == 0, err
        manifest, back = runtime.read_any(out)
        assert manifest == manifest0 and manifest["kind"] == kind
        for name, arr in arrays.items():
            assert back[name].dtype == arr.dtype and np.array_equal(back[name], arr, equal_nan=True)
    doc = json.loads((tmp_path / f"{kind}.json").read_text())
    if kind == "cycle-table":  # no cycle of <= 4 actions from that point: the cost is +inf, written "inf"
        assert set(doc["arrays"]["cost"]["data"]) == {"inf"}
    with pytest.raises(Exception, match="runtime assesses 'reversibility'"):
        runtime.load(tmp_path / f"{kind}.json")


def test_export_default_output_and_overwrite(cli, tmp_path):
    path = _thesis_model().save(tmp_path / "t.rmodel")
    assert cli("export", str(path), "-q")[0] == 0
    out = tmp_path / "t.json"
    assert out.exists()
    code, _, err = cli("export", str(path))
    assert code == 1 and err.startswith("error: ") and "already exists" in err
    assert cli("export", str(path), "--force")[0] == 0


def test_export_bad_input(cli, tmp_path):
    path = _thesis_model().save(tmp_path / "t.rmodel")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    bad = tmp_path / "bad.rmodel"
    bad.write_bytes(bytes(raw))
    manifest, arrays = modelfile.load(path)
    keep = {k: v for k, v in manifest.items() if k not in ("format", "format_version", "kind", "revtool_version", "arrays", "arrays_sha256")}
    newer = modelfile.save(tmp_path / "newer.rmodel", "reversibility", keep, arrays)
    z = newer.read_bytes()
    import io
    import zipfile
    buf = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(z)) as zin, zipfile.ZipFile(buf, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "manifest.json":
                m = json.loads(data)
                m["format_version"] = "2.0.0"
                data = json.dumps(m).encode()
            zout.writestr(item.filename, data)
    newer.write_bytes(buf.getvalue())
    out = tmp_path / "out.json"
    for args, expect, word in [
        ((str(bad), "-o", str(out)), 1, "bad.rmodel"),
        ((str(newer), "-o", str(out)), 1, "newer"),
        ((str(tmp_path / "missing.rmodel"), "-o", str(out)), 1, "no such file"),
        ((str(path), "--format", "xml", "-o", str(out)), 2, "format"),
    ]:
        code, _, err = cli("export", *args)
        assert code == expect and err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
        assert word in err and "Traceback" not in err
        assert not out.exists()
