"""Observed reward from the change of a graph's adjacency spectral norm (paper Section V-C).

The paper writes ``J_obs = beta * J_exp / (||A_t+1|| - ||A_t||)``, which divides by zero exactly
when nothing changed (the stopping rule). Two readings (METHOD.md), both offered:

- ``guarded``: the paper's formula on the magnitude of the change, ``beta * J_exp / |delta|``,
  no reward (None, so no update) when ``|delta| < eps``. The magnitude, because a successful
  action removes edges (delta < 0) and the signed formula would reward it negatively;
- ``bounded`` (default): ``beta * J_exp * (||A_t|| - ||A_t+1||) / ||A_t||``: bounded by
  ``|beta * J_exp|`` when edges are only removed, zero when nothing changed.

The return difference regressed by the feature gradient is ``dJ = J_obs(w + dw) - J_exp(w)``:
the observed return under the perturbed weights minus the expected return of the current ones
(the paper's "mean-subtracted reward return", a finite-difference with baseline).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interseg_cli.online.config import ExpectedReward, RewardReading


def expected_reward(score: float, kind: ExpectedReward | str = ExpectedReward.PROBABILITY) -> float:
    """J_exp of a primitive from its linear score ``w_a . z + b_a``: the score itself (the
    paper's ``W^T f``) or the logistic probability of success the max-ent learner models."""
    if ExpectedReward(kind) is ExpectedReward.SCORE:
        return float(score)
    return float(1.0 / (1.0 + np.exp(-score)))


def spectral_norm(adjacency: np.ndarray) -> float:
    """Largest singular value of a (V, V) adjacency matrix (0 for an empty or edgeless one)."""
    A = np.asarray(adjacency, dtype=np.float64)
    if A.size == 0 or not np.any(A):
        return 0.0
    return float(np.linalg.norm(A, ord=2))


@dataclass(frozen=True)
class Reward:
    """One step's rewards. ``observed`` is None when the guarded reading skips the update."""

    reading: str
    norm_before: float
    norm_after: float
    expected: float  # J_exp of the weights the return is measured with (perturbed)
    observed: float | None
    baseline: float | None = None  # J_exp of the current weights (defaults to ``expected``)

    @property
    def delta(self) -> float:
        """``||A_t+1|| - ||A_t||`` (negative when edges were removed)."""
        return self.norm_after - self.norm_before

    @property
    def return_difference(self) -> float | None:
        """``dJ = J_obs - J_exp(baseline)``, the feature gradient's regression target (None: skip)."""
        if self.observed is None:
            return None
        return self.observed - (self.expected if self.baseline is None else self.baseline)

    def as_dict(self) -> dict[str, float | str | None]:
        return {
            "reading": self.reading,
            "norm_before": self.norm_before,
            "norm_after": self.norm_after,
            "delta_norm": self.delta,
            "expected": self.expected,
            "baseline": self.expected if self.baseline is None else self.baseline,
            "observed": self.observed,
            "return_difference": self.return_difference,
        }


def observed_reward(
    expected: float,
    norm_before: float,
    norm_after: float,
    *,
    reading: RewardReading | str = RewardReading.BOUNDED,
    beta: float = 1.0,
    eps: float = 1e-6,
    baseline: float | None = None,
) -> Reward:
    """Observed reward of one action given the expected reward ``J_exp`` (of the perturbed
    weights) and the spectral norms of the acted graph's adjacency before and after the action;
    ``baseline``: J_exp of the unperturbed weights, subtracted in the return difference."""
    reading = RewardReading(reading)
    delta = norm_after - norm_before
    observed: float | None
    if reading is RewardReading.GUARDED:
        observed = None if abs(delta) < eps else beta * expected / abs(delta)
    else:
        if norm_before < eps:
            observed = 0.0  # an edgeless graph cannot lose edges
        else:
            observed = beta * expected * (norm_before - norm_after) / norm_before
    return Reward(
        reading.value,
        float(norm_before),
        float(norm_after),
        float(expected),
        None if observed is None else float(observed),
        None if baseline is None else float(baseline),
    )
