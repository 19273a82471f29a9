"""Colour histogram (Section IV-A.1): HSV hue x saturation, 3 x 6 = 18 bins, normalised.

Hue is cyclic, so the hue bins are rotated by half a bin: with 3 bins they are centred on red,
green and blue, and red pixels at hue 0 and hue 179 (OpenCV's 0..180 scale) fall in one bin.
"""

from __future__ import annotations

import cv2
import numpy as np

from interseg_cli.features._patch import patch_pixels


def rgb_to_hsv(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W, 3) uint8 HSV with OpenCV ranges (H 0..179, S, V 0..255)."""
    return cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2HSV)


def hs_histogram(hsv_pixels: np.ndarray, *, hue_bins: int = 3, sat_bins: int = 6) -> np.ndarray:
    """(hue_bins * sat_bins,) float32 normalised joint histogram of (N, 3) uint8 HSV pixels.

    Index ``h * sat_bins + s``. An empty patch gives all zeros.
    """
    px = np.asarray(hsv_pixels).reshape(-1, 3)
    out = np.zeros(hue_bins * sat_bins, dtype=np.float64)
    if len(px) == 0:
        return out.astype(np.float32)
    h = px[:, 0].astype(np.float64)
    s = px[:, 1].astype(np.float64)
    width = 180.0 / hue_bins
    hb = (np.floor(((h + width / 2.0) % 180.0) / width)).astype(np.int64) % hue_bins
    sb = np.minimum((s * sat_bins / 256.0).astype(np.int64), sat_bins - 1)
    np.add.at(out, hb * sat_bins + sb, 1.0)
    return (out / len(px)).astype(np.float32)


def color_histogram(
    rgb: np.ndarray, mask: np.ndarray | None = None, *, hue_bins: int = 3, sat_bins: int = 6
) -> np.ndarray:
    """(hue_bins * sat_bins,) float32 HSV histogram of the patch ``mask`` of (H, W, 3) uint8 RGB.

    >>> red = np.zeros((4, 4, 3), np.uint8); red[..., 0] = 255
    >>> int(np.argmax(color_histogram(red)))  # hue bin 0 (red), saturation bin 5 (full)
    5
    """
    return hs_histogram(patch_pixels(rgb_to_hsv(rgb), mask), hue_bins=hue_bins, sat_bins=sat_bins)
