"""Prequential (online) classifiers for the learned evaluation methods (docs/evaluate.md, issue 14).

The ``supervised`` ceiling and the ``reversibility-classifier`` both learn a
scikit-learn classifier over ``(state, action one-hot)`` and must stay online: the
prediction at step ``t`` may use only training samples that were *available* before
``t``. Refitting after every step would cost N fits, so the classifier is refitted on a
schedule: the steps are cut into blocks of ``refit_every`` steps; the block starting at
step ``t0`` is predicted by the classifier fitted on every sample with
``available_from <= t0`` (a sample available later inside the block is used from the next
block on — the schedule only ever delays what the classifier knows, never leaks the
future). Before a block has samples of both classes there is no prediction (``-1``,
score NaN).

:func:`refit_every` is the default schedule: every ``REFIT_STEPS`` steps, but at most
``MAX_REFITS`` fits over a log (so a 10⁵-step log is refitted every 5000 steps).

Pure functions over arrays; scikit-learn is imported where a classifier is built. Fits and
predictions run on one thread (threadpoolctl): scikit-learn's OpenMP threads made a fit
~80x slower in CPU time on the shared 2-core machine, and one thread keeps the bytes the
same in any process.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

REFIT_STEPS = 500
MAX_REFITS = 20
PROBABILITY_THRESHOLD = 0.5  # predict "collision" when the classifier's probability is above it


def refit_every(n_steps: int, refit_steps: int | None = None, max_refits: int | None = None) -> int:
    """Block length of the refit schedule for a log of ``n_steps`` steps (defaults:
    :data:`REFIT_STEPS`, :data:`MAX_REFITS`, read when called).

    >>> refit_every(3000), refit_every(100_000)
    (500, 5000)
    """
    steps = REFIT_STEPS if refit_steps is None else int(refit_steps)
    most = MAX_REFITS if max_refits is None else int(max_refits)
    return max(steps, -(-int(n_steps) // most), 1)


def features(states: np.ndarray, action_id: np.ndarray, n_actions: int) -> np.ndarray:
    """``(state, one-hot action)`` rows (action id -1: all zeros).

    >>> features(np.array([[1.0], [2.0]]), np.array([1, -1]), 2).tolist()
    [[1.0, 0.0, 1.0], [2.0, 0.0, 0.0]]
    """
    s = np.asarray(states, dtype=np.float64).reshape(len(action_id), -1)
    a = np.asarray(action_id, dtype=np.int64)
    onehot = np.zeros((len(a), max(int(n_actions), 0)))
    ok = (a >= 0) & (a < n_actions)
    onehot[np.flatnonzero(ok), a[ok]] = 1.0
    return np.concatenate([s, onehot], axis=1)


def gradient_boosting(seed: int) -> Any:
    """The classifier of both methods: scikit-learn's HistGradientBoostingClassifier (log
    loss, so its probabilities are those of a proper scoring rule), no early stopping (its
    validation split would make the fit depend on the sample count's parity), seeded."""
    from sklearn.ensemble import HistGradientBoostingClassifier

    return HistGradientBoostingClassifier(max_iter=100, early_stopping=False, random_state=seed)


def calibrated(seed: int, y: np.ndarray) -> Any:
    """:func:`gradient_boosting` with its probability calibrated (Platt scaling over 3 folds,
    scikit-learn's CalibratedClassifierCV) when each class has >= 3 samples, else uncalibrated."""
    from sklearn.calibration import CalibratedClassifierCV

    base = gradient_boosting(seed)
    if int(np.bincount(np.asarray(y, np.int64), minlength=2).min()) < 3:
        return base
    return CalibratedClassifierCV(base, method="sigmoid", cv=3)


def prequential_proba(x_train: np.ndarray, y_train: np.ndarray, available_from: np.ndarray, x_query: np.ndarray,
                      block: int, make: Callable[[int, np.ndarray], Any], seed: int = 0,
                      on_progress: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, int]:
    """P(class 1) for query row ``t`` from a classifier fitted on the samples with
    ``available_from <= `` the start of ``t``'s block (module docstring); NaN where the
    samples so far hold one class only. Returns ``(probabilities, number of fits)``.

    >>> x = np.array([[0.0], [1.0], [0.0], [1.0], [0.0], [1.0]])
    >>> y = np.array([0, 1, 0, 1, 0, 1])
    >>> from sklearn.linear_model import LogisticRegression
    >>> p, fits = prequential_proba(x, y, np.arange(6) + 1, x, 2, lambda seed, y: LogisticRegression())
    >>> bool(np.isnan(p[:2]).all()), fits, bool(p[3] > 0.5 > p[2])
    (True, 2, True)
    """
    import sklearn.ensemble  # noqa: F401  loads scikit-learn's OpenMP runtime, so that the limit below reaches it
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):  # OpenMP threads on a shared machine: far slower, and not reproducible
        return _prequential(x_train, y_train, available_from, x_query, block, make, seed, on_progress)


def _prequential(x_train: np.ndarray, y_train: np.ndarray, available_from: np.ndarray, x_query: np.ndarray,
                 block: int, make: Callable[[int, np.ndarray], Any], seed: int,
                 on_progress: Callable[[int, int], None] | None) -> tuple[np.ndarray, int]:
    n = len(x_query)
    out = np.full(n, np.nan)
    avail = np.asarray(available_from, dtype=np.int64)
    y = np.asarray(y_train, dtype=np.int64)
    fits = 0
    last_count = -1
    clf: Any = None
    for t0 in range(0, n, max(int(block), 1)):
        rows = np.flatnonzero(avail <= t0)
        if len(rows) != last_count:  # new samples since the last fit: refit
            last_count = len(rows)
            clf = None
            if len(np.unique(y[rows])) == 2:
                clf = make(seed, y[rows])
                clf.fit(x_train[rows], y[rows])
                fits += 1
        if clf is not None:
            t1 = min(n, t0 + block)
            out[t0:t1] = clf.predict_proba(x_query[t0:t1])[:, 1]
        if on_progress is not None:
            on_progress(min(n, t0 + block), n)
    return out, fits


def prediction_of(proba: np.ndarray, action_id: np.ndarray) -> np.ndarray:
    """int8 prediction: 1 where the probability is above :data:`PROBABILITY_THRESHOLD`, -1
    where there is none (NaN, or no action).

    >>> prediction_of(np.array([0.9, 0.1, np.nan, 0.7]), np.array([0, 0, 0, -1])).tolist()
    [1, 0, -1, -1]
    """
    p = np.asarray(proba, dtype=np.float64)
    pred = np.where(p > PROBABILITY_THRESHOLD, 1, 0).astype(np.int8)
    pred[np.isnan(p) | (np.asarray(action_id) < 0)] = -1
    return pred


__all__ = ["MAX_REFITS", "PROBABILITY_THRESHOLD", "REFIT_STEPS", "calibrated", "features", "gradient_boosting",
           "prediction_of", "prequential_proba", "refit_every"]
