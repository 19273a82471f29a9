"""Feature-gradient update of one primitive's weights (paper Section V-C).

``w <- w + alpha * grad`` with ``grad = (dW^T dW + ridge I)^-1 dW^T dJ``: a finite-difference
policy-gradient estimate from a buffer of weight perturbations ``dW`` (rows, (N, D)) and the
matching return differences ``dJ`` (N,). The ridge keeps the solve defined while the buffer holds
fewer rows than the weight dimension (the usual case within one episode). Exploration: the chosen
action's weights are perturbed by ``dw ~ N(0, sigma^2 I)`` before its return is measured.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from interseg_cli.online.errors import OnlineError


def regression_gradient(dW: np.ndarray, dJ: np.ndarray, ridge: float) -> np.ndarray:
    """(D,) ridge solution of ``dW @ g ~= dJ``; ``dW`` (N, D), ``dJ`` (N,).

    Solved in the N-dimensional dual form when N < D (same answer, cheaper:
    ``(dW^T dW + rI)^-1 dW^T = dW^T (dW dW^T + rI)^-1``).
    """
    dW = np.asarray(dW, dtype=np.float64)
    dJ = np.asarray(dJ, dtype=np.float64).reshape(-1)
    if dW.ndim != 2 or dW.shape[0] != dJ.shape[0]:
        raise OnlineError(f"feature gradient: dW {dW.shape} and dJ {dJ.shape} do not match")
    n, d = dW.shape
    if n == 0:
        return np.zeros(d)
    if n < d:
        return dW.T @ np.linalg.solve(dW @ dW.T + ridge * np.eye(n), dJ)
    return np.linalg.solve(dW.T @ dW + ridge * np.eye(d), dW.T @ dJ)


class FeatureGradient:
    """Per-primitive buffers of (perturbation, return difference) and the update rule."""

    def __init__(
        self, n_actions: int, dim: int, *, alpha: float, ridge: float, sigma: float, buffer_size: int = 64
    ) -> None:
        self.alpha = alpha
        self.ridge = ridge
        self.sigma = sigma
        self.dim = dim
        self._buffers: list[deque[tuple[np.ndarray, float]]] = [
            deque(maxlen=buffer_size) for _ in range(n_actions)
        ]

    def perturbation(self, rng: np.random.Generator) -> np.ndarray:
        """(D,) exploration perturbation of the chosen action's weights (always drawn, even when
        sigma is 0, so the random stream does not depend on the setting)."""
        return self.sigma * rng.standard_normal(self.dim)

    def record(self, action: int, dw: np.ndarray, dj: float) -> None:
        """Add one row to the buffer of ``action``."""
        self._buffers[action].append((np.asarray(dw, dtype=np.float64).copy(), float(dj)))

    def rows(self, action: int) -> int:
        return len(self._buffers[action])

    def gradient(self, action: int) -> np.ndarray:
        """(D,) current gradient estimate for ``action`` (zeros with an empty buffer)."""
        buf = self._buffers[action]
        if not buf:
            return np.zeros(self.dim)
        dW = np.stack([r[0] for r in buf])
        dJ = np.array([r[1] for r in buf])
        return regression_gradient(dW, dJ, self.ridge)

    def step(self, action: int, w: np.ndarray) -> np.ndarray:
        """New (D,) weights ``w + alpha * grad`` of ``action``."""
        return np.asarray(w, dtype=np.float64) + self.alpha * self.gradient(action)
