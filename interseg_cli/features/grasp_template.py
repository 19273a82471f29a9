"""Grasp template (Section IV-A.5): a local heightmap in a top-down gripper frame, pooled.

After Herzog et al. (2014): a square of ``grasp_cells`` x ``grasp_cells`` cells over
``grasp_extent`` metres (30 x 30 over 0.15 m), centred on the vertex centroid projected onto the
support plane, z along the plane normal, x along the principal axis of the vertex (or base x).
Every cell gets one state:

- SOLID: a point above the table (height > ``table_tolerance``) falls in it; its value is the
  highest such point's height;
- TABLE: points fall in it, all within the tolerance of the plane;
- EMPTY: no table there: the points in it lie below the plane, or the camera ray through the
  cell's table point sees farther than the plane (off the table's edge);
- OCCLUDED: the camera ray to the cell's table point is blocked by something nearer than it
  (or has no depth reading / leaves the image): the cell's contents are unknown.

Pooling to 34 values (:func:`pool_heightmap`): over a 3 x 3 grid of blocks, the max solid height
(9), the mean solid height (9) and the occluded fraction (9); the global fractions of solid,
occluded, empty and table cells (4); the max solid height of the central 2 x 2 cells, the max
solid height of the map and the standard deviation of solid heights (3).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from interseg_cli.features.config import GRASP_POOLED, GraspYaw

if TYPE_CHECKING:
    from interseg_cli.features._scene import SceneCache

SOLID, OCCLUDED, EMPTY, TABLE = 0, 1, 2, 3
STATE_NAMES = ("solid", "occluded", "empty", "table")


def gripper_frame(
    cache: SceneCache, pixels: np.ndarray, centroid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Origin (3,) on the plane below ``centroid`` and (3, 3) rows (x, y, n) of the gripper frame."""
    from interseg_cli.features._scene import plane_basis

    plane = cache.scene.plane
    c = np.asarray(centroid, dtype=np.float64)
    origin = c - float(plane.signed_distance(c)) * np.asarray(plane.normal, dtype=np.float64)
    frame = plane_basis(plane.normal)
    if cache.config.grasp_yaw is GraspYaw.PRINCIPAL and len(pixels) >= 3:
        pts = np.asarray(cache.scene.points).reshape(-1, 3)[pixels].astype(np.float64)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts) >= 3:
            uv = (pts - origin) @ frame[:2].T
            uv -= uv.mean(axis=0)
            evals, evecs = np.linalg.eigh(uv.T @ uv)
            axis = evecs[:, int(np.argmax(evals))]
            if evals.max() > evals.min() * (1 + 1e-6):
                axis = axis if axis[np.argmax(np.abs(axis))] > 0 else -axis  # deterministic sign
                frame = plane_basis(plane.normal, axis[0] * frame[0] + axis[1] * frame[1])
    return origin, frame


def heightmap(cache: SceneCache, pixels: np.ndarray, centroid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """States (G, G) int8 and heights (G, G) float32 (metres above the plane, 0 unless SOLID).

    Row index follows the frame's x axis, column its y axis.
    """
    cfg = cache.config
    G, E = cfg.grasp_cells, cfg.grasp_extent
    cell = E / G
    origin, frame = gripper_frame(cache, pixels, centroid)
    bbox = cache.roi(origin, frame, E / 2 * np.sqrt(2.0))
    pts, _ = cache.roi_points(bbox)
    rel = (pts - origin) @ frame.T  # (N, 3): x, y, height
    ij = np.floor((rel[:, :2] + E / 2) / cell).astype(np.int64)
    ok = ((ij >= 0) & (ij < G)).all(axis=1)
    ij, h = ij[ok], rel[ok, 2]
    flat = ij[:, 0] * G + ij[:, 1]
    tol = cfg.table_tolerance
    heights = np.full(G * G, -np.inf)
    solid = h > tol
    np.maximum.at(heights, flat[solid], h[solid])
    has_solid = np.isfinite(heights)
    has_table = np.zeros(G * G, bool)
    has_table[flat[np.abs(h) <= tol]] = True
    has_below = np.zeros(G * G, bool)
    has_below[flat[h < -tol]] = True
    states = np.full(G * G, -1, dtype=np.int8)
    states[has_solid] = SOLID
    states[~has_solid & has_table] = TABLE
    states[~has_solid & ~has_table & has_below] = EMPTY
    # cells without points: cast the camera ray to the cell's table point
    rest = np.flatnonzero(states < 0)
    if len(rest):
        ci, cj = np.divmod(rest, G)
        centres = (
            origin
            + ((ci + 0.5) * cell - E / 2)[:, None] * frame[0]
            + ((cj + 0.5) * cell - E / 2)[:, None] * frame[1]
        )
        uv, z_cell = cache.project(centres)
        u = np.floor(uv[:, 0]).astype(np.int64)
        v = np.floor(uv[:, 1]).astype(np.int64)
        inimg = (z_cell > 0) & (u >= 0) & (u < cache.w) & (v >= 0) & (v < cache.h)
        z_seen = np.full(len(rest), np.nan)
        z_seen[inimg] = cache.cam_z[v[inimg], u[inimg]]
        m = cfg.occlusion_margin
        st = np.full(len(rest), OCCLUDED, dtype=np.int8)  # no reading / outside: unknown
        st[z_seen > z_cell + m] = EMPTY
        st[np.abs(z_seen - z_cell) <= m] = TABLE
        states[rest] = st
    heights[~has_solid] = 0.0
    return states.reshape(G, G), heights.reshape(G, G).astype(np.float32)


def pool_heightmap(states: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """(34,) float32 pooled grasp template of a (G, G) state/height map (G a multiple of 3)."""
    G = states.shape[0]
    b = G // 3
    solid = states == SOLID
    out = []
    blocks = [(slice(r * b, (r + 1) * b), slice(c * b, (c + 1) * b)) for r in range(3) for c in range(3)]
    out += [float(heights[s][solid[s]].max()) if solid[s].any() else 0.0 for s in blocks]
    out += [float(heights[s][solid[s]].mean()) if solid[s].any() else 0.0 for s in blocks]
    out += [float((states[s] == OCCLUDED).mean()) for s in blocks]
    out += [float((states == k).mean()) for k in (SOLID, OCCLUDED, EMPTY, TABLE)]
    c0, c1 = G // 2 - 1, G // 2 + 1
    centre = solid[c0:c1, c0:c1]
    out.append(float(heights[c0:c1, c0:c1][centre].max()) if centre.any() else 0.0)
    out.append(float(heights[solid].max()) if solid.any() else 0.0)
    out.append(float(heights[solid].std()) if solid.any() else 0.0)
    v = np.asarray(out, dtype=np.float32)
    assert len(v) == GRASP_POOLED
    return v


def grasp_template(cache: SceneCache, pixels: np.ndarray, centroid: np.ndarray) -> np.ndarray:
    """(34,) float32 grasp-template feature of the vertex (``pixels`` flat indices, ``centroid``)."""
    return pool_heightmap(*heightmap(cache, pixels, centroid))


__all__ = [
    "SOLID",
    "OCCLUDED",
    "EMPTY",
    "TABLE",
    "STATE_NAMES",
    "gripper_frame",
    "heightmap",
    "pool_heightmap",
    "grasp_template",
]
