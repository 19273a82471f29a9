"""Axial depth noise of a structured-light RGB-D sensor (Kinect / Xtion class) at a given range.

Nguyen, Izadi, Lovell (2012), "Modeling Kinect sensor noise for improved 3D reconstruction and
tracking": sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2 metres for z in metres along the optical
axis. The simulator draws its depth noise from this function and perception scales its height
thresholds with it, so both use the same model.
"""

from __future__ import annotations

import numpy as np

SIGMA_AT_04_M = 0.0012  # sigma_z at 0.4 m, metres
SIGMA_QUADRATIC = 0.0019  # growth per (z - 0.4 m)^2, 1/metre
REFERENCE_RANGE_M = 0.4


def axial_sigma(z: np.ndarray | float) -> np.ndarray:
    """Axial (along the optical axis) standard deviation of the depth at range ``z`` metres.

    float32 in, float32 out (the simulator's noise path is float32); other inputs give float64.
    """
    arr = np.asarray(z)
    if arr.dtype == np.float32:
        return (
            np.float32(SIGMA_AT_04_M)
            + np.float32(SIGMA_QUADRATIC) * (arr - np.float32(REFERENCE_RANGE_M)) ** 2
        )
    arr = arr.astype(np.float64, copy=False)
    return SIGMA_AT_04_M + SIGMA_QUADRATIC * (arr - REFERENCE_RANGE_M) ** 2
