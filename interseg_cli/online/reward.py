"""Observed reward from the change of a graph's adjacency spectral norm (paper Section V-C).

The paper writes ``J_obs = beta * J_exp / (||A_t+1|| - ||A_t||)``, which divides by zero exactly
when nothing changed (the stopping rule). Two readings (METHOD.md), both offered:

- ``guarded``: the paper's formula, no reward (None, so no update) when ``|delta| < eps``;
- ``bounded`` (default): ``beta * J_exp * (||A_t|| - ||A_t+1||) / ||A_t||``: bounded by
  ``|beta * J_exp|`` when edges are only removed, zero when nothing changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interseg_cli.online.config import RewardReading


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
    expected: float
    observed: float | None

    @property
    def delta(self) -> float:
        """``||A_t+1|| - ||A_t||`` (negative when edges were removed)."""
        return self.norm_after - self.norm_before

    @property
    def return_difference(self) -> float | None:
        """``dJ = J_obs - J_exp``, the regression target of the feature gradient (None: skip)."""
        return None if self.observed is None else self.observed - self.expected

    def as_dict(self) -> dict[str, float | str | None]:
        return {
            "reading": self.reading,
            "norm_before": self.norm_before,
            "norm_after": self.norm_after,
            "delta_norm": self.delta,
            "expected": self.expected,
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
) -> Reward:
    """Observed reward of one action given the expected reward ``J_exp = w_a . f`` and the
    spectral norms of the acted graph's adjacency before and after the action."""
    reading = RewardReading(reading)
    delta = norm_after - norm_before
    observed: float | None
    if reading is RewardReading.GUARDED:
        observed = None if abs(delta) < eps else beta * expected / delta
    else:
        if norm_before < eps:
            observed = 0.0  # an edgeless graph cannot lose edges
        else:
            observed = beta * expected * (norm_before - norm_after) / norm_before
    return Reward(reading.value, float(norm_before), float(norm_after), float(expected),
                  None if observed is None else float(observed))
