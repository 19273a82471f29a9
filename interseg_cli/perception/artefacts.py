"""Depth artefacts at depth discontinuities: flying pixels and smear.

Where a near surface meets a far one, real RGB-D sensors return pixels in between (mixed
returns, the smear of spatial filters): a ramp of points that belongs to neither surface and
chains objects (or an object and the table) into one Euclidean cluster. A pixel is such an
artefact when, within ``flying_radius`` pixels, the depth both falls and rises by more than a
surface seen at ``flying_angle`` degrees from the ray could: a continuous surface is monotonic
over a small window, a step edge is flat on one side, only a ramp between two surfaces is steep
on both sides. Artefacts are kept out of the support-plane fit and the clustering (so they
chain nothing); afterwards those standing next to exactly one cluster rejoin its mask
(``pipeline.attach_artefacts``), so object masks keep their silhouettes.
"""

from __future__ import annotations

import cv2
import numpy as np

from interseg_cli.perception.config import PerceptionConfig


def flying_pixels(z: np.ndarray, fx: float, config: PerceptionConfig) -> np.ndarray:
    """(H, W) bool: valid pixels of the range image ``z`` (float32 metres, NaN = none) that are
    depth artefacts. Threshold: ``flying_radius`` x z x tan(``flying_angle``) / fx, the depth
    change over ``flying_radius`` pixels of a surface at ``flying_angle`` to the view ray."""
    r = int(config.flying_radius)
    valid = np.isfinite(z)
    if r <= 0 or not valid.any():
        return np.zeros(z.shape, dtype=bool)
    kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
    zf = z.astype(np.float32, copy=False)
    zmin = cv2.erode(np.where(valid, zf, np.float32(1e6)), kernel)
    zmax = cv2.dilate(np.where(valid, zf, np.float32(0)), kernel)
    tau = zf * np.float32(r * np.tan(np.deg2rad(config.flying_angle)) / fx)
    with np.errstate(invalid="ignore"):
        return valid & (zf - zmin > tau) & (zmax - zf > tau)
