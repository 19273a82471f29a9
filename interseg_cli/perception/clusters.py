"""Euclidean clusters of the points above the support plane (DBSCAN, open3d, on a voxel grid).

DBSCAN runs on voxel centroids (one point per occupied ``voxel_size`` cell) and every pixel takes
its voxel's label: the same clusters as on the full cloud for eps >> voxel size, at a fraction of
the cost (measured in bench/bench_perception.py).
"""

from __future__ import annotations

import numpy as np

from interseg_cli.perception.config import PerceptionConfig


def voxelize(pts: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Voxel centroids (V, 3) of (N, 3) points and, per point, the index of its voxel (N,)."""
    keys = np.floor(pts / voxel).astype(np.int64)
    # per-column min / max: numpy's axis-0 reductions over (N, 3) are ~15x slower
    keys -= np.array([keys[:, k].min() for k in range(3)])
    dims = np.array([keys[:, k].max() for k in range(3)]) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, inverse = np.unique(flat, return_inverse=True)
    inverse = inverse.ravel()
    n_vox = int(inverse.max()) + 1 if len(inverse) else 0
    counts = np.bincount(inverse, minlength=n_vox).astype(np.float64)
    cent = np.stack([np.bincount(inverse, weights=pts[:, k], minlength=n_vox) for k in range(3)], 1)
    return cent / counts[:, None], inverse


def dbscan(points: np.ndarray, eps: float, min_points: int) -> np.ndarray:
    """(N,) int labels of open3d DBSCAN over (N, 3) points, -1 = noise."""
    import open3d as o3d

    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    return np.asarray(pc.cluster_dbscan(eps, min_points, print_progress=False), dtype=np.int64)


def relabel_by_size(labels: np.ndarray, min_size: int) -> np.ndarray:
    """Drop labels with fewer than ``min_size`` members (-> -1) and renumber the rest 0..K-1 by
    decreasing size, so cluster ids are deterministic."""
    out = np.full(labels.shape, -1, dtype=np.int32)
    ok = labels >= 0
    if not ok.any():
        return out
    counts = np.bincount(labels[ok])
    keep = np.flatnonzero(counts >= min_size)
    keep = keep[np.argsort(-counts[keep], kind="stable")]
    lut = np.full(len(counts), -1, dtype=np.int32)
    lut[keep] = np.arange(len(keep), dtype=np.int32)
    out[ok] = lut[labels[ok]]
    return out


def euclidean_clusters(
    pts: np.ndarray, candidates: np.ndarray, config: PerceptionConfig, *, voxelized: bool = True
) -> np.ndarray:
    """(H, W) int32 cluster label per pixel (-1 = no cluster) of the candidate object points.

    ``pts``: (H, W, 3) base-frame points; ``candidates``: (H, W) bool points above the plane.
    ``voxelized=False`` runs DBSCAN on every point (the plain composition used as a baseline).
    """
    idx = np.flatnonzero(candidates)
    out = np.full(candidates.size, -1, dtype=np.int32)
    if len(idx) == 0:
        return out.reshape(candidates.shape)
    p = np.take(pts.reshape(-1, 3), idx, axis=0).astype(np.float64)
    if voxelized:
        cent, inverse = voxelize(p, config.voxel_size)
        labels = dbscan(cent, config.dbscan_eps, config.dbscan_min_points)[inverse]
    else:
        labels = dbscan(p, config.dbscan_eps, config.dbscan_min_points)
    # sizes and ids from the candidate pixels only (the others are -1 anyway)
    out[idx] = relabel_by_size(labels, config.min_cluster_points)
    return out.reshape(candidates.shape)
