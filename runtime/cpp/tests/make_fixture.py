"""Writes runtime/cpp/tests/data/tiny.json: a 2-channel reversibility model small enough to assess
by hand (runtime/cpp/tests/test_runtime.cpp), exported by revtool itself so the C++ checksum is
tested against Python's. Run: python runtime/cpp/tests/make_fixture.py (needs revtool)."""

import json
import tempfile
from pathlib import Path

import numpy as np

from revtool.app.export import export_model
from revtool.files import modelfile

here = Path(__file__).parent / "data"
s_init = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 3.0], [10.0, 10.0], [0.5, 0.0]])
s_final = s_init + np.array([[0.0, 1.0], [0.0, 2.0], [4.0, 0.0], [1.0, 0.0], [0.0, 0.5]])
manifest = {
    "algorithm": "hand-made fixture", "model_version": 1, "created_by": "make_fixture.py",
    "params": {"eps_orig": 2.5, "eps_rev": 1.2, "distance": "euclidean", "predictor": "faithful", "exact": False,
               "method": "fast", "power": 3.0, "k": 6, "weights": None},
    "predictor": "faithful", "distance": "euclidean", "power": 3.0,
    "thresholds": {"eps_orig": {"value": 2.5, "method": "given"}, "eps_rev": {"value": 1.2, "method": "given"}},
    "actions": {"actions": [{"name": "F", "vec": [0.1, 0.0]}, {"name": "B", "vec": [-0.1, 0.0]},
                            {"name": "S", "vec": [0.0, 0.0]}], "reverse": {"F": "B", "B": "F"}},
    "reverse_ids": [1, 0, -1], "channels": ["left", "right"], "scale": 1.0,
    "note": "caf\u00e9 \U0001F600 1e16", "numbers": [1e16, 1e15, 1e-05, 0.0001, 123.456, -0.0],
}
arrays = {"s_init": s_init, "s_interim": s_init, "s_final": s_final,
          "a_fwd": np.array([0, 0, 0, 0, 1], dtype=np.int64), "a_rev": np.array([1, 1, 1, 1, 0], dtype=np.int64),
          "step": np.arange(5, dtype=np.int64), "d_rev": np.sqrt(((s_final - s_init) ** 2).sum(axis=1)),
          "weights": np.ones(2)}
with tempfile.TemporaryDirectory() as tmp:
    path = modelfile.save(Path(tmp) / "tiny.rmodel", "reversibility", manifest, arrays)
    export_model(path, "json", here / "tiny.json", force=True)
doc = json.loads((here / "tiny.json").read_text())
print("wrote", here / "tiny.json", doc["sha256"])
