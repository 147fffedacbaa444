"""Step tables from arrays for the reversibility tests."""

from __future__ import annotations

import numpy as np

from revtool.core.steptable import Action, ActionSet, SourceFile, StepTable

FBLR = ActionSet(
    (Action("F", (0.016, 0.0)), Action("B", (-0.016, 0.0)), Action("L", (0.0, 0.5236)), Action("R", (0.0, -0.5236))),
    {"F": "B", "B": "F", "L": "R", "R": "L"},
)


def table(before, after, actions, *, episode=None, collision=None, aset: ActionSet = FBLR, scale: float = 1.0) -> StepTable:
    before = np.asarray(before, dtype=np.float64)
    after = np.asarray(after, dtype=np.float64)
    if before.ndim == 1:
        before, after = before[:, None], after[:, None]
    a = np.array([aset.index(x) if isinstance(x, str) else int(x) for x in actions], dtype=np.int64)
    n = len(a)
    return StepTable(
        state_before=before, state_after=after, action_id=a, action_vec=aset.vectors()[a] if n else np.zeros((0, 2)),
        collision=np.zeros(n, bool) if collision is None else collision, collision_known=np.ones(n, bool),
        t=np.arange(n), episode=np.zeros(n, np.int64) if episode is None else episode,
        channels=tuple(f"c{i}" for i in range(before.shape[1])), scale=scale, action_set=aset,
        sources=(SourceFile("test.mcap", "0" * 64, "mcap"),),
    )


def chain(states, actions, **kw) -> StepTable:
    """A table of one episode from N+1 boundary states."""
    s = np.asarray(states, dtype=np.float64)
    return table(s[:-1], s[1:], actions, **kw)
