"""Automatic discrete actions for segmented steps (docs/logs.md; topic map ``[snap] actions = "auto"``,
the default for logs without an action set), derived after reading.

The reader (:func:`revtool.logs.read_steps`) segments a robot log into steps with measured
actions and marks them ``meta["snap_actions"] = "auto"``; :func:`with_auto_actions` gives
such a table its action set and reverse pairs (any other table is returned as it is), and
:func:`read_with_actions` is the two in one call, what ``learn``, ``evaluate``,
``identify-pairs`` and ``inspect`` use.

1. **Features**: each step's ``[m_trans, m_rot]`` divided per component by the component's
   95th-percentile magnitude (metres and radians are not commensurable).
2. **Clusters**: k-means (scikit-learn, ``n_init=4``, ``random_state=0``) for every
   ``k`` from 2 to ``min(K_MAX, steps // MIN_PER_CLUSTER)``; the number of clusters is the
   smallest ``k`` whose silhouette score is within ``SILHOUETTE_TOL`` (0.02) of the best,
   among the ``k`` whose every cluster holds at least ``MIN_PER_CLUSTER`` steps and
   ``MIN_SHARE`` (2 %) of them — an aborted action (a stall) stays with its action instead
   of becoming one (both computed on at most ``SAMPLE`` steps drawn with a fixed seed;
   every step then joins its nearest centre). Deterministic for a given log.
3. **Names** by direction and size of each cluster's mean action: ``F``/``B`` + metres for a
   translation, ``L``/``R`` + degrees for a rotation (a component counts when it is at
   least a third of the other, in the normalised units), both for an arc: ``F0.15``,
   ``B0.15``, ``L42``, ``R42``, ``FL0.3/45``.
4. **Reverse pairs** by the identify-pairs analysis of discrete actions
   (:func:`revtool.pairs.analyse_discrete`: the action ``q`` after ``p`` that best restores
   the state), reported per action with the reason when none is found. An action is never
   its own reverse unless it is the zero motion (a cluster mean below ``ZERO_MOTION`` in the
   normalised units): a log of left turns only has no reverse pairs, and its verdict says so.

The table keeps its measured ``action_vec``; it gains ``action_id`` and the action set
(vectors = the cluster means), and ``meta["auto_actions"]`` says what was found.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from revtool.core.errors import PairsError
from revtool.core.steptable import Action, ActionSet, StepTable
from revtool.pairs.discrete import analyse_discrete
from revtool.pairs.params import PairParams

if TYPE_CHECKING:
    from revtool.logs.topicmap import TopicMap

K_MAX = 8
MIN_PER_CLUSTER = 5
SAMPLE = 1000
N_INIT = 4
MIN_SHARE = 0.02
SILHOUETTE_TOL = 0.02
ZERO_MOTION = 0.05  # |m_trans| + |m_rot| in units of the 95th-percentile magnitudes: the zero motion (may be its own reverse)


def _features(vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    scale = np.quantile(np.abs(vec), 0.95, axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    return vec / scale, scale


def _name(centre: np.ndarray, norm: np.ndarray) -> str:
    t, r = float(centre[0]), float(centre[1])
    tn, rn = abs(float(norm[0])), abs(float(norm[1]))
    move = ("F" if t >= 0 else "B") + f"{abs(t):.2g}"
    turn = ("L" if r >= 0 else "R") + f"{abs(math.degrees(r)):.0f}"
    if tn >= 3 * rn:
        return move
    if rn >= 3 * tn:
        return turn
    return f"{move[0]}{turn[0]}{move[1:]}/{turn[1:]}"


def cluster(vec: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """``(ids, centres, report)`` for (N, 2) actions; ids -1 for all when too few steps.

    >>> vec = np.repeat([[0.15, 0.0], [-0.15, 0.0], [0.0, 0.7], [0.0, -0.7]], 10, axis=0)
    >>> ids, centres, report = cluster(vec + np.random.default_rng(0).normal(0, 0.003, vec.shape))
    >>> report["k"], sorted(_name(c, c / report["scale"]) for c in centres)
    (4, ['B0.15', 'F0.15', 'L40', 'R40'])
    """
    from sklearn.cluster import KMeans
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.metrics import silhouette_score
    from threadpoolctl import threadpool_limits

    n = len(vec)
    k_hi = min(K_MAX, n // MIN_PER_CLUSTER)
    report: dict[str, Any] = {"method": f"k-means on [m_trans, m_rot] / 95th-percentile magnitude, k = 2..{K_MAX}: "
                              f"the fewest clusters within {SILHOUETTE_TOL} of the best silhouette score, every "
                              f"cluster >= {MIN_PER_CLUSTER} steps and {MIN_SHARE:.0%} of them"}  # fmt: skip
    if k_hi < 2:
        report["reason"] = f"{n} step(s): too few to form an action set (needs {2 * MIN_PER_CLUSTER})"
        return np.full(n, -1, np.int64), np.zeros((0, 2)), report
    x, scale = _features(vec)
    rng = np.random.default_rng(0)
    sample = np.sort(rng.choice(n, SAMPLE, replace=False)) if n > SAMPLE else np.arange(n)
    xs = x[sample]
    distinct = len(np.unique(np.round(xs, 6), axis=0))
    if distinct < 2:
        report["reason"] = f"all {n} steps have the same action"
        return np.zeros(n, np.int64), vec[:1].copy(), report
    k_hi = min(k_hi, distinct)
    scores: dict[int, float] = {}
    fits: dict[int, Any] = {}
    # One thread: OpenMP's worker start-up costs more than these small fits (and spins on a busy machine).
    with threadpool_limits(limits=1), warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # fewer distinct points than k: the score says so
        for k in range(2, k_hi + 1):
            km = KMeans(n_clusters=k, n_init=N_INIT, random_state=0).fit(xs)
            if len(np.unique(km.labels_)) < 2:
                break
            scores[k] = float(silhouette_score(xs, km.labels_))
            fits[k] = km
    if not scores:
        report["reason"] = f"all {n} steps fall into one cluster"
        return np.zeros(n, np.int64), vec.mean(axis=0, keepdims=True), report
    # A k whose clusters each hold a real share of the steps (aborted actions are no action of
    # their own); then the fewest clusters within SILHOUETTE_TOL of the best score.
    least = max(MIN_PER_CLUSTER, MIN_SHARE * len(xs))
    eligible = [j for j in scores if np.bincount(fits[j].labels_, minlength=j).min() >= least] or [min(scores)]
    best = max(scores[j] for j in eligible)
    k = min(j for j in eligible if scores[j] >= best - SILHOUETTE_TOL)
    centres_n = fits[k].cluster_centers_
    d = ((x[:, None, :] - centres_n[None, :, :]) ** 2).sum(axis=2)
    ids = np.argmin(d, axis=1).astype(np.int64)
    centres = np.array([vec[ids == j].mean(axis=0) if (ids == j).any() else centres_n[j] * scale for j in range(k)])
    report.update({"k": k, "silhouette": {str(j): round(s, 4) for j, s in scores.items()}, "scale": scale.tolist()})
    return ids, centres, report


def auto_action_set(table: StepTable, *, source: str = "log") -> StepTable:
    """``table`` with automatic actions and reverse pairs (module docstring)."""
    vec = table.action_vec
    ids, centres, report = cluster(vec)
    if len(centres) == 0:
        return replace(table, meta={**table.meta, "auto_actions": report})
    x, scale = _features(vec)
    names = [_name(c, x[ids == j].mean(axis=0) if (ids == j).any() else np.zeros(2)) for j, c in enumerate(centres)]
    for j, nm in enumerate(names):  # the same rounded name twice: more digits
        if names.count(nm) > 1:
            names[j] = f"{nm}#{j}"
    order = sorted(range(len(names)), key=lambda j: names[j])
    remap = np.empty(len(names), np.int64)
    remap[order] = np.arange(len(names))
    ids = remap[ids]
    names = [names[j] for j in order]
    centres = centres[order]
    aset = ActionSet(tuple(Action(nm, (float(c[0]), float(c[1]))) for nm, c in zip(names, centres, strict=True)))
    counts = np.bincount(ids, minlength=len(names))
    report["actions"] = [{"name": nm, "vec": [float(c[0]), float(c[1])], "count": int(k)}
                         for nm, c, k in zip(names, centres, counts, strict=True)]  # fmt: skip
    out = replace(table, action_id=ids, action_set=aset)
    reverse: dict[str, str] = {}
    try:
        res = analyse_discrete(out, PairParams(), source=source)
        reverse = dict(res.reverse_pairs.reverse)
        report["unpaired"] = {nm: info.get("reason", "") for nm, info in res.summary["per_action"].items() if info.get("reverse") is None}
    except PairsError as err:
        report["unpaired"] = {nm: str(err).removeprefix(f"{source}: ") for nm in names}
    # A motion is not its own reverse (two left turns do not undo one): only the zero motion
    # may be paired with itself, whatever the state analysis found.
    norm = np.abs(centres / scale).sum(axis=1)
    for j, nm in enumerate(names):
        if reverse.get(nm) == nm and norm[j] >= ZERO_MOTION:
            del reverse[nm]
            report["unpaired"][nm] = (f"its best restorer is {nm} itself, but a motion is not its own reverse (doing {nm} "
                                      f"twice does not undo it): no step of the log moves back")  # fmt: skip
    report["reverse"] = reverse
    report["reverse_method"] = "identify-pairs analysis of discrete actions (revtool.pairs.analyse_discrete)"
    return replace(out, action_set=ActionSet(aset.actions, reverse), meta={**table.meta, "auto_actions": report})


def with_auto_actions(table: StepTable) -> StepTable:
    """``table`` with its automatic action set when the reader left it to be derived
    (segmented steps, ``meta["snap_actions"] == "auto"``); any other table unchanged.

    The source named in messages is the first log (``(+N more)`` for several).

    >>> import tempfile, pathlib, sim_logger
    >>> from revtool.logs import read_steps
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = sim_logger.run("scitos-box-v1", "pairs", 80, 3, d / "r.mcap", style="robot")
    >>> read = read_steps(d / "r.mcap")  # a robot-style log: /cmd_vel, /odom, /scan, no actions
    >>> read.action_set, read.meta["snap_actions"]
    (None, 'auto')
    >>> table = with_auto_actions(read)
    >>> table.action_set.names, dict(table.action_set.reverse)
    (('B0.17', 'F0.17', 'L39', 'R39'), {'F0.17': 'B0.17', 'R39': 'L39'})
    """
    if table.meta.get("source") != "segmented" or table.meta.get("snap_actions") != "auto":
        return table
    paths = [s.path for s in table.sources]
    source = paths[0] if len(paths) == 1 else f"{paths[0]} (+{len(paths) - 1} more)" if paths else "log"
    return auto_action_set(table, source=source)


def read_with_actions(paths: Sequence[Path | str] | Path | str, topic_map: TopicMap | None = None,
                      **read_opts: Any) -> StepTable:
    """:func:`revtool.logs.read_steps` (the same arguments), then :func:`with_auto_actions`.

    >>> import tempfile, pathlib, sim_logger
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "k.mcap"
    >>> _ = sim_logger.run("khepera-triangle-v1", "pairs", 20, 1, log)
    >>> read_with_actions(log).action_set.names  # a simulator log keeps its own action set
    ('F', 'B', 'L', 'R')
    """
    from revtool.logs import read_steps

    return with_auto_actions(read_steps(paths, topic_map, **read_opts))


__all__ = ["K_MAX", "MIN_PER_CLUSTER", "MIN_SHARE", "SAMPLE", "SILHOUETTE_TOL", "ZERO_MOTION", "auto_action_set", "cluster", "read_with_actions",
           "with_auto_actions"]
