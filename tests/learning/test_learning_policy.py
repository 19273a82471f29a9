"""The Gibbs policy pi(a|s) ∝ exp(score_a / T): stability, temperature, seeded sampling."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.gibbs import GibbsPolicy, softmax
from interseg_cli.learning.synthetic import default_layout
from interseg_cli.learning.weights import Weights


def linear_weights(b: np.ndarray, D: int = 112) -> Weights:
    """Zero W, so the scores are exactly the biases ``b`` (5,)."""
    return Weights(PRIMITIVES, np.zeros((5, D)), b, np.zeros(D), np.ones(D), 1.0, "maxent", default_layout())


def test_probabilities_are_the_softmax_of_the_scores():
    pol = GibbsPolicy(linear_weights(np.array([0.0, 1.0, 2.0, 0.5, -1.0])))
    p = pol.probabilities(np.zeros(112))
    e = np.exp([0.0, 1.0, 2.0, 0.5, -1.0])
    np.testing.assert_allclose(p, e / e.sum())
    assert pol.greedy(np.zeros(112)) == 2


def test_huge_scores_stay_finite():
    p = softmax(np.array([1e4, 1e4 - 1.0, -1e4, 0.0, 5.0]))
    assert np.isfinite(p).all() and p.sum() == pytest.approx(1.0)
    assert p[0] == pytest.approx(1 / (1 + np.exp(-1.0)))


def test_temperature_flattens_and_sharpens():
    def pol(T: float) -> GibbsPolicy:
        return GibbsPolicy(linear_weights(np.array([0.0, 1.0, 2.0, 0.5, -1.0])), T)

    f = np.zeros(112)
    assert pol(1000.0).probabilities(f).max() < 0.21
    assert pol(0.01).probabilities(f)[2] > 0.999
    with pytest.raises(LearningError, match="temperature=0"):
        pol(0.0)


def test_seeded_sampling_follows_the_probabilities_and_repeats():
    pol = GibbsPolicy(linear_weights(np.log(np.array([0.1, 0.2, 0.4, 0.2, 0.1]))))
    f = np.zeros(112)
    draws = [pol.sample(f, np.random.default_rng(7)) for _ in range(3)]
    assert len(set(draws)) == 1  # same seed, same choice
    rng = np.random.default_rng(0)
    counts = np.bincount([pol.sample(f, rng) for _ in range(4000)], minlength=5) / 4000
    np.testing.assert_allclose(counts, [0.1, 0.2, 0.4, 0.2, 0.1], atol=0.03)


def test_choose_modes():
    pol = GibbsPolicy(linear_weights(np.array([0.0, 3.0, 0.0, 0.0, 0.0])))
    f = np.zeros(112)
    i, p = pol.choose(f, mode="greedy")
    assert i == 1 and p.shape == (5,)
    i, p = pol.choose(f, np.random.default_rng(1))
    assert 0 <= i < 5
    with pytest.raises(LearningError, match="needs a seeded numpy Generator"):
        pol.choose(f)
    with pytest.raises(LearningError, match="mode 'best'"):
        pol.choose(f, mode="best")


def test_features_go_through_the_standardisation():
    D = 112
    W = np.zeros((5, D))
    W[3, 0] = 1.0
    mean, std = np.zeros(D), np.ones(D)
    mean[0], std[0] = 10.0, 2.0
    pol = GibbsPolicy(Weights(PRIMITIVES, W, np.zeros(5), mean, std, 1.0, "maxent", default_layout()))
    f = np.zeros(D)
    f[0] = 30.0  # standardised: 10
    assert pol.greedy(f) == 3
    f[0] = 10.0  # standardised: 0 -> all tie -> first
    assert pol.greedy(f) == 0
