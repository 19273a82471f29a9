"""Held-out evaluation: seeded stratified k-fold splits and the metrics the tables report.

Held-out predictions are pooled out-of-fold predictions (every example is predicted by the model
that did not see it), so AUC is defined even when a single fold holds one class only.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.stats import rankdata

Fitter = Callable[[np.ndarray, np.ndarray], Callable[[np.ndarray], np.ndarray]]
"""fit(X, y) -> predict(X) returning P(good) (N,) in [0, 1]."""


def stratified_folds(y: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Fold id (N,) in [0, k) per example, each class spread evenly over the folds (seeded)."""
    y = np.asarray(y)
    folds = np.empty(y.shape[0], dtype=np.int64)
    offset = 0
    for cls in np.unique(y):
        idx = rng.permutation(np.flatnonzero(y == cls))
        folds[idx] = (np.arange(idx.size) + offset) % k
        offset += idx.size
    return folds


def group_folds(groups: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Fold id (N,) in [0, k) per example such that all examples of one group (e.g. one
    episode) share a fold; groups are dealt to folds in a seeded random order."""
    groups = np.asarray(groups)
    uniq, inverse = np.unique(groups, return_inverse=True)
    order = rng.permutation(len(uniq))
    fold_of = np.empty(len(uniq), dtype=np.int64)
    fold_of[order] = np.arange(len(uniq)) % max(1, k)
    return fold_of[inverse.reshape(-1)]


def usable_folds(y: np.ndarray, k: int) -> int:
    """k limited by the minority class count (0 when held-out evaluation is impossible)."""
    y = np.asarray(y)
    if y.size == 0:
        return 0
    minority = min(int((y == 1).sum()), int((y == 0).sum()))
    return min(k, minority) if minority >= 2 else 0


def out_of_fold(X: np.ndarray, y: np.ndarray, fit: Fitter, folds: np.ndarray) -> np.ndarray:
    """P(good) (N,) of every example from the model trained on the other folds.

    A training split left with one class predicts its class rate (the neutral model)."""
    p = np.empty(y.shape[0], dtype=np.float64)
    for f in np.unique(folds):
        test, train = folds == f, folds != f
        ytr = y[train]
        if ytr.min() == ytr.max():
            p[test] = float(ytr.mean())
        else:
            p[test] = fit(X[train], ytr)(X[test])
    return p


def auc(y: np.ndarray, score: np.ndarray) -> float:
    """ROC AUC (Mann-Whitney, ties count half); NaN when a class is absent."""
    y = np.asarray(y).astype(bool)
    n1, n0 = int(y.sum()), int((~y).sum())
    if n1 == 0 or n0 == 0:
        return float("nan")
    r = rankdata(score)
    return float((r[y].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def log_loss(y: np.ndarray, p: np.ndarray, eps: float = 1e-12) -> float:
    """Mean binary cross-entropy of P(good) ``p`` against ``y`` in {0, 1}."""
    y = np.asarray(y, dtype=np.float64)
    p = np.clip(np.asarray(p, dtype=np.float64), eps, 1 - eps)
    if y.size == 0:
        return float("nan")
    return float(-np.mean(y * np.log(p) + (1 - y) * np.log(1 - p)))


def accuracy(y: np.ndarray, p: np.ndarray) -> float:
    """Share of examples where (p >= 0.5) equals the label."""
    y = np.asarray(y)
    if y.size == 0:
        return float("nan")
    return float(np.mean((np.asarray(p) >= 0.5) == (y == 1)))


def metrics(y: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """accuracy, auc, log_loss of held-out probabilities."""
    return {"accuracy": accuracy(y, p), "auc": auc(y, p), "log_loss": log_loss(y, p)}


def lambda_grid(lam_max: float, n: int, min_ratio: float) -> np.ndarray:
    """``n`` values log-spaced from ``lam_max`` down to ``min_ratio * lam_max`` (descending)."""
    lam_max = max(lam_max, 1e-6)
    return np.geomspace(lam_max, lam_max * min_ratio, n)
