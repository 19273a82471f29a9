"""The L-BFGS-B split formulation against scikit-learn's liblinear L1 logistic regression."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.optimize import approx_fprime

from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.maxent import fit_l1_logistic, lambda_max, objective, predict_proba


def sparse_problem(seed: int = 0, n: int = 400, d: int = 112):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    X = (X - X.mean(0)) / X.std(0)  # the standardised space training works in
    w = np.zeros(d)
    support = np.sort(rng.choice(d, 5, replace=False))
    w[support] = rng.choice([-1, 1], 5) * rng.uniform(1.2, 2.0, 5)
    y = (rng.random(n) < 1 / (1 + np.exp(-(X @ w + 0.3)))).astype(float)
    return X, y, support


def liblinear(X, y, lam):
    """liblinear on C * sum(loss) + |w|_1 with C = 1/lam, i.e. the same objective / C.

    liblinear penalises the intercept (as a weight on a constant column of value
    intercept_scaling s, so the bias b costs |b| / s): s = 1000 makes that negligible, which is
    the fair comparison with our unpenalised bias."""
    from sklearn.linear_model import LogisticRegression

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = LogisticRegression(
            solver="liblinear", l1_ratio=1.0, C=1.0 / lam, intercept_scaling=1000.0, tol=1e-6, max_iter=100000
        ).fit(X, y)
    return m.coef_[0], float(m.intercept_[0])


@pytest.mark.parametrize("lam", [8.0, 25.0])
def test_matches_liblinear_objective_and_support(lam):
    X, y, support = sparse_problem()
    w, b, info = fit_l1_logistic(X, y, lam)
    ws, bs = liblinear(X, y, lam)
    ours, theirs = objective(X, y, w, b, lam), objective(X, y, ws, bs, lam)
    assert info["converged"]
    assert abs(ours - theirs) / theirs < 1e-4
    assert ours <= theirs * (1 + 1e-7)  # ours is at least as good an optimum
    np.testing.assert_array_equal(np.flatnonzero(w), np.flatnonzero(ws))
    np.testing.assert_allclose(w, ws, atol=2e-3)


def test_recovers_true_sparse_support():
    X, y, support = sparse_problem(seed=3)
    w, _, _ = fit_l1_logistic(X, y, 25.0)
    np.testing.assert_array_equal(np.flatnonzero(w), support)


def test_gradient_of_objective_matches_finite_differences():
    X, y, _ = sparse_problem(n=60, d=8)
    rng = np.random.default_rng(1)
    w, b = rng.normal(size=8), 0.2
    # where no weight is 0 the objective is smooth: check d/dw numerically against X^T r + lam*sign
    g_num = approx_fprime(w, lambda v: objective(X, y, v, b, 2.0), 1e-6)
    r = predict_proba(X, w, b) - y
    np.testing.assert_allclose(g_num, X.T @ r + 2.0 * np.sign(w), rtol=1e-4, atol=1e-4)


def test_lambda_max_gives_all_zero_weights_and_the_class_rate_bias():
    X, y, _ = sparse_problem(n=200, d=20)
    lm = lambda_max(X, y)
    w, b, _ = fit_l1_logistic(X, y, lm * 1.01)
    assert np.count_nonzero(w) == 0
    assert b == pytest.approx(np.log(y.mean() / (1 - y.mean())), abs=1e-5)
    w2, _, _ = fit_l1_logistic(X, y, lm * 0.8)
    assert np.count_nonzero(w2) > 0


def test_invariant_to_row_order_and_does_not_mutate_input():
    X, y, _ = sparse_problem(n=150, d=10)
    X0 = X.copy()
    w, b, _ = fit_l1_logistic(X, y, 3.0)
    p = np.random.default_rng(0).permutation(len(y))
    w2, b2, _ = fit_l1_logistic(X[p], y[p], 3.0)
    np.testing.assert_allclose(w, w2, atol=1e-5)
    assert b == pytest.approx(b2, abs=1e-5)
    np.testing.assert_array_equal(X, X0)


def test_warm_start_reaches_the_same_optimum():
    X, y, _ = sparse_problem(n=200, d=30)
    w, b, _ = fit_l1_logistic(X, y, 4.0)
    w1, b1, _ = fit_l1_logistic(X, y, 8.0)
    w2, b2, _ = fit_l1_logistic(X, y, 4.0, w0=w1, b0=b1)
    assert objective(X, y, w2, b2, 4.0) == pytest.approx(objective(X, y, w, b, 4.0), rel=1e-8)


def test_bad_inputs_are_learning_errors():
    X, y, _ = sparse_problem(n=20, d=6)
    with pytest.raises(LearningError, match="both good and bad"):
        fit_l1_logistic(X, np.ones(20), 1.0)
    with pytest.raises(LearningError, match="must be 0 .bad. or 1"):
        fit_l1_logistic(X, np.full(20, 2.0), 1.0)
    with pytest.raises(LearningError, match="labels"):
        fit_l1_logistic(X, y[:5], 1.0)
    with pytest.raises(LearningError, match="lambda=-1"):
        fit_l1_logistic(X, y, -1.0)
