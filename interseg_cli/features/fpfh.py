"""FPFH descriptors (open3d) of point clouds: the building block of the push template.

Normals are estimated on the voxel-downsampled cloud and turned to face the camera, so results
are deterministic; each of FPFH's three 11-bin histograms is normalised to sum to 1.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from interseg_cli.features.config import FPFH_BINS, FeatureConfig
from interseg_cli.features.errors import FeatureError


def prepare_cloud(points: np.ndarray, camera_pos: np.ndarray, config: FeatureConfig) -> Any:
    """open3d cloud of (N, 3) points, voxel-downsampled, normals estimated and turned to face
    the camera (so that results are deterministic)."""
    import open3d as o3d

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    try:
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        pcd = pcd.voxel_down_sample(config.fpfh_voxel)
        if len(pcd.points) >= 3:
            pcd.estimate_normals(
                o3d.geometry.KDTreeSearchParamHybrid(radius=config.fpfh_normal_radius, max_nn=30)
            )
            pcd.orient_normals_towards_camera_location(np.asarray(camera_pos, dtype=np.float64))
    except RuntimeError as err:  # open3d reports bad input as RuntimeError
        raise FeatureError(
            f"push template: open3d cannot prepare a cloud of {len(pts)} points "
            f"(voxel {config.fpfh_voxel} m): {err}"
        ) from err
    return pcd


def fpfh_at(pcd: Any, indices: np.ndarray, config: FeatureConfig) -> np.ndarray:
    """(len(indices), 33) float32 FPFH of the given points of a :func:`prepare_cloud` cloud.

    Each of FPFH's three 11-bin angle histograms is normalised to sum to 1. Computing a subset
    gives exactly the values of the full computation (open3d's ``indices`` argument).
    """
    import open3d as o3d

    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    if len(idx) == 0 or len(pcd.points) < 3:
        return np.zeros((len(idx), FPFH_BINS), dtype=np.float32)
    try:
        feat = o3d.pipelines.registration.compute_fpfh_feature(
            pcd, o3d.geometry.KDTreeSearchParamHybrid(radius=config.fpfh_radius, max_nn=100), idx.tolist()
        )
    except RuntimeError as err:
        raise FeatureError(f"push template: open3d FPFH of {len(idx)} points failed: {err}") from err
    sub = np.asarray(feat.data, dtype=np.float64).T.reshape(-1, 3, 11)
    sums = sub.sum(axis=2, keepdims=True)  # open3d's scale differs between versions (100, 200)
    f = np.where(sums > 0, sub / np.maximum(sums, 1e-12), 0.0).reshape(-1, FPFH_BINS)
    return f.astype(np.float32)


def fpfh_descriptors(
    points: np.ndarray, camera_pos: np.ndarray, config: FeatureConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Voxel-downsampled points (M, 3) float64 of (N, 3) ``points`` and their FPFH (M, 33)."""
    pcd = prepare_cloud(points, camera_pos, config)
    return np.asarray(pcd.points), fpfh_at(pcd, np.arange(len(pcd.points)), config)


def mean_fpfh(points: np.ndarray, camera_pos: np.ndarray, config: FeatureConfig) -> np.ndarray:
    """(33,) float32 mean FPFH of a point cloud (the descriptor of a push box, standalone)."""
    _, f = fpfh_descriptors(points, camera_pos, config)
    return f.mean(axis=0).astype(np.float32) if len(f) else np.zeros(FPFH_BINS, np.float32)
