"""Procedural textures (stripes, checks, noise, plain) as PNG bytes for MuJoCo's asset dict.

Colour and texture carry information for the learned features, so each object draws a pattern
kind and two colours from the scene's Generator. Registry-based like the object families.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from interseg_cli.sim.errors import SimError

Pattern = Callable[[np.random.Generator, int], np.ndarray]
PATTERNS: dict[str, Pattern] = {}


def register(name: str) -> Callable[[Pattern], Pattern]:
    """Decorator adding a pattern ``fn(rng, size) -> (size, size) float mask in [0, 1]``."""

    def deco(fn: Pattern) -> Pattern:
        PATTERNS[name] = fn
        return fn

    return deco


@register("stripes")
def _stripes(rng: np.random.Generator, size: int) -> np.ndarray:
    period = float(rng.uniform(6, 20))
    angle = float(rng.uniform(0, np.pi))
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    s = xx * np.cos(angle) + yy * np.sin(angle)
    return ((s / period) % 1.0 < 0.5).astype(np.float32)


@register("checks")
def _checks(rng: np.random.Generator, size: int) -> np.ndarray:
    cell = int(rng.integers(6, 18))
    yy, xx = np.mgrid[0:size, 0:size]
    return (((xx // cell) + (yy // cell)) % 2).astype(np.float32)


@register("noise")
def _noise(rng: np.random.Generator, size: int) -> np.ndarray:
    coarse = rng.random((size // 8, size // 8)).astype(np.float32)
    fine: np.ndarray = cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)
    fine += 0.35 * rng.random((size, size)).astype(np.float32)
    fine -= fine.min()
    return fine / max(float(fine.max()), 1e-6)


@register("plain")
def _plain(rng: np.random.Generator, size: int) -> np.ndarray:
    return np.zeros((size, size), np.float32)


def random_colour(rng: np.random.Generator) -> np.ndarray:
    """A saturated-ish RGB colour (3,) in [0, 1], drawn in HSV so objects differ in hue."""
    hsv = np.array([[[rng.uniform(0, 180), rng.uniform(90, 255), rng.uniform(90, 250)]]], np.float32)
    rgb = cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2RGB)[0, 0]
    return rgb.astype(np.float64) / 255.0


def make_texture(rng: np.random.Generator, kind: str | None = None, size: int = 64) -> tuple[str, bytes]:
    """Draw a pattern and two colours; returns (pattern name, PNG bytes of a (size, size, 3) image)."""
    if kind is None:
        kind = sorted(PATTERNS)[int(rng.integers(len(PATTERNS)))]
    mask = PATTERNS[kind](rng, size)[..., None]
    c1, c2 = random_colour(rng), random_colour(rng)
    img = (255 * (c1 * (1 - mask) + c2 * mask)).clip(0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - cv2 PNG encoding does not fail on uint8 input
        raise SimError("texture PNG encoding failed")
    return kind, buf.tobytes()


def table_texture(rng: np.random.Generator, size: int = 256) -> bytes:
    """Table top of wooden planks (PNG bytes): flat shades per plank with dark seams. Piecewise
    constant on purpose: fine grain would make every rendered frame incompressible (measured
    213 KB vs 45 KB zstd per 640x480 frame)."""
    n_planks = 8
    base = np.array([0.74, 0.62, 0.48])
    img = np.zeros((size, size, 3), np.float64)
    edges = np.linspace(0, size, n_planks + 1).astype(int)
    for a, b in zip(edges[:-1], edges[1:]):
        img[:, a:b] = base * rng.uniform(0.88, 1.04)
        img[:, a : a + 2] = base * 0.6  # seam
    img = (255 * img).clip(0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return buf.tobytes()
