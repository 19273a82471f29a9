"""Base-frame point cloud of an observation, its support plane (RANSAC) and the object
candidates above it.

Paper Section VI-A: "the dominant supporting plane is removed from the pointcloud and only the
clusters corresponding to the points above the plane are extracted". Candidates are the points
higher above the plane than the sensor's noise at their range (``height_threshold``) whose foot
lies on the table (``table.TableRegion``).
"""

from __future__ import annotations

import numpy as np

from interseg_cli.io.depth_noise import axial_sigma
from interseg_cli.io.geometry import add_to_rows, unproject_depth
from interseg_cli.io.types import Observation
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.errors import PerceptionError
from interseg_cli.perception.table import TableCells, TableRegion
from interseg_cli.perception.types import Plane


def has_tf(base_T_camera: np.ndarray) -> bool:
    """True when the observation carries a real camera pose (identity means 'no TF')."""
    return not np.allclose(base_T_camera, np.eye(4))


def transform_cloud(cam: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(..., 3) points ``T @ p`` with T in float32 (float32 points stay float32: the cloud is 300k
    points, precision is the sensor's anyway; float64 points give float64; run under
    ``pipeline.one_blas_thread``)."""
    T = np.asarray(T, dtype=np.float64)
    flat = cam.reshape(-1, 3) @ T[:3, :3].T.astype(np.float32)
    add_to_rows(flat, T[:3, 3].astype(np.float32))  # the sums of ``+ t``, without numpy's 3-wide loop
    return flat.reshape(cam.shape)


def observation_points(
    obs: Observation, config: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H, W, 3) base-frame points, (H, W) bool validity and (H, W) float32 range along the
    optical axis (NaN where invalid) of one observation. The points are float32, except those
    of a depth image with a camera pose: its float64 unprojection moved by ``transform_cloud``
    stays float64.

    Uses the depth image when present, else the organised PointCloud2 (camera frame). Depth
    beyond ``config.max_range`` is treated as missing.
    """
    h, w = obs.rgb.shape[:2]
    T = np.asarray(obs.base_T_camera, dtype=np.float64)
    identity = np.allclose(T, np.eye(4))
    if obs.depth is not None and obs.depth.size:
        if obs.depth.shape != (h, w):
            raise PerceptionError(f"depth image is {obs.depth.shape}, colour image is {(h, w)}")
        # without a transform the points are the unprojection rounded to float32: written so
        cam = unproject_depth(obs.depth, obs.camera_info.K, np.float32 if identity else None)
        z = obs.depth.astype(np.float32, copy=False)  # cam's z, contiguous: faster to test
    elif obs.cloud is not None and obs.cloud.organized:
        cam = obs.cloud.xyz.astype(np.float32)
        if cam.shape[:2] != (h, w):
            raise PerceptionError(f"point cloud is {cam.shape[:2]}, colour image is {(h, w)}")
        z = np.ascontiguousarray(cam[..., 2])
    else:
        raise PerceptionError("observation has neither a depth image nor an organised point cloud")
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(z) & (z > 0) & (z < config.max_range)
    if identity:
        pts = cam.astype(np.float32, copy=False)  # cam is a fresh array: no second copy
    else:
        pts = transform_cloud(cam, T)
    # flat row indices: much faster than a (H, W) boolean mask on the (H, W, 3) array
    bad = np.flatnonzero(~valid)
    pts.reshape(-1, 3)[bad] = np.nan
    rng_z = np.array(z, dtype=np.float32, copy=True)
    rng_z.ravel()[bad] = np.nan
    return pts, valid, rng_z


def heights(pts: np.ndarray, plane: Plane) -> np.ndarray:
    """Signed height above ``plane`` of (..., 3) float32 points, float32 (NaN stays NaN)."""
    flat = pts.reshape(-1, 3) @ plane.normal.astype(np.float32) + np.float32(plane.offset)
    return flat.reshape(pts.shape[:-1])


def _fit_lsq(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane (unit normal, offset) through (N, 3) points."""
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    n = vt[2]
    return n, float(-n @ c)


def hashed_integers(seed: int, stream: int, count: int, high: int) -> np.ndarray:
    """(count,) int64 pseudo-random integers in [0, high): SplitMix64 of (seed, stream, k).

    Deterministic per seed like a numpy Generator, without importing ``numpy.random`` (tens of
    milliseconds at start-up, more than a warm RANSAC)."""
    k = np.arange(count, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = (
            k + np.uint64((seed * 0x632BE59BD9B4E019 + stream * 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF)
        ) * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z % np.uint64(max(high, 1))).astype(np.int64)


def median(x: np.ndarray) -> float:
    """Median of a 1-D array by partition (``np.median`` imports ``numpy.ma`` on first use)."""
    n = len(x)
    part = np.partition(x, [(n - 1) // 2, n // 2])
    return float(0.5 * (part[(n - 1) // 2] + part[n // 2]))


def ransac_plane(
    points: np.ndarray, distance: float, iterations: int, seed: int, stream: int = 0
) -> tuple[np.ndarray, float, np.ndarray]:
    """RANSAC plane of (N, 3) float64 points: ``iterations`` random triples; each plane is
    scored on every fifth point, the best tenth again on all points, and the one with the most
    points within ``distance`` wins (ties: the better first score, then the first drawn). Returns (unit normal, offset,
    (M,) inlier indices). The triples come from ``hashed_integers(seed, stream)``."""
    n = len(points)
    tri = hashed_integers(seed, stream, iterations * 3, n).reshape(iterations, 3)
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    nrm = np.cross(b - a, c - a)
    length = np.sqrt((nrm**2).sum(axis=1))
    ok = length > 1e-12
    if not ok.any():
        raise PerceptionError(f"RANSAC found no plane through {n} points (all collinear?)")
    nrm = nrm[ok] / length[ok, None]
    off = -(nrm * a[ok]).sum(axis=1)
    # preemptive scoring: every hypothesis on a fixed 1/5 of the points, the best 10 % on all
    probe = points[::5] if n >= 2000 else points
    counts = (np.abs(probe @ nrm.T + off) < distance).sum(axis=0)
    top = np.argsort(-counts, kind="stable")[: max(1, len(nrm) // 10)]
    full = (np.abs(points @ nrm[top].T + off[top]) < distance).sum(axis=0)
    best = int(top[int(np.argmax(full))])
    inliers = np.flatnonzero(np.abs(points @ nrm[best] + off[best]) < distance)
    return nrm[best], float(off[best]), inliers


def _ransac_open3d(
    points: np.ndarray, distance: float, iterations: int
) -> tuple[np.ndarray, float, np.ndarray]:
    """open3d's ``segment_plane`` with the same contract as ``ransac_plane``."""
    import open3d as o3d

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    model, inliers = pc.segment_plane(distance, 3, iterations)
    norm = np.linalg.norm(model[:3])
    return (
        np.asarray(model[:3], dtype=np.float64) / norm,
        float(model[3]) / norm,
        np.asarray(inliers, dtype=np.int64),
    )


def fit_support_plane(
    pts: np.ndarray, valid: np.ndarray, base_T_camera: np.ndarray, config: PerceptionConfig
) -> Plane:
    """The table's plane in a (H, W, 3) base-frame cloud.

    RANSAC runs on ``ransac_max_points`` evenly spaced valid pixels. Up to
    ``plane_max_planes`` planes are extracted one after the other (numpy, or
    open3d's ``segment_plane`` with ``geometry_backend = "open3d"``). Candidates face the right
    way: with TF within ``plane_up_max_angle`` of base +z (a table, not a wall), without TF
    parallel to the largest plane, and the camera looks down on them (it is on the side the
    normal points to). Of the candidates holding at least ``plane_min_support`` x the inliers of
    the biggest one, ``table_plane = "nearest"`` takes the one nearest the camera (a table seen
    standing on a larger floor), ``"largest"`` the one with most inliers. The model is refit by
    least squares on its inliers; the normal points towards the camera.
    """
    idx = np.flatnonzero(valid)
    if len(idx) < 100:
        raise PerceptionError(f"only {len(idx)} valid depth points: cannot find a support plane")
    if len(idx) > config.ransac_max_points:  # evenly spaced valid pixels from a seeded start
        step = len(idx) / config.ransac_max_points
        start = float(hashed_integers(config.ransac_seed, 99, 1, 1 << 20)[0]) / (1 << 20) * step
        idx = idx[(start + step * np.arange(config.ransac_max_points)).astype(np.int64)]
    flat = np.take(pts.reshape(-1, 3), idx, axis=0).astype(np.float64)
    if config.geometry_backend == "open3d":
        import open3d as o3d

        o3d.utility.random.seed(config.ransac_seed)
    cam_pos = np.asarray(base_T_camera, dtype=np.float64)[:3, 3]
    up = np.array([0.0, 0.0, 1.0]) if has_tf(base_T_camera) else None
    cos_max = np.cos(np.deg2rad(config.plane_up_max_angle))
    remaining = flat
    found: list[tuple[np.ndarray, float, int]] = []  # (normal to camera, offset, inliers)
    for attempt in range(config.plane_max_planes):
        if len(remaining) < 50:
            break
        if config.geometry_backend == "open3d":
            n, d, inliers = _ransac_open3d(remaining, config.ransac_distance, config.ransac_iterations)
        else:
            n, d, inliers = ransac_plane(
                remaining, config.ransac_distance, config.ransac_iterations, config.ransac_seed, attempt
            )
        if n @ cam_pos + d < 0:
            n, d = -n, -d
        found.append((n, d, len(inliers)))
        mask = np.ones(len(remaining), dtype=bool)
        mask[inliers] = False
        remaining = remaining[mask]
    ref = up if up is not None else (found[0][0] if found else None)
    ok = [f for f in found if ref is not None and abs(f[0] @ ref) >= cos_max]
    if up is not None:  # with TF the normal towards the camera must point up: the camera is above
        ok = [f for f in ok if f[0] @ up > 0]
    if ok:
        biggest = max(f[2] for f in ok)
        ok = [f for f in ok if f[2] >= config.plane_min_support * biggest]
    if not ok:
        raise PerceptionError(
            f"no plane within {config.plane_up_max_angle} deg of the base z axis "
            f"(tried {config.plane_max_planes}): is base_T_camera right?"
        )
    if config.table_plane == "largest":
        best = max(ok, key=lambda f: f[2])
    else:
        best = min(ok, key=lambda f: f[0] @ cam_pos + f[1])
    n, d = best[0], best[1]
    near = np.abs(flat @ n + d) < config.plane_refit_distance
    if near.sum() >= 3:
        n, d = _fit_lsq(flat[near])
    if n @ cam_pos + d < 0:
        n, d = -n, -d
    return Plane(normal=np.asarray(n, dtype=np.float64), offset=float(d))


def noise_scale(height: np.ndarray, z: np.ndarray, on_plane: np.ndarray) -> float:
    """How much noisier the table's depth is than ``axial_sigma`` predicts (>= 1).

    Uses the plane inliers *below* the plane (object bases and thin objects only add heights
    above it): for a zero-mean Gaussian, median(|h| / sigma(z)) = 0.6745 x the true ratio."""
    with np.errstate(invalid="ignore"):
        sel = np.flatnonzero(on_plane & (height < 0))
    if len(sel) < 200:
        return 1.0
    r = -np.take(height, sel) / axial_sigma(np.take(z, sel))
    return float(max(1.0, median(r) / 0.6745))


def height_threshold(z: np.ndarray, scale: float, config: PerceptionConfig) -> np.ndarray:
    """(H, W) float32 minimum object height at range ``z``: ``max(min_height,
    height_noise_k x scale x axial_sigma(z))``."""
    return np.maximum(
        np.float32(config.min_height),
        np.float32(config.height_noise_k * scale) * axial_sigma(z.astype(np.float32, copy=False)),
    )


def object_candidates(
    pts: np.ndarray,
    height: np.ndarray,
    threshold: np.ndarray,
    table: TableRegion | None,
    config: PerceptionConfig,
    cells: TableCells | None = None,
) -> np.ndarray:
    """(H, W) bool: points higher above the plane than ``threshold`` (and below ``max_height``)
    whose foot lies on the table (``table``; every such point when it is None). ``cells``: the
    frame's shared table cells of ``pts`` (filled for these points)."""
    # invalid points are NaN: their height is NaN and every comparison below is False
    with np.errstate(invalid="ignore"):
        above = (height > threshold) & (height < np.float32(config.max_height))
    if table is None or not config.hull_crop or not above.any():
        return above
    idx = np.flatnonzero(above)
    if cells is None:
        inside = table.contains(np.take(pts.reshape(-1, 3), idx, axis=0))
    else:
        inside = table.contains_cells(cells.of(idx))
    out = np.zeros(above.size, dtype=bool)
    out[idx[inside]] = True
    return out.reshape(above.shape)
