"""The online estimators against known answers: linear rewards whose gradient is known."""

from __future__ import annotations

import numpy as np
import pytest
from online_fakes import FakeWeights

from interseg_cli.online.estimator import (
    Estimator,
    RunningMean,
    StepData,
    cosine,
    get_theta,
    label_direction,
    score_function,
    with_theta,
)

A, D = 5, 3


def softmax(s: np.ndarray) -> np.ndarray:
    e = np.exp(s - s.max())
    return e / e.sum()


def make(kind: str, **kw) -> Estimator:
    args = dict(alpha=0.0, ridge=1e-3, sigma=0.1, buffer_size=400, baseline_rate=0.1, temperature=1.0)
    args.update(kw)
    return Estimator(kind, A, D, **args)


def test_running_mean_is_the_baseline_of_the_same_return() -> None:
    m = RunningMean(0.5)
    assert m.difference(3.0) == 0.0  # the first return sets the mean
    m.add(3.0)
    assert m.difference(5.0) == pytest.approx(2.0)
    m.add(5.0)
    assert m.value == pytest.approx(4.0)


def test_score_function_matches_finite_differences() -> None:
    rng = np.random.default_rng(0)
    theta = rng.normal(size=(A, D + 1))
    z = np.append(rng.normal(size=D), 1.0)
    a = 2

    def logp(t: np.ndarray) -> float:
        return float(np.log(softmax(t @ z)[a]))

    num = np.zeros_like(theta)
    for i in range(A):
        for j in range(D + 1):
            e = np.zeros_like(theta)
            e[i, j] = 1e-6
            num[i, j] = (logp(theta + e) - logp(theta - e)) / 2e-6
    np.testing.assert_allclose(score_function(z, softmax(theta @ z), a, 1.0), num, atol=1e-6)
    # candidates scored by rows (the location x primitive action space): same rule per candidate
    Z = np.stack([z, z * 2, z * -1])
    rows = np.array([0, 3, 3])
    p = softmax(np.array([theta[r] @ Z[c] for c, r in enumerate(rows)]))
    psi = score_function(Z, p, 1, 1.0, rows=rows, n_actions=A)
    np.testing.assert_allclose(psi[3], (1 - p[1]) * Z[1] - p[2] * Z[2])
    np.testing.assert_allclose(psi[0], -p[0] * Z[0])
    assert not psi[1].any()


def test_pgpe_recovers_the_gradient_of_a_linear_return() -> None:
    """R(theta + dtheta) = g . (theta + dtheta) + noise: the regression over the acted
    perturbations (return minus the running mean of the same return) recovers g."""
    rng = np.random.default_rng(7)
    g = rng.normal(size=(A, D + 1))
    w = FakeWeights(rng.normal(size=(A, D)), rng.normal(size=A))
    est = make("pgpe")
    for _ in range(300):
        acting = est.acting_weights(w, rng)
        R = float((g * get_theta(acting)).sum() + 0.01 * rng.normal())
        est.update(w, StepData(np.zeros(D + 1), np.full(A, 0.2), 0, 0, R))
    assert cosine(est.gradient(), g) > 0.9


def test_natural_recovers_the_natural_gradient_of_a_linear_reward() -> None:
    """Reward r(s, a) = u_a . z_s (linear in the features): the regression of r - baseline on the
    score of the executed action converges to F^-1 grad J, the natural gradient, computed
    exactly here by enumerating the actions at each state."""
    rng = np.random.default_rng(3)
    states = np.concatenate([rng.normal(size=(20, D)), np.ones((20, 1))], axis=1)
    U = rng.normal(size=(A, D + 1))
    theta = 0.3 * rng.normal(size=(A, D + 1))
    w = FakeWeights(theta[:, :-1], theta[:, -1])
    est = make("natural", ridge=1e-2, buffer_size=3000, baseline_rate=0.02)
    for _ in range(3000):
        z = states[rng.integers(len(states))]
        p = softmax(theta @ z)
        a = int(rng.choice(A, p=p))
        est.update(w, StepData(z, p, a, a, float(U[a] @ z + 0.05 * rng.normal())))
    grad = np.zeros(A * (D + 1))
    F = np.zeros((A * (D + 1),) * 2)
    for z in states:
        p = softmax(theta @ z)
        for a in range(A):
            psi = score_function(z, p, a, 1.0).ravel()
            grad += p[a] * (U[a] @ z) * psi / len(states)
            F += p[a] * np.outer(psi, psi) / len(states)
    natural = np.linalg.pinv(F, rcond=1e-8) @ grad
    assert cosine(est.gradient(), natural) > 0.9
    assert cosine(est.gradient(), grad) > 0.5  # an ascent direction of J itself


def test_natural_step_raises_the_expected_reward() -> None:
    rng = np.random.default_rng(4)
    z = np.array([0.5, -1.0, 2.0, 1.0])
    r = np.array([0.0, 1.0, 0.0, 0.2, 0.0])  # primitive 1 is the good one
    w = FakeWeights(np.zeros((A, D)), np.zeros(A))
    est = make("natural", alpha=0.2, buffer_size=32)
    J0 = float(softmax(get_theta(w) @ z) @ r)
    for _ in range(60):
        p = softmax(get_theta(w) @ z)
        a = int(rng.choice(A, p=p))
        w = est.update(w, StepData(z, p, a, a, float(r[a]))).weights
    assert float(softmax(get_theta(w) @ z) @ r) > J0 + 0.3


def test_paper_moves_only_the_executed_row_and_ignores_the_outcome() -> None:
    rng = np.random.default_rng(5)
    w = FakeWeights(rng.normal(size=(A, D)), rng.normal(size=A))
    est = make("paper", alpha=0.1)
    dw = est.after_decision(np.random.default_rng(50))
    assert dw.shape == (D,)
    up = est.update(
        w, StepData(np.zeros(D + 1), np.full(A, 0.2), 2, 2, observed_return=123.0, paper_difference=0.4)
    )
    moved = np.flatnonzero(np.abs(up.delta).sum(axis=1))
    assert list(moved) == [2] and not up.delta[:, -1].any()
    # the paper's regression target is its own dJ: the observed return does not enter
    est2 = make("paper", alpha=0.1)
    est2.after_decision(np.random.default_rng(50))
    up2 = est2.update(
        w, StepData(np.zeros(D + 1), np.full(A, 0.2), 2, 2, observed_return=-9.0, paper_difference=0.4)
    )
    np.testing.assert_array_equal(up.delta, up2.delta)


def test_estimator_state_round_trip() -> None:
    rng = np.random.default_rng(6)
    w = FakeWeights(rng.normal(size=(A, D)))
    est = make("natural", alpha=0.1)
    for k in range(5):
        z = np.append(rng.normal(size=D), 1.0)
        est.update(w, StepData(z, softmax(get_theta(w) @ z), k % A, k % A, float(k)))
    other = make("natural", alpha=0.1)
    other.load_state(est.state())
    np.testing.assert_allclose(other.gradient(), est.gradient())
    assert other.baseline.value == est.baseline.value
    from interseg_cli.online.errors import OnlineError

    with pytest.raises(OnlineError, match="does not fit"):
        make("pgpe").load_state(est.state())


def test_label_direction_and_theta_round_trip() -> None:
    z = np.array([1.0, 0.0, 0.0, 1.0])
    p = np.full(A, 0.2)
    good = label_direction(z, p, 1, 1, 1.0)
    bad = label_direction(z, p, 1, 0, 1.0)
    np.testing.assert_allclose(good, -bad)
    assert good[1, 0] > 0 and good[0, 0] < 0
    w = FakeWeights(np.arange(A * D, dtype=float).reshape(A, D), np.arange(A, dtype=float))
    t = get_theta(w)
    assert t.shape == (A, D + 1)
    np.testing.assert_array_equal(get_theta(with_theta(w, t)), t)


def test_expected_label_direction_is_the_gradient_of_the_expected_label() -> None:
    rng = np.random.default_rng(8)
    Z = np.concatenate([rng.normal(size=(6, D)), np.ones((6, 1))], axis=1)
    rows = np.array([0, 1, 1, 2, 3, 4])
    y = np.array([1.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    theta = rng.normal(size=(A, D + 1))

    def expected(t: np.ndarray) -> float:
        p = softmax(np.array([t[r] @ Z[c] for c, r in enumerate(rows)]))
        return float(p @ y)

    p = softmax(np.array([theta[r] @ Z[c] for c, r in enumerate(rows)]))
    from interseg_cli.online.estimator import expected_label_direction

    d = expected_label_direction(Z, p, y, 1.0, rows=rows, n_actions=A)
    num = np.zeros_like(theta)
    for i in range(A):
        for j in range(D + 1):
            e = np.zeros_like(theta)
            e[i, j] = 1e-6
            num[i, j] = (expected(theta + e) - expected(theta - e)) / 2e-6
    np.testing.assert_allclose(d, num, atol=1e-6)


def test_outcome_critic_recovers_a_linear_return_under_a_greedy_policy() -> None:
    """R(s, c) = u_{a(c)} . z_c + noise with the action chosen greedily (no sampling at all):
    the critic's per-primitive ridge regression recovers u, and the acting weights are the
    offline ones plus critic_gain times it."""
    rng = np.random.default_rng(11)
    U = rng.normal(size=(A, D + 1))
    theta0 = rng.normal(size=(A, D + 1))
    w = FakeWeights(theta0[:, :-1], theta0[:, -1])
    est = make("outcome", critic_ridge=1e-2, critic_gain=2.0, baseline_rate=1e-9)
    for _ in range(400):
        z = np.concatenate([rng.normal(size=(6, D)), np.ones((6, 1))], axis=1)
        rows = rng.integers(A, size=6)
        k = int(np.argmax(np.einsum("cd,cd->c", z, get_theta(w)[rows])))  # greedy
        R = float(U[rows[k]] @ z[k] + 0.05 * rng.normal())
        w = est.update(w, StepData(z, np.full(6, 1 / 6), k, int(rows[k]), R, rows=rows)).weights
    for a in range(A):
        if any(r == a for r, _, _ in est._critic):
            assert cosine(est.critic(a)[:-1], U[a, :-1]) > 0.99
    np.testing.assert_allclose(get_theta(w), theta0 + 2.0 * np.stack([est.critic(a) for a in range(A)]))


def test_outcome_state_round_trip_resumes_the_same_critic() -> None:
    rng = np.random.default_rng(12)
    w = FakeWeights(np.zeros((A, D)), np.zeros(A))
    est = make("outcome")
    for k in range(12):
        z = np.append(rng.normal(size=D), 1.0)
        w = est.update(w, StepData(z, np.full(A, 0.2), k % A, k % A, float(rng.random()))).weights
    other = make("outcome")
    other.load_state(est.state())
    z = np.append(rng.normal(size=D), 1.0)
    a = est.update(w, StepData(z, np.full(A, 0.2), 1, 1, 0.7))
    b = other.update(w, StepData(z, np.full(A, 0.2), 1, 1, 0.7))
    np.testing.assert_array_equal(a.delta, b.delta)
    assert a.info["rows"] == b.info["rows"] == 13
