"""Gradient estimators of the online update: the paper's literal one and two that can work.

All three turn one executed action into a regression row (a perturbation, a return difference),
keep the rows in a buffer and step the weights along the ridge solution
:func:`~interseg_cli.online.feature_gradient.regression_gradient` of ``P g ~= dJ`` — the paper's
``grad = (dW^T dW)^-1 dW^T dJ`` — with ``w <- w + alpha * grad``. They differ in what the
perturbation is and whether the robot acted with it:

- ``paper``: the perturbation ``dw ~ N(0, sigma^2 I)`` of the executed primitive's row is drawn
  *after* the decision and never used to act; ``dJ = J_obs(w + dw) - J_exp(w)`` where both terms
  are the max-ent model's own expected reward (so the outcome enters only as a factor). Kept
  selectable so it is measured; the outcome does not depend on ``dw``.
- ``pgpe`` (parameter-exploring policy gradient, Sehnke et al. 2010): the whole parameter matrix
  ``theta = [W | b]`` is perturbed *before* the decision, the policy acts with ``theta + dtheta``,
  ``dJ = R - baseline`` with ``R`` the step's observed return and the baseline a running mean of
  the same return; the regression of ``dJ`` on the acted ``dtheta`` estimates ``grad J``.
- ``natural`` (likelihood ratio with the perturbation in the policy; the regression form of the
  episodic natural actor-critic, Peters & Schaal 2008): the perturbation is the policy's own
  sampling; the row is the score ``psi = d log pi(a_t | s_t) / d theta`` of the executed action
  and ``dJ = R - baseline``. With one-step returns the least-squares solution is the natural
  gradient ``F^-1 grad J`` (``F = E[psi psi^T]``, the Fisher information of the Gibbs policy).

- ``outcome`` (outcome regression: a linear critic of the observed return): the row is the
  executed candidate's augmented features in its primitive's block and ``dJ = R - baseline``;
  the ridge solution ``theta_hat`` (per primitive, ``critic_ridge``) over every step of the
  buffer (``critic_rows``, a session's worth) predicts the return's advantage of an action, and
  the acting weights are the offline ones plus ``critic_gain * theta_hat``. Nothing is
  differentiated through the policy, so it holds for a greedy policy too (the likelihood ratio
  of ``natural`` assumes the action was drawn from the Gibbs distribution).

``theta`` is the standardised weights with the bias as one more column (the weight of a constant
feature ``bias_feature``); ``paper`` moves ``W`` only, as the paper writes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

from interseg_cli.online.errors import OnlineError
from interseg_cli.online.feature_gradient import regression_gradient

if TYPE_CHECKING:
    from interseg_cli.learning.weights import Weights


class EstimatorKind(str, Enum):
    """``[online] estimator``: which perturbation the regression sees (module docstring)."""

    PAPER = "paper"
    PGPE = "pgpe"
    NATURAL = "natural"
    OUTCOME = "outcome"


@dataclass
class RunningMean:
    """Exponential running mean of the return: ``m <- m + rate (R - m)``; the first return sets
    it (so the first return difference is 0). ``rate`` 1 keeps only the last return."""

    rate: float
    value: float | None = None
    count: int = 0

    def difference(self, value: float) -> float:
        """``value - mean`` with the mean of the returns seen so far (before adding ``value``)."""
        return 0.0 if self.value is None else float(value - self.value)

    def add(self, value: float) -> None:
        self.count += 1
        self.value = (
            float(value) if self.value is None else float(self.value + self.rate * (value - self.value))
        )


def get_theta(weights: Weights) -> np.ndarray:
    """(A, D + 1) ``[W | b]`` of ``weights``."""
    return np.concatenate(
        [np.asarray(weights.W, dtype=np.float64), np.asarray(weights.b, dtype=np.float64)[:, None]], axis=1
    )


def with_theta(weights: Weights, theta: np.ndarray) -> Weights:
    """A copy of ``weights`` with ``[W | b]`` replaced by ``theta`` (A, D + 1)."""
    out = weights.copy()
    theta = np.asarray(theta, dtype=np.float64)
    out.W = theta[:, :-1].copy()
    out.b = theta[:, -1].copy()
    return out


def augmented(weights: Weights, features: np.ndarray, bias_feature: float) -> np.ndarray:
    """Standardised features with the constant bias feature appended: (D,) -> (D + 1,), or one
    row per candidate (C, D) -> (C, D + 1)."""
    z = np.asarray(weights.standardize(features), dtype=np.float64)
    ones = np.full(z.shape[:-1] + (1,), float(bias_feature))
    return np.concatenate([z, ones], axis=-1)


def score_function(
    z: np.ndarray,
    probabilities: np.ndarray,
    executed: int,
    temperature: float,
    *,
    rows: np.ndarray | None = None,
    n_actions: int | None = None,
) -> np.ndarray:
    """(A, D + 1) ``d log pi(executed | s) / d theta`` of the Gibbs policy
    ``pi(c) ~ exp(theta_{a(c)} . z_c / T)``.

    ``z``: (D + 1,) one feature vector scored by every primitive (candidates = primitives,
    ``a(c) = c``), or (C, D + 1) one per candidate with ``rows[c]`` the primitive (weight row)
    scoring candidate ``c``. ``probabilities`` (C,) the policy the action was drawn from;
    ``executed`` the index of the executed candidate. Row ``a`` of the result is
    ``sum_{c: a(c) = a} (1[c = executed] - pi_c) z_c / T``.
    """
    p = np.asarray(probabilities, dtype=np.float64).ravel()
    z = np.asarray(z, dtype=np.float64)
    C = p.shape[0]
    if z.ndim == 1:
        z = np.broadcast_to(z, (C, z.shape[0]))
    if rows is None:
        rows = np.arange(C)
    rows = np.asarray(rows, dtype=np.int64).ravel()
    A = int(n_actions if n_actions is not None else rows.max() + 1)
    coef = -p.copy()
    coef[int(executed)] += 1.0
    out = np.zeros((A, z.shape[1]))
    np.add.at(out, rows, coef[:, None] * z)
    return out / float(temperature)


@dataclass
class StepData:
    """What an estimator needs from one executed action.

    ``z``: augmented features (:func:`augmented`), (D + 1,) or (C, D + 1) with ``rows``;
    ``probabilities``: the policy the action was drawn from; ``executed``: the executed
    candidate; ``row``: the primitive (weight row) that executed; ``observed_return``: the step's
    return ``R`` (pgpe, natural); ``paper_difference``: the paper's ``dJ`` (paper; None skips)."""

    z: np.ndarray
    probabilities: np.ndarray
    executed: int
    row: int
    observed_return: float
    paper_difference: float | None = None
    rows: np.ndarray | None = None


@dataclass
class Update:
    """One update: the new weights and what the log records."""

    weights: Weights
    delta: np.ndarray  # (A, D + 1) change of [W | b]
    info: dict[str, Any]


class Estimator:
    """Buffer, baseline and update rule of one :class:`EstimatorKind` (state carried across
    episodes when the caller keeps the object: a session)."""

    def __init__(
        self,
        kind: EstimatorKind | str,
        n_actions: int,
        dim: int,
        *,
        alpha: float,
        ridge: float,
        sigma: float,
        buffer_size: int,
        baseline_rate: float,
        temperature: float,
        bias_feature: float = 1.0,
        critic_ridge: float = 20.0,
        critic_gain: float = 5.0,
        critic_rows: int = 2000,
    ) -> None:
        self.kind = EstimatorKind(kind)
        self.n_actions = n_actions
        self.dim = dim  # D (features), the parameters are D + 1 per row
        self.alpha = float(alpha)
        self.ridge = float(ridge)
        self.sigma = float(sigma)
        self.temperature = float(temperature)
        self.bias_feature = float(bias_feature)
        self.baseline = RunningMean(baseline_rate)
        per_row = self.kind is EstimatorKind.PAPER
        self._buffers: list[deque[tuple[np.ndarray, float]]] = [
            deque(maxlen=buffer_size) for _ in range(n_actions if per_row else 1)
        ]
        self._pending: np.ndarray | None = None  # the perturbation of the step in progress
        self.critic_ridge = float(critic_ridge)
        self.critic_gain = float(critic_gain)
        # outcome: (primitive, augmented features of the executed candidate, dJ) per step
        self._critic: deque[tuple[int, np.ndarray, float]] = deque(maxlen=int(critic_rows))
        self._fitted = np.zeros((n_actions, dim + 1))  # outcome: critic_gain * theta_hat so far

    # -- before / after the decision ---------------------------------------------------------
    def acting_weights(self, weights: Weights | None, rng: np.random.Generator) -> Weights | None:
        """The weights the policy decides with: ``theta + dtheta`` (pgpe, drawn here), else
        ``weights`` itself."""
        if self.kind is not EstimatorKind.PGPE or weights is None:
            return weights
        shape = (self.n_actions, self.dim + 1)
        self._pending = self.sigma * rng.standard_normal(shape)
        return with_theta(weights, get_theta(weights) + self._pending)

    def after_decision(self, rng: np.random.Generator) -> np.ndarray | None:
        """The paper's perturbation of the executed row, drawn after the decision (always drawn
        for ``paper``, even with sigma 0, so the random stream does not depend on the setting)."""
        if self.kind is not EstimatorKind.PAPER:
            return None
        self._pending = self.sigma * rng.standard_normal(self.dim)
        return self._pending

    @property
    def paper_perturbation(self) -> np.ndarray | None:
        """The ``dw`` drawn by :meth:`after_decision` for the current step (paper only)."""
        return self._pending if self.kind is EstimatorKind.PAPER else None

    # -- the update --------------------------------------------------------------------------
    def rows(self, buffer: int = 0) -> int:
        return len(self._buffers[buffer])

    def gradient(self, buffer: int = 0) -> np.ndarray:
        """Ridge solution over ``buffer`` (paper: one per primitive, (D,); else one, flattened
        (A (D + 1),)); zeros when empty."""
        buf = self._buffers[buffer]
        width = self.dim if self.kind is EstimatorKind.PAPER else self.n_actions * (self.dim + 1)
        if not buf:
            return np.zeros(width)
        P = np.stack([r[0] for r in buf])
        dJ = np.array([r[1] for r in buf])
        return regression_gradient(P, dJ, self.ridge)

    def record(self, perturbation: np.ndarray, dj: float, buffer: int = 0) -> None:
        self._buffers[buffer].append((np.asarray(perturbation, dtype=np.float64).ravel().copy(), float(dj)))

    def update(self, weights: Weights, step: StepData) -> Update:
        """Add the step's row and move the weights by ``alpha * grad``."""
        theta = get_theta(weights)
        info: dict[str, Any] = {"estimator": self.kind.value}
        if self.kind is EstimatorKind.PAPER:
            dw = self._pending
            self._pending = None
            dj = step.paper_difference
            delta = np.zeros_like(theta)
            if dj is None or dw is None:
                return Update(weights, delta, {**info, "skipped": True})
            self.record(dw, dj, buffer=step.row)
            g = self.gradient(step.row)
            delta[step.row, :-1] = self.alpha * g
            info.update(return_difference=float(dj), rows=self.rows(step.row))
        elif self.kind is EstimatorKind.OUTCOME:
            R = float(step.observed_return)
            dj = self.baseline.difference(R)
            self.baseline.add(R)
            z = np.asarray(step.z, dtype=np.float64)
            x = z[step.executed] if z.ndim == 2 else z
            row = int(step.rows[step.executed]) if step.rows is not None else int(step.row)
            predicted = float(x @ self._fitted[row]) / self.critic_gain if self.critic_gain else 0.0
            self._critic.append((row, x.copy(), float(dj)))
            target = self._fitted.copy()
            target[row] = self.critic_gain * self.critic(row)
            delta = target - self._fitted
            self._fitted = target
            info.update(
                observed_return=R,
                baseline=self.baseline.value,
                return_difference=dj,
                predicted_difference=predicted,
                rows=len(self._critic),
            )
        else:
            R = float(step.observed_return)
            dj = self.baseline.difference(R)
            info.update(observed_return=R, baseline=self.baseline.value, return_difference=dj)
            self.baseline.add(R)
            if self.kind is EstimatorKind.PGPE:
                p = self._pending
                self._pending = None
                if p is None:
                    raise OnlineError("pgpe: update without acting_weights() first")
            else:
                p = score_function(
                    step.z,
                    step.probabilities,
                    step.executed,
                    self.temperature,
                    rows=step.rows,
                    n_actions=self.n_actions,
                )
            self.record(p, dj)
            g = self.gradient()
            delta = self.alpha * g.reshape(theta.shape)
            info["rows"] = self.rows()
        info["gradient_norm"] = float(np.linalg.norm(delta)) / max(self.alpha, 1e-300)
        info["skipped"] = False
        return Update(with_theta(weights, theta + delta), delta, info)

    def critic(self, row: int) -> np.ndarray:
        """(D + 1,) ridge regression of the return differences on the augmented features of the
        steps that executed primitive ``row`` (outcome): ``(X^T X + critic_ridge I)^-1 X^T dJ``;
        zeros when it never executed."""
        rows = [(x, dj) for a, x, dj in self._critic if a == row]
        if not rows:
            return np.zeros(self.dim + 1)
        X = np.stack([x for x, _ in rows])
        y = np.array([dj for _, dj in rows])
        return regression_gradient(X, y, self.critic_ridge)

    # -- a session's state -------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """JSON-able buffers and baseline (to resume a session)."""
        out: dict[str, Any] = {
            "kind": self.kind.value,
            "baseline": self.baseline.value,
            "baseline_count": self.baseline.count,
            "buffers": [[[r[0].tolist(), r[1]] for r in b] for b in self._buffers],
        }
        if self.kind is EstimatorKind.OUTCOME:
            out["critic"] = [[a, x.tolist(), dj] for a, x, dj in self._critic]
            out["fitted"] = self._fitted.tolist()
        return out

    def load_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state` (same kind and sizes; OnlineError otherwise)."""
        if state.get("kind") != self.kind.value or len(state["buffers"]) != len(self._buffers):
            raise OnlineError(
                f"estimator state of kind {state.get('kind')!r} does not fit {self.kind.value!r}"
            )
        self.baseline.value = state["baseline"]
        self.baseline.count = int(state["baseline_count"])
        for buf, rows in zip(self._buffers, state["buffers"]):
            buf.clear()
            for p, dj in rows:
                buf.append((np.asarray(p, dtype=np.float64), float(dj)))
        self._critic.clear()
        for a, x, dj in state.get("critic", []):
            self._critic.append((int(a), np.asarray(x, dtype=np.float64), float(dj)))
        if "fitted" in state:
            self._fitted = np.asarray(state["fitted"], dtype=np.float64).reshape(self._fitted.shape)


def label_direction(
    z: np.ndarray,
    probabilities: np.ndarray,
    executed: int,
    label: int,
    temperature: float,
    *,
    rows: np.ndarray | None = None,
    n_actions: int | None = None,
) -> np.ndarray:
    """(A, D + 1) the direction that raises the executed action's ground-truth label: the score
    of the executed action for a good one (make it likelier), its negative for a bad one."""
    sign = 1.0 if int(label) > 0 else -1.0
    return sign * score_function(z, probabilities, executed, temperature, rows=rows, n_actions=n_actions)


def expected_label_direction(
    z: np.ndarray,
    probabilities: np.ndarray,
    labels: np.ndarray,
    temperature: float,
    *,
    rows: np.ndarray | None = None,
    n_actions: int | None = None,
) -> np.ndarray:
    """(A, D + 1) gradient of the expected counterfactual label ``sum_c pi_c y_c`` of the
    candidates (``labels`` (C,) in {0, 1}): ``sum_c pi_c y_c psi_c``, the direction that makes
    the good candidates likelier at this state."""
    p = np.asarray(probabilities, dtype=np.float64).ravel()
    y = np.asarray(labels, dtype=np.float64).ravel()
    out: np.ndarray | None = None
    for c in np.flatnonzero((y != 0) & (p > 0)):
        term = p[c] * y[c] * score_function(z, p, int(c), temperature, rows=rows, n_actions=n_actions)
        out = term if out is None else out + term
    if out is None:
        zz = np.asarray(z)
        A = int(
            n_actions if n_actions is not None else (p.shape[0] if rows is None else int(np.max(rows)) + 1)
        )
        return np.zeros((A, zz.shape[-1]))
    return out


def cosine(a: np.ndarray, b: np.ndarray) -> float | None:
    """Cosine of two arrays (flattened); None when either is zero."""
    a, b = np.asarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64).ravel()
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return None
    return float(a @ b / (na * nb))
