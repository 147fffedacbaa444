"""``temporal-order``: a precedence estimator after Grinsztajn et al. 2021 (RAE/RAC), self-supervised.

"There Is No Turning Back" (NeurIPS 2021) learns which of two observations of the same
trajectory came first; pairs that are always seen in one order are separated by an
irreversible sequence. Here, with scikit-learn only (no deep-learning framework):

1. **precedence classifier** φ(x, y) — a gradient-boosted classifier
   (``HistGradientBoostingClassifier``) over ``(x, y, y − x)``, trained on pairs drawn from
   windows of the same run (``WINDOW`` steps at most apart, never across an episode
   boundary): ``x = state_before[i]``, ``y = state_after[i + k − 1]`` for ``1 ≤ k ≤ WINDOW``,
   each pair in both orders (label 1: x came first, 0: swapped), so the classes are balanced;
2. **a transition's irreversibility** (their RAE) — ``φ(s_t, s'_t)``: the confidence that the
   end state of step ``t`` follows its start state (0.5: no direction, 1: always this way);
3. **prediction before acting** (their RAC) — a second model ψ(s, a)
   (``HistGradientBoostingRegressor`` over the state and the action's one-hot code, or its
   command vector for continuous actions) distilled from the observed transitions: it
   regresses ``φ(s_t, s'_t)`` on ``(s_t, a_t)``. The score of step ``t`` is ``ψ(s_t, a_t)``;
   the prediction is "collision" (irreversible) when ``ψ > BETA`` (RAC rejects such actions).

Online: at step ``t`` both models were fitted only on steps before ``t``: the first fit at
``MIN_STEPS`` steps (before it: no prediction), then a refit whenever the past has grown by
``REFIT_GROWTH`` (×1.5) since the last fit — about log₁.₅(N / MIN_STEPS) fits, each on at
most ``MAX_PAIRS`` pairs, so a 10⁵-step log costs a bounded number of fits. Pre-loaded
(``context.train``): the models are fitted on the training logs before step 0, and every
refit uses the training logs plus the evaluated steps before ``t``.

What differs from the paper: gradient boosting instead of a neural network, and no siamese
structure (φ sees both orders of every pair instead); ψ is fitted on the logged transitions
of a fixed exploration policy (the paper trains it alongside the agent); states with more
than ``MAX_FEATURES`` channels (421-beam scans) are pooled to that many contiguous groups by
their minimum (a range sensor's nearest obstacle in that sector) to keep the fits fast;
``BETA`` is fixed (the paper treats β as a hyper-parameter). It never reads the collision
flag. Evaluation-only: no ``learn``/``export``/runtime form (the runtime is numpy-only and
has no gradient-boosted trees).

>>> from revtool.reversibility.synthetic import khepera_like
>>> table = khepera_like(300, seed=1)
>>> out = run(table, MethodContext())
>>> out.value_name, int((out.prediction == -1).sum()) == MIN_STEPS
('psi', True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from revtool.core.steptable import StepTable
from revtool.evaluation.prequential import features
from revtool.evaluation.registry import Method, MethodContext, MethodOutput, register

WINDOW = 10  # pairs at most this many steps apart (a "window of the same run")
PAIRS_PER_STEP = 4  # pairs drawn per logged step at each fit (each used in both orders) ...
MAX_PAIRS = 6_000  # ... up to this many
MIN_STEPS = 100  # the first fit; no prediction before it (without pre-loaded experience)
REFIT_GROWTH = 1.5  # refit when the past is this many times the last fit's
BETA = 0.6  # RAC's threshold: ψ(s, a) > BETA -> "collision" (irreversible)
MAX_FEATURES = 32  # more channels than this are pooled (minimum over contiguous groups)
MAX_ITER = 50  # boosting iterations of both models ...
MIN_LEAF = 40  # ... and their smallest leaf (smooth estimates from a few thousand steps)


@dataclass(frozen=True)
class _Steps:
    """The arrays the estimator reads (pooled states, action codes, run segments); never ``collision``."""

    before: np.ndarray  # (n, F)
    after: np.ndarray  # (n, F)
    action: np.ndarray  # (n, A): one-hot action or command vector
    run_end: np.ndarray  # (n,) one past the last step of the step's run


def _pool(states: np.ndarray, features: int = MAX_FEATURES) -> np.ndarray:
    """States with at most ``features`` channels: contiguous groups pooled by their minimum.

    >>> _pool(np.array([[1.0, 2.0, 3.0, 0.5]]), 2).tolist()
    [[1.0, 0.5]]
    """
    s = np.asarray(states, np.float64)
    if s.shape[1] <= features:
        return s
    edges = np.linspace(0, s.shape[1], features + 1).round().astype(int)
    return np.minimum.reduceat(s, edges[:-1], axis=1)


def _run_end(episode: np.ndarray) -> np.ndarray:
    """For every step, one past the last step of its run (a run: consecutive steps of one episode).

    >>> _run_end(np.array([0, 0, 1, 1, 1, 0])).tolist()
    [2, 2, 5, 5, 5, 6]
    """
    n = len(episode)
    starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
    ends = np.r_[starts[1:], n]
    return np.repeat(ends, np.diff(np.r_[starts, n]))


def _steps(table: StepTable, n_actions: int) -> _Steps:
    if table.action_set is not None and n_actions:
        action = features(np.empty((len(table), 0)), table.action_id, n_actions)  # one-hot (id -1: zeros)
    else:
        action = np.asarray(table.action_vec, np.float64).reshape(len(table), -1)
    return _Steps(_pool(table.state_before), _pool(table.state_after), action, _run_end(np.asarray(table.episode)))


def _join(parts: list[_Steps]) -> _Steps:
    offsets = np.cumsum([0] + [len(p.before) for p in parts[:-1]])
    return _Steps(np.concatenate([p.before for p in parts]), np.concatenate([p.after for p in parts]),
                  np.concatenate([p.action for p in parts]),
                  np.concatenate([p.run_end + o for p, o in zip(parts, offsets, strict=True)]))


def _pair_features(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.concatenate([x, y, y - x], axis=1)


def _fit(steps: _Steps, n: int, seed: int) -> tuple[Any, Any]:
    """φ and ψ fitted on the first ``n`` steps of ``steps`` (only those; all run ends clipped to ``n``)."""
    from sklearn.ensemble import HistGradientBoostingClassifier, HistGradientBoostingRegressor

    rng = np.random.default_rng(seed)
    run_end = np.minimum(steps.run_end[:n], n)
    k_max = np.minimum(WINDOW, run_end - np.arange(n))  # >= 1
    m = min(MAX_PAIRS, PAIRS_PER_STEP * n)
    i = rng.integers(0, n, m)
    k = 1 + (rng.random(m) * k_max[i]).astype(np.int64)
    x, y = steps.before[i], steps.after[i + k - 1]
    features = np.concatenate([_pair_features(x, y), _pair_features(y, x)])
    labels = np.r_[np.ones(m, np.int8), np.zeros(m, np.int8)]
    phi = HistGradientBoostingClassifier(max_iter=MAX_ITER, min_samples_leaf=MIN_LEAF, early_stopping=False,
                                         random_state=seed)
    phi.fit(features, labels)
    target = phi.predict_proba(_pair_features(steps.before[:n], steps.after[:n]))[:, 1]
    psi = HistGradientBoostingRegressor(max_iter=MAX_ITER, min_samples_leaf=MIN_LEAF, early_stopping=False,
                                        random_state=seed)
    psi.fit(np.concatenate([steps.before[:n], steps.action[:n]], axis=1), target)
    return phi, psi


def run(table: StepTable, context: MethodContext) -> MethodOutput:
    import sklearn.ensemble  # noqa: F401  loads OpenMP first, so that the limit below applies to it
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # one thread: OpenMP's waiting threads cost ~20x CPU on a shared, loaded machine
        return _run(table, context)


def _run(table: StepTable, context: MethodContext) -> MethodOutput:
    n = len(table)
    n_actions = len(table.action_set.actions) if table.action_set is not None else 0
    own = _steps(table, n_actions)
    prior = _steps(context.train, n_actions) if context.train is not None and len(context.train) else None
    data = _join([prior, own]) if prior is not None else own
    n_prior = len(prior.before) if prior is not None else 0
    # fit points: t = first step predicted by the fit (the fit sees the n_prior + t steps before it)
    fits: list[int] = []
    t = 0 if n_prior >= MIN_STEPS else MIN_STEPS - n_prior
    while t < n:
        fits.append(t)
        t = max(t + 1, int(np.ceil(REFIT_GROWTH * (n_prior + t))) - n_prior)
    score = np.full(n, np.nan)
    phi_step = np.full(n, np.nan)  # φ(s_t, s'_t) after the step (RAE), with the model of that step
    query = np.concatenate([own.before, own.action], axis=1)
    for j, start in enumerate(fits):
        stop = fits[j + 1] if j + 1 < len(fits) else n
        phi, psi = _fit(data, n_prior + start, context.seed + j)
        score[start:stop] = np.clip(psi.predict(query[start:stop]), 0.0, 1.0)
        phi_step[start:stop] = phi.predict_proba(_pair_features(own.before[start:stop], own.after[start:stop]))[:, 1]
        if context.on_progress is not None:
            context.on_progress(stop, n)
    prediction = np.where(np.isnan(score), -1, (score > BETA).astype(np.int8)).astype(np.int8)
    info = {"window": WINDOW, "beta": BETA, "fits": len(fits), "first_fit_step": fits[0] if fits else None,
            "preloaded_steps": n_prior, "features": int(own.before.shape[1]),
            "mean_phi_transition": float(np.nanmean(phi_step)) if np.isfinite(phi_step).any() else None}
    return MethodOutput(prediction, score, "psi", score, info)


METHOD = register(Method("temporal-order", "temporal order (precedence, Grinsztajn et al. 2021 RAC)", "tab:pink",
                         uses_labels=False, run=run, default=False))
