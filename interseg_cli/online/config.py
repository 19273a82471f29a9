"""The ``[online]`` table of the pipeline TOML: policy, reward reading, feature-gradient step.

Part of ``jobs.pipeline.PipelineConfig`` (table ``[online]``); every key is validated and named on error.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from interseg_cli.errors import ConfigError


class RewardReading(str, Enum):
    """How the observed reward is computed from the spectral-norm change (METHOD.md)."""

    GUARDED = "guarded"  # paper: beta * J_exp / (||A_t+1|| - ||A_t||), skipped when |delta| < eps
    BOUNDED = "bounded"  # beta * J_exp * (||A_t|| - ||A_t+1||) / ||A_t||


class ExpectedReward(str, Enum):
    """J_exp of the chosen primitive: its logistic probability of success (the max-ent learner is
    a per-primitive logistic regression) or the raw linear score (the paper's ``W^T f``)."""

    PROBABILITY = "probability"
    SCORE = "score"


class PolicyMode(str, Enum):
    """Gibbs policy: sample (paper's Gibbs sampling, seeded) or greedy (the paper's argmax)."""

    SAMPLE = "sample"
    GREEDY = "greedy"


class Estimator(str, Enum):
    """Gradient estimator of the online update (:mod:`interseg_cli.online.estimator`)."""

    PAPER = "paper"  # perturbation drawn after the decision, never acted on (the paper, literally)
    PGPE = "pgpe"  # the policy acts with perturbed [W | b]; regression on the acted perturbations
    NATURAL = "natural"  # likelihood ratio: regression on the score of the executed action
    OUTCOME = "outcome"  # a ridge critic of the return on the executed action's features


class Priority(str, Enum):
    """Which queue graph is acted on first (higher first, ties by the second measure, then by
    the lower queue key): ``max_degree`` (max vertex degree, then vertices), ``spectral_norm``
    (the largest singular value of the graph's adjacency, the paper's measure of a graph, then
    vertices) or ``size`` (vertices, then max degree)."""

    MAX_DEGREE = "max_degree"
    SPECTRAL_NORM = "spectral_norm"
    SIZE = "size"


class ActionSpace(str, Enum):
    """Where the policy may act: the paper's max-degree vertex of the top queue graph (the policy
    chooses the primitive only), or every (location, primitive) candidate of the scene."""

    MAX_DEGREE_VERTEX = "max_degree_vertex"
    CANDIDATES = "candidates"


@dataclass(frozen=True)
class OnlineConfig:
    """Parameters of :class:`interseg_cli.online.loop.OnlineLoop` (see docs/ALGORITHM.md)."""

    temperature: float = 1.0  # Gibbs temperature T of pi(a|s) ~ exp(w_a . f / T)
    mode: PolicyMode = PolicyMode.SAMPLE
    estimator: Estimator = Estimator.NATURAL
    reward: RewardReading = RewardReading.BOUNDED  # J_obs of the paper estimator
    return_reading: str = "progress"  # R of the pgpe / natural estimators (online.progress.READINGS)
    baseline_rate: float = 0.1  # running mean of R: m <- m + rate (R - m)
    bias_feature: float = 5.0  # constant feature whose weight is the bias (pgpe / natural adapt it)
    motion_scale_px: float = 10.0  # relative_motion reading: m / (m + this)
    expected: ExpectedReward = ExpectedReward.PROBABILITY
    beta: float = 1.0  # reward scale
    eps: float = 1e-6  # |delta spectral norm| below this = "did not change"
    alpha: float = 0.2  # step size of the online update
    ridge: float = 1.0  # ridge added to dW^T dW
    explore_sigma: float = 0.1  # std of the perturbation of the chosen action's weights
    buffer_size: int = 16  # regression rows kept (paper: per primitive)
    critic_ridge: float = 20.0  # outcome: ridge of the critic's per-primitive regression
    critic_gain: float = 5.0  # outcome: acting weights = offline + critic_gain * critic
    critic_rows: int = 2000  # outcome: steps the critic keeps (a session's worth)
    patience: int = 3  # stop after this many consecutive actions that changed no graph
    max_actions: int = 10
    max_actions_per_graph: int = 4  # a graph that resists this many actions is popped as one object
    priority: Priority = Priority.MAX_DEGREE
    # a graph is popped as rigid once this many different primitives left it unchanged (1: the
    # first unchanging action, the paper's literal rule); any change restarts the count
    rigid_primitives: int = 2
    max_track_frames: int = 3  # frames of a motion used for tracking (evenly spaced, last kept)
    gate_m: float = 0.05  # 3-D gate: a new graph is matched only against queue graphs this close
    push_distance: float = 0.08  # metres, recorded with each push (the robot decides its own)
    blas_threads: int = 1  # BLAS threads while the loop runs (0: leave the process setting)
    action_space: ActionSpace = ActionSpace.MAX_DEGREE_VERTEX
    locations_per_graph: int = 1  # candidates: vertices per graph (by degree) offered as locations

    def __post_init__(self) -> None:
        positive = {
            "temperature": self.temperature,
            "ridge": self.ridge,
            "critic_ridge": self.critic_ridge,
            "gate_m": self.gate_m,
        }
        for key, value in positive.items():
            if not value > 0:
                raise ConfigError(f"config key 'online.{key}': must be > 0, got {value!r}")
        non_negative = {
            "alpha": self.alpha,
            "critic_gain": self.critic_gain,
            "explore_sigma": self.explore_sigma,
            "eps": self.eps,
            "bias_feature": self.bias_feature,
            "beta": abs(self.beta),
            "push_distance": self.push_distance,
        }
        for key, value in non_negative.items():
            if value < 0:
                raise ConfigError(f"config key 'online.{key}': must be >= 0, got {value!r}")
        if not 0 < self.baseline_rate <= 1:
            raise ConfigError(
                f"config key 'online.baseline_rate': must be in (0, 1], got {self.baseline_rate!r}"
            )
        if not self.motion_scale_px > 0:
            raise ConfigError(
                f"config key 'online.motion_scale_px': must be > 0, got {self.motion_scale_px!r}"
            )
        from interseg_cli.online.progress import READINGS

        if self.return_reading not in READINGS:
            raise ConfigError(
                f"config key 'online.return_reading': {self.return_reading!r} is not "
                f"one of {', '.join(READINGS)}"
            )
        if self.max_track_frames < 0:
            raise ConfigError(
                f"config key 'online.max_track_frames': must be >= 0, got {self.max_track_frames!r}"
            )
        for key, ivalue in {
            "buffer_size": self.buffer_size,
            "critic_rows": self.critic_rows,
            "patience": self.patience,
            "max_actions": self.max_actions,
            "locations_per_graph": self.locations_per_graph,
            "max_actions_per_graph": self.max_actions_per_graph,
            "rigid_primitives": self.rigid_primitives,
        }.items():
            if ivalue < 1:
                raise ConfigError(f"config key 'online.{key}': must be >= 1, got {ivalue!r}")
