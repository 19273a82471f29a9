"""Push template (Section IV-A.4): mean FPFH of the point cloud in the best push box by a void.

Reading (see docs/ALGORITHM.md): the object-cluster points of the scene are voxel-downsampled and
projected onto the support plane into an occupancy grid (``void_cell`` metres) around the vertex.
For each of ``push_yaws`` discretised yaws we march from the vertex along that direction to the
first empty cell (a void: free table the gripper can enter), and place a gripper-sized oriented box
(``gripper_width`` wide, ``push_box_length`` long) against the void, extending back towards the
vertex. The box holding most points wins (ties: the lowest yaw index); the feature is the mean
FPFH (open3d, 33 bins) of the points inside it. When no direction reaches a void within
``void_search_radius`` (the vertex is buried), the box is centred on the vertex at yaw 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interseg_cli.features._scene import SceneCache, plane_basis
from interseg_cli.features.config import FPFH_BINS, FeatureConfig


@dataclass(frozen=True)
class PushBox:
    """The chosen box: ``yaw`` (rad, in the plane frame), ``centre`` (2,) plane coords relative
    to the vertex, ``count`` points inside, ``void`` (2,) the void cell it is placed against."""

    yaw: float
    centre: np.ndarray
    count: int
    void: np.ndarray | None


def best_push_box(uv: np.ndarray, config: FeatureConfig) -> tuple[PushBox, np.ndarray]:
    """Choose the push box from object points ``uv`` (N, 2), plane coords relative to the vertex.

    Returns the box and the (N,) bool mask of points inside it.
    """
    cell, R = config.void_cell, config.void_search_radius
    L, W = config.push_box_length, config.gripper_width
    half = int(np.ceil((R + cell) / cell))
    size = 2 * half + 1
    ij = np.floor(uv / cell + 0.5).astype(np.int64) + half
    inside = ((ij >= 0) & (ij < size)).all(axis=1)
    occ = np.zeros((size, size), dtype=bool)
    occ[ij[inside, 0], ij[inside, 1]] = True
    steps = np.arange(0.0, R + 1e-9, cell * 0.5)
    best: tuple[PushBox, np.ndarray] | None = None
    for k in range(config.push_yaws):
        yaw = 2.0 * np.pi * k / config.push_yaws
        d = np.array([np.cos(yaw), np.sin(yaw)])
        ray = np.floor(steps[:, None] * d / cell + 0.5).astype(np.int64) + half
        free = ~occ[ray[:, 0], ray[:, 1]]
        free[0] = False  # the vertex's own cell is never the void
        if not free.any():
            continue
        void = steps[int(np.argmax(free))] * d
        rel = uv - void
        along = rel @ (-d)
        across = rel @ np.array([-d[1], d[0]])
        mask = (along >= 0.0) & (along <= L) & (np.abs(across) <= W / 2)
        count = int(mask.sum())
        if best is None or count > best[0].count:
            best = (PushBox(float(yaw), void - d * L / 2, count, void), mask)
    if best is None:
        mask = (np.abs(uv[:, 0]) <= L / 2) & (np.abs(uv[:, 1]) <= W / 2)
        best = (PushBox(0.0, np.zeros(2), int(mask.sum()), None), mask)
    return best


def push_template(cache: SceneCache, centroid: np.ndarray) -> np.ndarray:
    """(33,) float32 push-template feature of the vertex at base-frame ``centroid`` (3,)."""
    scene, cfg = cache.scene, cache.config
    cloud = cache.fpfh_cloud
    if len(cloud.points) < 3:
        return np.zeros(FPFH_BINS, dtype=np.float32)
    frame = plane_basis(scene.plane.normal)
    rel = cloud.points - np.asarray(centroid, dtype=np.float64)
    uv = rel @ frame[:2].T
    near = (np.abs(uv) <= cfg.void_search_radius + cfg.push_box_length).all(axis=1)
    box, mask = best_push_box(uv[near], cfg)
    if box.count == 0:
        return np.zeros(FPFH_BINS, dtype=np.float32)
    return cloud.fpfh_of(np.flatnonzero(near)[mask]).mean(axis=0).astype(np.float32)
