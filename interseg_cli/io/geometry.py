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
    out: np.ndarray = np.empty((h, w, 3), dtype=dtype)
    np.multiply((u - cx) / fx, z, out=out[..., 0])
    np.multiply((v - cy) / fy, z, out=out[..., 1])
    out[..., 2] = z
    return out


def finite_rows(a: np.ndarray) -> np.ndarray:
    """(...,) bool: every coordinate of the (..., 3) points ``a`` is finite (what
    ``np.isfinite(a).all(axis=-1)`` gives, ~10x faster than that 3-wide reduction)."""
    a = np.asarray(a)
    if a.shape[-1] != 3:
        return np.isfinite(a).all(axis=-1)
    ok = np.isfinite(a[..., 0])
    ok &= np.isfinite(a[..., 1])
    ok &= np.isfinite(a[..., 2])
    return ok


def add_to_rows(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a += v`` in place for a C-contiguous (N, k) ``a`` and a (k,) ``v``, element for element
    the same sums. numpy broadcasts ``v`` with a k-element inner loop per row, ~10x slower for
    k = 3 than adding a tiled copy of ``v`` to blocks of rows, which is what this does."""
    n, k = a.shape
    if not a.flags.c_contiguous:
        a += v
        return a
    block = 1024
    full = (n // block) * block
    if full:
        tile = np.tile(np.asarray(v).astype(a.dtype), block)
        a[:full].reshape(-1, block * k)[...] += tile
    if full < n:
        a[full:] += v
    return a


def transform_points(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply (4, 4) ``T`` to points of shape (..., 3); returns float32 of the same shape."""
    flat = pts.reshape(-1, 3).astype(np.float64)
    out = flat @ T[:3, :3].T
    if out.dtype == np.result_type(out, T):
        add_to_rows(out, T[:3, 3])
    else:
        out = out + T[:3, 3]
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
