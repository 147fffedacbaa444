"""``export_model``: a model file of any kind to portable JSON or npz (revtool export).

For every revtool.files.modelfile kind ("reversibility", "contact", "qtable", "cycle-table"): the file is
verified and validated exactly as the kind's loader does (so ``export`` refuses what
``evaluate --model`` refuses), the manifest is copied as is and every array is written,
with ``content_sha256`` of both (export version 2). Schema in docs/export.md. A model file
without a manifest checksum (format 1.0.0) is refused unless ``allow_unsigned`` (then with
an :class:`~revtool.core.errors.UnsignedModelWarning`: the export checksums what was read).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.atomic import write_bytes
from revtool.core.errors import UsageError
from revtool.files import modelfile, modelkinds
from revtool.runtime import EXPORT_FORMAT, EXPORT_VERSION, MANIFEST_ARRAY, content_sha256

FORMATS = ("json", "npz")


def _encode(arr: np.ndarray) -> dict[str, Any]:
    a = np.asarray(arr)
    flat: list[Any]
    if a.dtype.kind == "f":
        flat = [None if np.isnan(x) else ("inf" if x == np.inf else ("-inf" if x == -np.inf else float(x)))
                for x in a.reshape(-1).tolist()]
    elif a.dtype.kind == "b":
        flat = [bool(x) for x in a.reshape(-1).tolist()]
    elif a.dtype.kind in "iu":
        flat = [int(x) for x in a.reshape(-1).tolist()]
    else:
        flat = [str(x) for x in a.reshape(-1).tolist()]
    return {"dtype": a.dtype.str.lstrip("<>|=") if a.dtype.kind != "U" else a.dtype.str, "shape": list(a.shape), "data": flat}


def _validate(manifest: dict[str, Any], arrays: dict[str, np.ndarray], source: str) -> None:
    """The checks the kind's own loader makes (``evaluate --model``, ``--qtable``, cycles)."""
    kind = modelkinds.validate(manifest, arrays, source)
    if kind == modelkinds.REVERSIBILITY:
        from revtool.reversibility.model import ReversibilityModel

        ReversibilityModel.from_manifest(manifest, arrays, source)
    elif kind == modelkinds.CONTACT:
        from revtool.reversibility.contact import ContactAssessor

        ContactAssessor.from_manifest(manifest, arrays, source)
    elif kind == modelkinds.QTABLE:
        from revtool.evaluation.qlearning import QTable

        QTable.from_manifest(manifest, arrays, source)
    elif kind == modelkinds.CYCLE_TABLE:
        from revtool.rmm.table import CycleTable

        CycleTable.from_manifest(manifest, arrays, source)


def export_document(model_path: Path | str, *, allow_unsigned: bool = False) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(head, arrays)`` of an export: the model file verified and validated as its kind."""
    manifest, arrays = modelfile.load(model_path, allow_unsigned=allow_unsigned)
    _validate(manifest, arrays, str(model_path))
    head = {"format": EXPORT_FORMAT, "version": EXPORT_VERSION, "kind": manifest.get("kind"),
            "source": {"path": Path(model_path).name, "sha256": modelfile.sha256_file(model_path)},
            "sha256": content_sha256(manifest, arrays), "manifest": manifest}
    return head, arrays


def export_model(model_path: Path | str, fmt: str, output: Path | str, *, force: bool = False,
                 allow_unsigned: bool = False) -> dict[str, Any]:
    """Write ``model_path`` as ``fmt`` to ``output``; return a summary."""
    if fmt not in FORMATS:
        raise UsageError(f"--format: unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    head, arrays = export_document(model_path, allow_unsigned=allow_unsigned)
    if fmt == "json":
        doc = {**head, "arrays": {n: _encode(a) for n, a in arrays.items()}}
        data = (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8")
    else:
        payload = {MANIFEST_ARRAY: np.frombuffer(json.dumps(head, allow_nan=False).encode("utf-8"), dtype=np.uint8),
                   **{n: np.asarray(a) for n, a in arrays.items()}}
        data = modelfile.npz_bytes(payload)
    write_bytes(output, data, force=force)
    return {"output": str(output), "format": fmt, "kind": head["kind"], "bytes": len(data),
            "arrays": {n: list(np.shape(a)) for n, a in arrays.items()}}


__all__ = ["FORMATS", "export_document", "export_model"]
