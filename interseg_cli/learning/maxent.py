"""The paper's max-ent learner: L1-regularised logistic regression minimised with L-BFGS.

Objective (Section IV-B, sign corrected, labels t in {0, 1} i.e. y = 2t - 1 in {-1, 1}):

    J(w, b) = sum_i log(1 + exp(-y_i (w . x_i + b))) + lam * ||w||_1

The bias is not penalised. ||w||_1 is not differentiable, so it is made exact for L-BFGS-B by
splitting w = u - v with u, v >= 0 and minimising loss(u - v, b) + lam * sum(u + v): at the
optimum at most one of u_j, v_j is non-zero and weights that should be zero sit exactly on a bound.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit
from threadpoolctl import threadpool_limits

from interseg_cli.learning.errors import LearningError


def _check(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64).ravel()
    if X.ndim != 2 or X.shape[0] != y.shape[0]:
        raise LearningError(f"training data: X has shape {X.shape} but y has {y.shape[0]} labels")
    if not np.all((y == 0) | (y == 1)):
        raise LearningError("training data: labels must be 0 (bad) or 1 (good)")
    return X, y


def objective(X: np.ndarray, y: np.ndarray, w: np.ndarray, b: float, lam: float) -> float:
    """J(w, b) above for ``X`` (N, D), ``y`` (N,) in {0, 1}, ``w`` (D,), scalar ``b``."""
    X, y = _check(X, y)
    z = X @ np.asarray(w, dtype=np.float64) + float(b)
    return float(np.sum(np.logaddexp(0.0, z) - y * z) + lam * np.abs(w).sum())


def lambda_max(X: np.ndarray, y: np.ndarray) -> float:
    """Smallest lam for which w = 0 is optimal (bias fitted): ||X^T (y - mean(y))||_inf."""
    X, y = _check(X, y)
    if X.shape[0] == 0:
        return 0.0
    return float(np.abs(X.T @ (y - y.mean())).max(initial=0.0))


def fit_l1_logistic(
    X: np.ndarray,
    y: np.ndarray,
    lam: float,
    *,
    max_iter: int = 15000,
    tol: float = 1e-9,
    w0: np.ndarray | None = None,
    b0: float | None = None,
) -> tuple[np.ndarray, float, dict[str, Any]]:
    """Minimise J(w, b) with L-BFGS-B on the split formulation.

    ``X`` (N, D) float, ``y`` (N,) in {0, 1}, ``lam`` >= 0; ``w0``/``b0`` warm-start (regularisation
    paths). Returns ``w`` (D,), ``b`` and ``info`` (objective, n_iter, converged, message, nnz).
    Both classes must be present (otherwise the bias diverges); callers handle that case.
    """
    X, y = _check(X, y)
    if lam < 0:
        raise LearningError(f"lambda={lam} must be >= 0")
    n, D = X.shape
    if n == 0 or y.min() == y.max():
        raise LearningError("training data: both good and bad examples are needed")
    if w0 is None:
        w0 = np.zeros(D)
    p = y.mean()
    if b0 is None:
        b0 = float(np.log(p / (1.0 - p)))
    x0 = np.concatenate([np.maximum(w0, 0.0), np.maximum(-w0, 0.0), [b0]])

    def fun(params: np.ndarray) -> tuple[float, np.ndarray]:
        u, v, b = params[:D], params[D : 2 * D], params[2 * D]
        z = X @ (u - v) + b
        r = expit(z) - y  # d loss / d z
        gw = X.T @ r
        f = np.sum(np.logaddexp(0.0, z) - y * z) + lam * (u.sum() + v.sum())
        return float(f), np.concatenate([gw + lam, -gw + lam, [r.sum()]])

    bounds = [(0.0, None)] * (2 * D) + [(None, None)]
    # Small matrices: threaded BLAS only adds contention (measured 50x slower on a busy 2-core box).
    with threadpool_limits(1, user_api="blas"):
        res = minimize(
            fun,
            x0,
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={
                "maxiter": max_iter,
                "maxfun": 2 * max_iter,
                "ftol": tol * 1e-3,
                "gtol": tol,
                "maxcor": 20,
            },
        )
    u, v, b = res.x[:D], res.x[D : 2 * D], float(res.x[2 * D])
    w = u - v
    info = {
        "objective": float(res.fun),
        "n_iter": int(res.nit),
        "converged": bool(res.success),
        "message": str(res.message),
        "nnz": int(np.count_nonzero(w)),
    }
    return w, b, info


def predict_proba(X: np.ndarray, w: np.ndarray, b: float) -> np.ndarray:
    """P(good | x) = sigmoid(w . x + b) for ``X`` (N, D) -> (N,)."""
    return expit(np.asarray(X, dtype=np.float64) @ w + b)
