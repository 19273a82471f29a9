"""Small rigid-body helpers shared by io, sim and perception."""

from __future__ import annotations

import numpy as np


def quat_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a unit quaternion given as (x, y, z, w)."""
    x, y, z, w = np.asarray(q_xyzw, dtype=np.float64) / np.linalg.norm(q_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a (3, 3) rotation matrix, w >= 0."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat()
    return q if q[3] >= 0 else -q


def unproject_depth(depth: np.ndarray, K: np.ndarray, dtype: type | None = None) -> np.ndarray:
    """(H, W, 3) points in the camera optical frame from (H, W) metres depth (NaN kept), computed
    in float64 (float32 depth times float64 intrinsics); ``dtype`` (e.g. ``np.float32``) writes
    them rounded to that type without a float64 copy of the cloud."""
    h, w = depth.shape
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    u = np.arange(w, dtype=np.float32)[None, :]
    v = np.arange(h, dtype=np.float32)[:, None]
    z = depth.astype(np.float32)
    if dtype is None:
        return np.stack(((u - cx) / fx * z, (v - cy) / fy * z, z), axis=-1)
    out = np.empty((h, w, 3), dtype=dtype)
    np.multiply((u - cx) / fx, z, out=out[..., 0])
    np.multiply((v - cy) / fy, z, out=out[..., 1])
    out[..., 2] = z
    return out


def transform_points(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply (4, 4) ``T`` to points of shape (..., 3); returns float32 of the same shape."""
    flat = pts.reshape(-1, 3).astype(np.float64)
    out = flat @ T[:3, :3].T + T[:3, 3]
    return out.reshape(pts.shape).astype(np.float32)


def project_points(pts_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(N, 2) float pixel coordinates (u, v) of (N, 3) camera-frame points (z > 0 assumed)."""
    z = pts_cam[:, 2]
    u = K[0, 0] * pts_cam[:, 0] / z + K[0, 2]
    v = K[1, 1] * pts_cam[:, 1] / z + K[1, 2]
    return np.stack((u, v), axis=1)


def intrinsics_problem(K: np.ndarray) -> str | None:
    """What makes the pinhole matrix ``K`` (3, 3) unusable for unprojection, or None: the focal
    lengths fx = K[0, 0] and fy = K[1, 1] must be finite and > 0, the principal point cx = K[0, 2],
    cy = K[1, 2] finite."""
    K = np.asarray(K, dtype=np.float64)
    for name, v in (("fx", K[0, 0]), ("fy", K[1, 1])):
        if not (np.isfinite(v) and v > 0):
            return f"{name} = {float(v)!r} must be a finite number > 0"
    for name, v in (("cx", K[0, 2]), ("cy", K[1, 2])):
        if not np.isfinite(v):
            return f"{name} = {float(v)!r} must be a finite number"
    return None
