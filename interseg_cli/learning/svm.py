"""The Katz et al. style baseline: a linear SVM per primitive on the same standardised features.

scikit-learn's LinearSVC (liblinear, L2-regularised squared hinge). Its margin w . x + b is what
the Gibbs policy scores with, so the svm weights file is interchangeable with the max-ent one;
P(good) for held-out log-loss is read as sigmoid(margin) (no Platt calibration: documented).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from interseg_cli.learning.errors import LearningError


def fit_linear_svm(
    X: np.ndarray, y: np.ndarray, C: float, *, seed: int = 0, max_iter: int = 20000
) -> tuple[np.ndarray, float, dict[str, Any]]:
    """Fit LinearSVC on ``X`` (N, D), ``y`` (N,) in {0, 1}; returns ``w`` (D,), ``b``, info.

    The intercept is effectively unpenalised (intercept_scaling 10 on standardised data)."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.svm import LinearSVC

    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y).ravel()
    if C <= 0:
        raise LearningError(f"svm C={C} must be > 0")
    if y.size == 0 or y.min() == y.max():
        raise LearningError("training data: both good and bad examples are needed")
    model = LinearSVC(
        C=C, dual="auto", intercept_scaling=10.0, max_iter=max_iter, random_state=seed, tol=1e-5
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        model.fit(X, y.astype(int))
    converged = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
    w = model.coef_[0].astype(np.float64)
    b = float(model.intercept_[0])
    return (
        w,
        b,
        {
            "converged": converged,
            "n_iter": int(np.max(model.n_iter_)),
            "nnz": int(np.count_nonzero(w)),
            "C": float(C),
        },
    )
