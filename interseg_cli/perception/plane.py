"""Base-frame point cloud of an observation and its dominant support plane (RANSAC, open3d).

Paper Section VI-A: "the dominant supporting plane is removed from the pointcloud and only the
clusters corresponding to the points above the plane are extracted".
"""

from __future__ import annotations

import numpy as np

from interseg_cli.perception.errors import PerceptionError
from interseg_cli.io.geometry import unproject_depth
from interseg_cli.io.types import Observation
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.types import Plane


def has_tf(base_T_camera: np.ndarray) -> bool:
    """True when the observation carries a real camera pose (identity means 'no TF')."""
    return not np.allclose(base_T_camera, np.eye(4))


def observation_points(obs: Observation, config: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) float32 base-frame points and (H, W) bool validity of one observation.

    Uses the depth image when present, else the organised PointCloud2 (camera frame). Depth
    beyond ``config.max_range`` is treated as missing.
    """
    h, w = obs.rgb.shape[:2]
    if obs.depth is not None and obs.depth.size:
        if obs.depth.shape != (h, w):
            raise PerceptionError(f"depth image is {obs.depth.shape}, colour image is {(h, w)}")
        cam = unproject_depth(obs.depth, obs.camera_info.K)
        z = obs.depth.astype(np.float32, copy=False)  # cam's z, contiguous: faster to test
    elif obs.cloud is not None and obs.cloud.organized:
        cam = obs.cloud.xyz.astype(np.float32)
        if cam.shape[:2] != (h, w):
            raise PerceptionError(f"point cloud is {cam.shape[:2]}, colour image is {(h, w)}")
        z = cam[..., 2]
    else:
        raise PerceptionError("observation has neither a depth image nor an organised point cloud")
    valid = np.isfinite(z) & (z > 0) & (z < config.max_range)
    T = np.asarray(obs.base_T_camera, dtype=np.float64)
    if np.allclose(T, np.eye(4)):
        pts = cam.astype(np.float32, copy=False)  # cam is a fresh array: no second copy
    else:  # float32 throughout: the cloud is 300k points, precision is the sensor's anyway
        pts = (cam.reshape(-1, 3) @ T[:3, :3].T.astype(np.float32) + T[:3, 3].astype(np.float32))
        pts = pts.reshape(cam.shape)
    # flat row indices: much faster than a (H, W) boolean mask on the (H, W, 3) array
    pts.reshape(-1, 3)[np.flatnonzero(~valid)] = np.nan
    return pts, valid


def _fit_lsq(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane (unit normal, offset) through (N, 3) points."""
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    n = vt[2]
    return n, float(-n @ c)


def fit_support_plane(
    pts: np.ndarray, valid: np.ndarray, base_T_camera: np.ndarray, config: PerceptionConfig
) -> Plane:
    """Dominant support plane of a (H, W, 3) base-frame cloud.

    Up to ``plane_max_planes`` RANSAC planes are extracted one after the other. Candidates face
    the right way: with TF within ``plane_up_max_angle`` of base +z (a table, not a wall),
    without TF parallel to the largest plane. Of the candidates holding at least
    ``plane_min_support`` x the inliers of the biggest one, the highest (closest to the camera)
    wins: a table seen standing on a larger floor. The model is refit by least squares on its
    inliers; the normal points towards the camera.
    """
    import open3d as o3d

    idx = np.flatnonzero(valid)
    if len(idx) < 100:
        raise PerceptionError(f"only {len(idx)} valid depth points: cannot find a support plane")
    rng = np.random.default_rng(config.ransac_seed)
    if len(idx) > config.ransac_max_points:  # subsample the indices, copy only those points
        idx = idx[rng.choice(len(idx), config.ransac_max_points, replace=False)]
    flat = np.take(pts.reshape(-1, 3), idx, axis=0).astype(np.float64)
    o3d.utility.random.seed(config.ransac_seed)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    cam_pos = base_T_camera[:3, 3]
    up = np.array([0.0, 0.0, 1.0]) if has_tf(base_T_camera) else None
    cos_max = np.cos(np.deg2rad(config.plane_up_max_angle))
    remaining = flat
    found: list[tuple[np.ndarray, float, int]] = []  # (normal to camera, offset, inliers)
    for _ in range(config.plane_max_planes):
        if len(remaining) < 50:
            break
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(remaining))
        model, inliers = pc.segment_plane(config.ransac_distance, 3, config.ransac_iterations)
        norm = np.linalg.norm(model[:3])
        n, d = np.asarray(model[:3], dtype=np.float64) / norm, float(model[3]) / norm
        if n @ cam_pos + d < 0:
            n, d = -n, -d
        found.append((n, d, len(inliers)))
        mask = np.ones(len(remaining), dtype=bool)
        mask[np.asarray(inliers, dtype=np.int64)] = False
        remaining = remaining[mask]
    # the support plane: facing the right way (base +z with TF, else the largest plane's
    # normal), big enough, and the highest of those (a table stands on the floor)
    ref = up if up is not None else (found[0][0] if found else None)
    ok = [f for f in found if ref is not None and abs(f[0] @ ref) >= cos_max]
    if ok:
        biggest = max(f[2] for f in ok)
        ok = [f for f in ok if f[2] >= config.plane_min_support * biggest]
    if not ok:
        raise PerceptionError(
            f"no plane within {config.plane_up_max_angle} deg of the base z axis "
            f"(tried {config.plane_max_planes}): is base_T_camera right?"
        )
    best = min(ok, key=lambda f: f[0] @ cam_pos + f[1])
    chosen = (best[0], best[1])
    n, d = chosen
    near = np.abs(flat @ n + d) < config.plane_refit_distance
    if near.sum() >= 3:
        n2, d2 = _fit_lsq(flat[near])
        n, d = n2, d2
    if n @ cam_pos + d < 0:
        n, d = -n, -d
    return Plane(normal=n.astype(np.float64), offset=float(d))


def plane_basis(plane: Plane) -> np.ndarray:
    """(3, 2) orthonormal in-plane axes, for 2-D coordinates of points on the plane."""
    n = plane.normal
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return np.stack((u, v), axis=1)


def object_candidates(
    pts: np.ndarray, valid: np.ndarray, plane: Plane, config: PerceptionConfig
) -> np.ndarray:
    """(H, W) bool: points between ``min_height`` and ``max_height`` above the plane whose foot
    lies inside the convex hull of the plane's inliers (``hull_crop``), i.e. on the table."""
    # invalid points are NaN: their height is NaN and every comparison below is False
    height = pts @ plane.normal.astype(np.float32) + np.float32(plane.offset)
    with np.errstate(invalid="ignore"):
        above = (height > config.min_height) & (height < config.max_height)
        on_plane = np.abs(height) < config.ransac_distance
    if not config.hull_crop or on_plane.sum() < 10 or not above.any():
        return above
    import cv2
    from scipy.spatial import ConvexHull, QhullError

    B = plane_basis(plane)
    on_idx = np.flatnonzero(on_plane)
    flat = pts.reshape(-1, 3)
    table2d = np.take(flat, on_idx[:: max(1, len(on_idx) // 5000)], axis=0) @ B
    try:
        hull = table2d[ConvexHull(table2d).vertices]
    except QhullError:
        return above
    # rasterise the hull on a 5 mm grid of the plane and look the candidates up in it
    cell = 0.005
    lo = hull.min(axis=0) - cell
    size = np.ceil((hull.max(axis=0) + cell - lo) / cell).astype(int) + 1
    if size.prod() > 4e7:  # absurdly large plane (outliers): keep every candidate
        return above
    grid = np.zeros((size[1], size[0]), dtype=np.uint8)
    cv2.fillConvexPoly(grid, np.round((hull - lo) / cell).astype(np.int32), 1)
    idx = np.flatnonzero(above)
    q = np.floor((np.take(flat, idx, axis=0) @ B - lo) / cell).astype(np.int64)
    qx, qy = q[:, 0], q[:, 1]
    ok = (qx >= 0) & (qx < size[0]) & (qy >= 0) & (qy < size[1])
    cells = np.clip(qy, 0, size[1] - 1) * size[0] + np.clip(qx, 0, size[0] - 1)  # flat, in the grid
    inside = ok & (grid.ravel()[cells] > 0)
    out = np.zeros(above.size, dtype=bool)
    out[idx[inside]] = True
    return out.reshape(above.shape)
