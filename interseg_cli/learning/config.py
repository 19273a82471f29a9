"""Frozen configs of the ``[labels]`` and ``[learning]`` tables of a pipeline TOML."""

from __future__ import annotations

from dataclasses import dataclass

from interseg_cli.errors import ConfigError


@dataclass(frozen=True)
class LabelsConfig:
    """Thresholds of ``interseg label --from-reward``.

    An action is good when the spectral norm of its cluster's adjacency dropped by at least
    ``min_relative_drop`` (``(before - after) / before``), or, with ``split_is_good``, when the
    number of Euclidean clusters in the scene grew (the pile came apart).
    """

    min_relative_drop: float = 0.1
    split_is_good: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_relative_drop <= 1.0:
            raise ConfigError(
                f"config key 'labels.min_relative_drop': must be in [0, 1], got {self.min_relative_drop}"
            )


@dataclass(frozen=True)
class LearningConfig:
    """Defaults of ``interseg train-maxent``.

    ``lam``: L1 weight of the paper's objective (sum of log-losses + lam * ||w||_1) on
    standardised features. ``heldout_folds``: k of the stratified k-fold used for held-out
    metrics. ``lambda_grid`` points log-spaced from lambda_max down to
    ``lambda_min_ratio * lambda_max`` are tried by ``--cv``. ``svm_c`` is the LinearSVC C used when
    no lambda is given to the svm learner (otherwise C = 1 / lambda).
    """

    lam: float = 1.0
    heldout_folds: int = 5
    lambda_grid: int = 12
    lambda_min_ratio: float = 0.01
    max_iter: int = 15000
    tol: float = 1e-9
    svm_c: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        if self.lam < 0:
            raise ConfigError(f"config key 'learning.lam': must be >= 0, got {self.lam}")
        if self.heldout_folds < 2:
            raise ConfigError(f"config key 'learning.heldout_folds': must be >= 2, got {self.heldout_folds}")
        if self.lambda_grid < 2:
            raise ConfigError(f"config key 'learning.lambda_grid': must be >= 2, got {self.lambda_grid}")
        if not 0.0 < self.lambda_min_ratio < 1.0:
            raise ConfigError(
                f"config key 'learning.lambda_min_ratio': must be in (0, 1), got {self.lambda_min_ratio}"
            )
        if self.svm_c <= 0:
            raise ConfigError(f"config key 'learning.svm_c': must be > 0, got {self.svm_c}")
