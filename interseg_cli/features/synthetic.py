"""Ray-cast synthetic tabletop scenes with known geometry (tests, benchmarks, known answers).

A pinhole camera looks down at a table (the plane z = 0 of the base frame, ``table_half`` metres
each side; the floor lies 0.7 m below it) with axis-aligned boxes on it. Every pixel's ray is
intersected exactly with the boxes and the planes, so heights, voids and occlusions are known.
Superpixels are image tiles within each box's mask; each pile (group of boxes) is one cluster and
one scene graph, edges between touching tiles. Textures are seeded (``numpy.random.Generator``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from interseg_cli.perception.synthetic import look_at
from interseg_cli.perception.types import PerceivedScene, Plane, SceneGraph, Vertex

FLOOR_Z = -0.7


@dataclass(frozen=True)
class Box:
    """Axis-aligned box resting on the table: centre (x, y), size (sx, sy, sz), RGB colour,
    ``stripes``: 0 none, 1 stripes along x, 2 stripes along y; ``pile`` = cluster index."""

    x: float
    y: float
    sx: float
    sy: float
    sz: float
    color: tuple[int, int, int] = (200, 40, 40)
    stripes: int = 0
    pile: int = 0


def intrinsics(width: int = 640, height: int = 480, fov_x_deg: float = 58.0) -> np.ndarray:
    """(3, 3) K of an Xtion-like camera."""
    f = width / 2 / np.tan(np.radians(fov_x_deg) / 2)
    return np.array([[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1.0]])


@dataclass
class SyntheticScene:
    """A rendered scene: the PerceivedScene plus the ground-truth box index per pixel."""

    scene: PerceivedScene
    box_ids: np.ndarray  # (H, W) int32, -1 = table/floor/background
    boxes: list[Box] = field(default_factory=list)


def render(
    boxes: list[Box],
    *,
    width: int = 640,
    height: int = 480,
    eye: tuple[float, float, float] = (0.0, -0.55, 0.75),
    target: tuple[float, float, float] = (0.0, 0.0, 0.0),
    table_half: float = 0.5,
    tile: int = 16,
    rng: np.random.Generator | None = None,
) -> SyntheticScene:
    """Ray-cast ``boxes`` into a PerceivedScene (points NaN where a ray hits nothing)."""
    rng = rng if rng is not None else np.random.default_rng(0)
    K = intrinsics(width, height)
    T = look_at(eye, target)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    d_cam = np.stack(((u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)), -1)
    d = d_cam.reshape(-1, 3) @ T[:3, :3].T
    C = T[:3, 3]
    n = len(d)
    best_t = np.full(n, np.inf)
    hit = np.full(n, -1, dtype=np.int64)  # -1 none, -2 table, -3 floor, >= 0 box
    with np.errstate(divide="ignore", invalid="ignore"):
        for z, code, half in ((0.0, -2, table_half), (FLOOR_Z, -3, np.inf)):
            t = (z - C[2]) / d[:, 2]
            p = C + t[:, None] * d
            ok = (t > 0) & (np.abs(p[:, 0]) <= half) & (np.abs(p[:, 1]) <= half) & (t < best_t)
            best_t[ok], hit[ok] = t[ok], code
        for i, b in enumerate(boxes):
            lo = np.array([b.x - b.sx / 2, b.y - b.sy / 2, 0.0])
            hi = np.array([b.x + b.sx / 2, b.y + b.sy / 2, b.sz])
            t1, t2 = (lo - C) / d, (hi - C) / d
            tmin = np.nanmax(np.minimum(t1, t2), axis=1)
            tmax = np.nanmin(np.maximum(t1, t2), axis=1)
            ok = (tmax >= tmin) & (tmin > 0) & (tmin < best_t)
            best_t[ok], hit[ok] = tmin[ok], i
    pts = C + np.where(np.isfinite(best_t), best_t, np.nan)[:, None] * d
    pts[hit == -1] = np.nan
    colour = np.zeros((n, 3), dtype=np.float64)
    colour[hit == -2] = (150, 140, 130)
    colour[hit == -3] = (60, 60, 60)
    for i, b in enumerate(boxes):
        m = hit == i
        col = np.tile(np.asarray(b.color, float), (int(m.sum()), 1))
        if b.stripes:
            coord = pts[m, 1] if b.stripes == 1 else pts[m, 0]
            dark = (np.floor(coord / 0.01) % 2) == 1
            col[dark] *= 0.35
        colour[m] = col
    colour += rng.normal(0.0, 2.0, colour.shape)
    rgb = np.clip(colour, 0, 255).astype(np.uint8).reshape(height, width, 3)
    box_ids = np.where(hit >= 0, hit, -1).reshape(height, width).astype(np.int32)
    piles = np.array([b.pile for b in boxes] + [-1])
    cluster_labels = piles[np.where(hit >= 0, hit, len(boxes))].reshape(height, width).astype(np.int32)
    points = pts.reshape(height, width, 3).astype(np.float32)
    valid = np.isfinite(points).all(axis=2)
    superpixels, graphs = _graphs(rgb, points, box_ids, cluster_labels, tile)
    scene = PerceivedScene(
        rgb=rgb,
        points=points,
        valid=valid,
        plane=Plane(np.array([0.0, 0.0, 1.0]), 0.0),
        cluster_labels=cluster_labels,
        superpixels=superpixels,
        graphs=graphs,
        K=K,
        base_T_camera=T,
    )
    return SyntheticScene(scene, box_ids, list(boxes))


def _graphs(
    rgb: np.ndarray, points: np.ndarray, box_ids: np.ndarray, clusters: np.ndarray, tile: int
) -> tuple[np.ndarray, list[SceneGraph]]:
    """Tile superpixels inside each box mask, one graph per cluster, edges between touching tiles."""
    h, w = box_ids.shape
    ty, tx = np.divmod(np.arange(h * w), w)
    tiles_per_row = (w + tile - 1) // tile
    tile_idx = (ty // tile) * tiles_per_row + (tx // tile)
    n_tiles = tiles_per_row * ((h + tile - 1) // tile)
    flat_box = box_ids.reshape(-1)
    sp = np.where(flat_box >= 0, flat_box * n_tiles + tile_idx, -1)
    ids, inv = np.unique(sp, return_inverse=True)
    dense = np.where(sp >= 0, inv - (1 if ids[0] == -1 else 0), -1).reshape(h, w).astype(np.int32)
    pts = points.reshape(-1, 3)
    flat_rgb = rgb.reshape(-1, 3)
    graphs = []
    cl_flat = clusters.reshape(-1)
    for c in sorted(set(cl_flat[cl_flat >= 0].tolist())):
        members = sorted(set(dense.reshape(-1)[cl_flat == c].tolist()) - {-1})
        pos = {sid: i for i, sid in enumerate(members)}
        verts = []
        for sid in members:
            px = np.flatnonzero(dense.reshape(-1) == sid)
            ys, xs = np.divmod(px, w)
            p = pts[px]
            p = p[np.isfinite(p).all(1)]
            hist = np.bincount(
                (flat_rgb[px, 0] // 64) * 16 + (flat_rgb[px, 1] // 64) * 4 + flat_rgb[px, 2] // 64,
                minlength=64,
            ).astype(float)
            verts.append(
                Vertex(
                    id=int(sid),
                    pixels=px,
                    bbox=(int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1),
                    centroid=p.mean(0),
                    extent=p.max(0) - p.min(0),
                    hist=hist / hist.sum(),
                    cluster=int(c),
                )
            )
        edges = set()
        for a, b in ((dense[:, :-1], dense[:, 1:]), (dense[:-1, :], dense[1:, :])):
            m = (a != b) & (a >= 0) & (b >= 0)
            for i, j in zip(a[m].tolist(), b[m].tolist()):
                if i in pos and j in pos:
                    edges.add((min(pos[i], pos[j]), max(pos[i], pos[j])))
        e = np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)
        graphs.append(SceneGraph(cluster=int(c), vertices=verts, edges=e))
    return dense, graphs
