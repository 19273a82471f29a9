"""Shared helper: gather the pixels of an image patch as an (N, C) array."""

from __future__ import annotations

import numpy as np

from interseg_cli.features.errors import FeatureError


def patch_pixels(image: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(N, C) pixels of ``image`` (H, W, C) or (N, C) where ``mask`` (H, W) bool is set.

    ``mask`` may also be (M,) flat indices into the image; None means every pixel.
    """
    arr = np.asarray(image)
    if arr.ndim == 2 and mask is None:
        return arr
    if arr.ndim != 3:
        raise FeatureError(f"patch: expected an (H, W, C) image, got shape {arr.shape}")
    flat = arr.reshape(-1, arr.shape[2])
    if mask is None:
        return flat
    m = np.asarray(mask)
    if m.dtype == bool:
        if m.shape != arr.shape[:2]:
            raise FeatureError(f"patch: mask shape {m.shape} differs from image {arr.shape[:2]}")
        return flat[m.reshape(-1)]
    return flat[m.astype(np.int64, copy=False)]
