"""``identify_pairs``: the analysis a log calls for, continuous or discrete."""

from __future__ import annotations

from revtool.core.steptable import StepTable
from revtool.pairs.continuous import analyse_continuous
from revtool.pairs.discrete import analyse_discrete
from revtool.pairs.params import PairParams, ProgressCallback
from revtool.pairs.results import PairsResult
from revtool.pairs.steps import is_discrete


def identify_pairs(
    table: StepTable, params: PairParams | None = None, *, source: str = "log", on_progress: ProgressCallback | None = None
) -> PairsResult:
    """Run the analysis the log calls for (``params.mode``: auto, continuous or discrete).

    >>> import shutil, tempfile, pathlib, sim_logger
    >>> from revtool.logs import read_steps
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "room.mcap"
    >>> _ = sim_logger.run("scitos-room-v1", "continuous", 80, 1, log)  # 421-beam scans, continuous actions
    >>> table = read_steps([log])
    >>> result = identify_pairs(table)
    >>> result.mode, {name: s.n for name, s in result.sets.items()}
    ('continuous', {'TT': 21, 'RR': 24, 'RT-TR': 34})
    >>> shutil.rmtree(log.parent)
    """
    params = params or PairParams()
    params.validate()
    mode = params.mode
    if mode == "auto":
        mode = "discrete" if is_discrete(table) else "continuous"
    if mode == "discrete":
        return analyse_discrete(table, params, source=source)
    return analyse_continuous(table, params, source=source, on_progress=on_progress)


__all__ = ["identify_pairs"]
