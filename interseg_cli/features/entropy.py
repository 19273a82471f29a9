"""Entropy map (Section IV-A.3): Shannon entropy of the patch's histogram, one per RGB channel.

The paper prints ``sum_j p_j log p_j``; Shannon entropy is its negative, ``-sum_j p_j log p_j``
(natural log, nats), which is what we compute: 0 for a constant patch, log 2 for a 50/50 patch.
"""

from __future__ import annotations

import numpy as np

from interseg_cli.features._patch import patch_pixels


def channel_entropy(pixels: np.ndarray, *, bins: int = 16) -> np.ndarray:
    """(C,) float32 Shannon entropy (nats) of each channel of (N, C) uint8 pixels.

    Values are quantised into ``bins`` equal bins over 0..255. An empty patch gives zeros.
    """
    px = np.asarray(pixels).reshape(len(pixels), -1)
    out = np.zeros(px.shape[1], dtype=np.float64)
    if len(px) == 0:
        return out.astype(np.float32)
    q = (px.astype(np.int64) * bins) // 256
    for c in range(px.shape[1]):
        counts = np.bincount(q[:, c], minlength=bins).astype(np.float64)
        p = counts[counts > 0] / len(px)
        out[c] = max(0.0, float(-(p * np.log(p)).sum()))
    return out.astype(np.float32)


def entropy_features(rgb: np.ndarray, mask: np.ndarray | None = None, *, bins: int = 16) -> np.ndarray:
    """(3,) float32 entropy of the R, G, B channels over the patch ``mask`` of (H, W, 3) uint8."""
    return channel_entropy(patch_pixels(rgb, mask), bins=bins)
