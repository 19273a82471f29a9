"""Procedural object families: a registry of generators, each drawing one rigid object.

An object is a list of geoms (MuJoCo primitives or a convex mesh) in its body frame. Families are
registered by name in :data:`FAMILIES`, so a held-out family is one decorated function away
(``@register("torus")``), never an if-chain. Sizes: the longest side is drawn from
``SimConfig.object_size`` (3-12 cm by default).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class GeomSpec:
    """One geom of an object: MuJoCo ``type``, ``size`` (MJCF semantics), ``pos`` (3,) in the
    body frame, ``quat`` (w, x, y, z) MJCF order, ``vertices`` (V, 3) for a mesh."""

    type: str
    size: tuple[float, ...] = ()
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    vertices: np.ndarray | None = None


@dataclass(frozen=True)
class ObjectSpec:
    """A generated object: family name, its geoms, a half-height estimate (for dropping)."""

    family: str
    geoms: tuple[GeomSpec, ...]
    half_height: float
    extent: float  # longest side, metres
    meta: dict[str, object] = field(default_factory=dict)


Generator = Callable[["np.random.Generator", float], ObjectSpec]  # a string: no numpy.random at import
FAMILIES: dict[str, Generator] = {}


def register(name: str) -> Callable[[Generator], Generator]:
    """Decorator adding an object family generator ``fn(rng, extent) -> ObjectSpec``."""

    def deco(fn: Generator) -> Generator:
        FAMILIES[name] = fn
        return fn

    return deco


def _ratio(rng: np.random.Generator, lo: float = 0.45, hi: float = 1.0) -> float:
    return float(rng.uniform(lo, hi))


@register("box")
def _box(rng: np.random.Generator, extent: float) -> ObjectSpec:
    hx = extent / 2
    hy = hx * _ratio(rng, 0.4, 1.0)
    hz = max(0.012, hx * _ratio(rng, 0.3, 0.9))
    return ObjectSpec("box", (GeomSpec("box", (hx, hy, hz)),), hz, extent)


@register("cylinder")
def _cylinder(rng: np.random.Generator, extent: float) -> ObjectSpec:
    r = max(0.015, extent / 2 * _ratio(rng, 0.4, 0.9))
    h = extent / 2 * _ratio(rng, 0.35, 1.0)
    return ObjectSpec("cylinder", (GeomSpec("cylinder", (r, h)),), h, extent)


@register("capsule")
def _capsule(rng: np.random.Generator, extent: float) -> ObjectSpec:
    r = max(0.012, extent * _ratio(rng, 0.15, 0.3))
    half = max(0.005, extent / 2 - r)
    # lying capsule: axis along x, so it rests stably in the pile
    q = (np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0)
    return ObjectSpec("capsule", (GeomSpec("capsule", (r, half), quat=q),), r, extent)


@register("ellipsoid")
def _ellipsoid(rng: np.random.Generator, extent: float) -> ObjectSpec:
    a = extent / 2
    b = max(0.012, a * _ratio(rng, 0.5, 1.0))
    c = max(0.012, a * _ratio(rng, 0.35, 0.8))
    return ObjectSpec("ellipsoid", (GeomSpec("ellipsoid", (a, b, c)),), c, extent)


def _bars(shape: str, extent: float, t: float, hz: float) -> list[GeomSpec]:
    """Boxes of thickness ``t`` forming an L, T or U of overall size ``extent`` (x, y)."""
    h = extent / 2
    bar_x = GeomSpec("box", (h, t / 2, hz), (0.0, 0.0, 0.0))
    if shape == "L":
        return [
            GeomSpec("box", (h, t / 2, hz), (0.0, -h + t / 2, 0.0)),
            GeomSpec("box", (t / 2, h - t / 2, hz), (-h + t / 2, t / 2, 0.0)),
        ]
    if shape == "T":
        return [
            GeomSpec("box", (h, t / 2, hz), (0.0, h - t / 2, 0.0)),
            GeomSpec("box", (t / 2, h - t / 2, hz), (0.0, -t / 2, 0.0)),
        ]
    if shape == "U":
        return [
            GeomSpec("box", (h, t / 2, hz), (0.0, -h + t / 2, 0.0)),
            GeomSpec("box", (t / 2, h - t / 2, hz), (-h + t / 2, t / 2, 0.0)),
            GeomSpec("box", (t / 2, h - t / 2, hz), (h - t / 2, t / 2, 0.0)),
        ]
    return [bar_x]


@register("compound")
def _compound(rng: np.random.Generator, extent: float) -> ObjectSpec:
    shape = str(rng.choice(["L", "T", "U"]))
    extent = max(extent, 0.06)  # thin bars of a tiny L are not graspable nor visible
    t = max(0.014, extent * _ratio(rng, 0.22, 0.35))
    hz = max(0.01, extent * _ratio(rng, 0.12, 0.25))
    return ObjectSpec("compound", tuple(_bars(shape, extent, t, hz)), hz, extent, {"shape": shape})


@register("mesh")
def _mesh(rng: np.random.Generator, extent: float) -> ObjectSpec:
    # random points on a squashed ellipsoid; MuJoCo takes their convex hull
    n = int(rng.integers(10, 24))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    radii = np.array([extent / 2, extent / 2 * _ratio(rng, 0.5, 1.0), extent / 2 * _ratio(rng, 0.35, 0.8)])
    v = d * radii * rng.uniform(0.8, 1.0, size=(n, 1))
    return ObjectSpec("mesh", (GeomSpec("mesh", vertices=v.astype(np.float64)),), float(radii[2]), extent)


def generate_object(
    rng: np.random.Generator, families: tuple[str, ...], size: tuple[float, float]
) -> ObjectSpec:
    """Draw one object: a family uniformly from ``families``, its extent uniformly from ``size``."""
    name = families[int(rng.integers(len(families)))]
    extent = float(rng.uniform(*size))
    return FAMILIES[name](rng, extent)
