"""Deterministic colours for label images, shared by the Rerun log and the PNG plots.

A label id always gets the same colour (in every frame, file and plot), so a cluster or an object
hypothesis keeps its colour while the scene changes. Colours come from a golden-ratio walk around
the hue circle, which keeps consecutive ids visually distinct.
"""

from __future__ import annotations

import colorsys

import numpy as np

from interseg_cli.viz.errors import VizError

RIGID_EDGE_RGBA: tuple[int, int, int, int] = (235, 235, 235, 255)
"""Edges that perception believes are inside one object."""
DYNAMIC_EDGE_RGBA: tuple[int, int, int, int] = (255, 40, 40, 255)
"""Edges that moved apart under an action (between two objects): drawn in red."""
ACTION_RGBA: tuple[int, int, int, int] = (255, 200, 0, 255)
"""The chosen vertex and primitive."""
PLANE_RGBA: tuple[int, int, int, int] = (90, 140, 255, 70)
"""The support plane (translucent)."""

_GOLDEN = 0.618033988749895


def label_color(label: int) -> tuple[int, int, int]:
    """RGB uint8 colour of one non-negative label id (same id -> same colour, everywhere)."""
    if label < 0:
        raise VizError(f"label_color: label must be >= 0, got {label}")
    hue = (0.11 + label * _GOLDEN) % 1.0
    sat = 0.55 + 0.35 * ((label * 7) % 3) / 2.0
    val = 0.95 - 0.25 * ((label * 5) % 2)
    r, g, b = colorsys.hsv_to_rgb(hue, sat, val)
    return int(round(r * 255)), int(round(g * 255)), int(round(b * 255))


def label_colors(labels: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of (N,) non-negative label ids."""
    labels = np.asarray(labels).reshape(-1)
    if labels.size == 0:
        return np.zeros((0, 3), dtype=np.uint8)
    uniq, inv = np.unique(labels, return_inverse=True)
    table = np.array([label_color(int(u)) for u in uniq], dtype=np.uint8)
    return table[inv]


def colorize_labels(labels: np.ndarray, *, none_label: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Colour image of a label image.

    Parameters
    ----------
    labels : (H, W) int
        Label per pixel; ``none_label`` marks "no label".

    Returns
    -------
    rgb : (H, W, 3) uint8
        Colour per pixel (black where there is no label).
    mask : (H, W) bool
        True where a label is present.
    """
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise VizError(f"label image must be (H, W), got shape {labels.shape}")
    mask = labels != none_label
    rgb = np.zeros(labels.shape + (3,), dtype=np.uint8)
    if mask.any():
        vals = labels[mask]
        if vals.min() < 0:
            raise VizError(f"label image holds negative ids other than none_label={none_label}")
        rgb[mask] = label_colors(vals)
    return rgb, mask
