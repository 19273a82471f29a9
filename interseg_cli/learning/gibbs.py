"""The Gibbs (softmax) policy over primitives: pi(a | s) ∝ exp((w_a . f(s) + b_a) / T).

Section V of the paper writes argmax of the Gibbs distribution; METHOD.md keeps both readings:
``sample`` (default, seeded) and ``greedy``.
"""

from __future__ import annotations

import numpy as np

from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.weights import Weights

MODES = ("sample", "greedy")


def softmax(scores: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    """Numerically stable softmax of ``scores`` (A,) or (N, A) along the last axis.

    The largest score is subtracted before exponentiating, so finite scores of any magnitude give
    finite probabilities; scores of +inf share the whole mass equally, -inf get 0 (a row of only
    -inf is uniform). NaN scores raise LearningError."""
    s = np.asarray(scores, dtype=np.float64) / temperature
    if np.isnan(s).any():
        raise LearningError("policy scores contain NaN (non-finite features or weights)")
    top = s.max(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", over="ignore"):
        shifted = s - top
    shifted = np.where(np.isposinf(top), np.where(np.isposinf(s), 0.0, -np.inf), shifted)
    shifted = np.where(np.isneginf(top), 0.0, shifted)
    e = np.exp(shifted)
    return e / e.sum(axis=-1, keepdims=True)


class GibbsPolicy:
    """Choose a primitive from features at the max-degree vertex with the learned weights."""

    def __init__(self, weights: Weights, temperature: float = 1.0) -> None:
        if not temperature > 0:
            raise LearningError(f"policy temperature={temperature} must be > 0")
        self.weights = weights
        self.temperature = float(temperature)

    @property
    def primitives(self) -> tuple[str, ...]:
        return self.weights.primitives

    def probabilities(self, f: np.ndarray) -> np.ndarray:
        """pi(. | s) for raw features ``f`` (D,) -> (A,) (or (N, D) -> (N, A)), sums to 1."""
        return softmax(self.weights.scores(f), self.temperature)

    def sample(self, f: np.ndarray, rng: np.random.Generator) -> int:
        """Index of a primitive drawn from pi(. | s) with ``rng``."""
        return int(rng.choice(len(self.primitives), p=self.probabilities(f)))

    def greedy(self, f: np.ndarray) -> int:
        """Index of the most probable primitive (ties -> the first in PRIMITIVES order)."""
        return int(np.argmax(self.weights.scores(f)))

    def choose(
        self, f: np.ndarray, rng: np.random.Generator | None = None, mode: str = "sample"
    ) -> tuple[int, np.ndarray]:
        """(index, probabilities) by ``mode`` ("sample" needs ``rng``; "greedy" does not)."""
        probs = self.probabilities(f)
        if mode == "greedy":
            return int(np.argmax(probs)), probs
        if mode != "sample":
            raise LearningError(f"policy mode {mode!r} is not one of {', '.join(MODES)}")
        if rng is None:
            raise LearningError("policy mode 'sample' needs a seeded numpy Generator")
        return int(rng.choice(len(probs), p=probs)), probs
