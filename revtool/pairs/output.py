"""The pair analysis' output folder: plots, ``pairs.csv``, ``summary.json``, ``reverse_pairs.json``.

:func:`identify_pairs_to_folder` is ``revtool identify-pairs`` after reading the logs and
before rendering: analyse, write the folder atomically, return the result and the ``--json``
summary.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.jsonable import dumps
from revtool.core.outputs import Outputs
from revtool.core.steptable import StepTable
from revtool.pairs.identify import identify_pairs
from revtool.pairs.params import PairParams, ProgressCallback
from revtool.pairs.plots import plot_pairs
from revtool.pairs.results import PairsResult


def identify_pairs_to_folder(
    table: StepTable,
    output: Path,
    params: PairParams | None = None,
    *,
    logs: Sequence[Path | str] = (),
    force: bool = False,
    on_progress: ProgressCallback | None = None,
) -> tuple[PairsResult, dict[str, Any]]:
    """Identify the pairs of ``table`` (read from ``logs``) and write ``output`` (a folder, atomically).

    The folder goes through :class:`revtool.core.outputs.Outputs` (marked as identify-pairs'
    own; never one of ``logs``; ``force`` replaces only an earlier identify-pairs folder).
    Returns the result and the summary that ``revtool identify-pairs --json`` prints.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # discrete actions F, B, L, R with a logged reverse table
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "pairs"
    >>> result, summary = identify_pairs_to_folder(table, out, logs=["k.mcap"])
    >>> summary["files"]
    ['fig4.7_single_actions.png', 'discrete_pairs.png', 'pairs.csv', 'reverse_pairs.json', 'summary.json']
    """
    outs = Outputs("identify-pairs", folders=[output], inputs=logs, force=force)
    source = ", ".join(str(p) for p in logs) or "log"
    result = identify_pairs(table, params, source=source, on_progress=on_progress)
    summary = dict(result.summary)
    summary["logs"] = [str(p) for p in logs]
    with outs:
        files = write_outputs(result, outs.folder(output), summary)
    summary["output"] = str(output)
    summary["files"] = files
    return result, summary


def write_outputs(result: PairsResult, folder: Path, summary: dict[str, Any]) -> list[str]:
    """Plots, pairs.csv, summary.json and reverse_pairs.json into ``folder``; returns file names.

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # discrete actions F, B, L, R with a logged reverse table
    >>> import tempfile, pathlib
    >>> from revtool.pairs import identify_pairs
    >>> write_outputs(identify_pairs(table), pathlib.Path(tempfile.mkdtemp()), {"mode": "discrete"})
    ['fig4.7_single_actions.png', 'discrete_pairs.png', 'pairs.csv', 'reverse_pairs.json', 'summary.json']
    """
    files = plot_pairs(result, folder)
    write_csv(result, folder / "pairs.csv")
    (folder / "reverse_pairs.json").write_text(json.dumps(result.reverse_pairs.to_dict(), indent=2) + "\n", encoding="utf-8")
    files += ["pairs.csv", "reverse_pairs.json", "summary.json"]
    (folder / "summary.json").write_text(dumps({**summary, "files": files}), encoding="utf-8")
    return files


def write_csv(result: PairsResult, path: Path) -> None:
    """``pairs.csv``: one row per analysed pair (the columns of :class:`~revtool.pairs.results.PairTable`).

    >>> from revtool.reversibility.synthetic import khepera_like
    >>> table = khepera_like(300, seed=1)  # discrete actions F, B, L, R with a logged reverse table
    >>> import tempfile, pathlib
    >>> from revtool.pairs import identify_pairs
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "pairs.csv"
    >>> write_csv(identify_pairs(table), path)
    >>> path.read_text().splitlines()[0]
    'step_p,step_q,episode,set,p_name,q_name,p_trans,p_rot,q_trans,q_rot,d_act,d_rev,informative,identified'
    """
    pt = result.pairs
    names = np.array(["TT", "RR", "RT-TR"], dtype=object)
    set_name = np.where(pt.set >= 0, names[np.clip(pt.set, 0, 2)], np.where(pt.set == -2, "discrete", "other"))
    cols = [
        pt.step.tolist(), (pt.step + 1).tolist(), pt.episode.tolist(), set_name.tolist(), pt.p_name.tolist(), pt.q_name.tolist(),
        [f"{v:.9g}" for v in pt.p[:, 0]], [f"{v:.9g}" for v in pt.p[:, 1]],
        [f"{v:.9g}" for v in pt.q[:, 0]], [f"{v:.9g}" for v in pt.q[:, 1]],
        [f"{v:.9g}" for v in pt.d_act], [f"{v:.9g}" for v in pt.d_rev],
        pt.informative.astype(int).tolist(), pt.identified.astype(int).tolist(),
    ]  # fmt: skip
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["step_p", "step_q", "episode", "set", "p_name", "q_name", "p_trans", "p_rot", "q_trans", "q_rot",
                    "d_act", "d_rev", "informative", "identified"])  # fmt: skip
        w.writerows(zip(*cols, strict=True))


__all__ = ["identify_pairs_to_folder", "write_csv", "write_outputs"]
