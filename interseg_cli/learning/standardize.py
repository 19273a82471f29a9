"""Feature standardisation: z = (f - mean) / std, with the statistics saved in the weights file.

Why: the L1 penalty treats every weight alike, so features must share a scale; constant features
(std 0, e.g. an empty texton bin) get std 1 so they standardise to 0 and never enter the model.
"""

from __future__ import annotations

import numpy as np


def fit_standardizer(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of ``X`` (N, D) as two (D,) float64 arrays; std < 1e-12 (and NaN) -> 1."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] == 0:
        D = X.shape[-1] if X.ndim == 2 else 0
        return np.zeros(D), np.ones(D)
    mean = np.nanmean(X, axis=0) if np.isnan(X).any() else X.mean(axis=0)
    std = np.nanstd(X, axis=0) if np.isnan(X).any() else X.std(axis=0)
    mean = np.where(np.isfinite(mean), mean, 0.0)
    std = np.where(np.isfinite(std) & (std > 1e-12), std, 1.0)
    return mean, std


def standardize(X: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """(N, D) or (D,) raw features -> standardised float64; NaN (missing feature) -> 0 (the mean)."""
    Z = (np.asarray(X, dtype=np.float64) - mean) / std
    return np.where(np.isfinite(Z), Z, 0.0)
