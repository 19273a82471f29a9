"""Static perception of one observation: cloud -> plane -> clusters -> superpixels -> graphs.

``perceive`` is the single entry point used by features, the online loop, `interseg segment` and
the evaluation; each stage's wall time is recorded in ``PerceivedScene.timings_ms``.
"""

from __future__ import annotations

import time
from contextlib import AbstractContextManager

import numpy as np

from interseg_cli.perception.errors import PerceptionError
from interseg_cli.io.geometry import project_points, transform_points
from interseg_cli.io.types import CameraInfo, Observation
from interseg_cli.perception.clusters import euclidean_clusters
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.graph import build_graphs
from interseg_cli.perception.plane import fit_support_plane, object_candidates, observation_points
from interseg_cli.perception.superpixels import superpixels as compute_superpixels
from interseg_cli.perception.types import PerceivedScene


_blas = None  # threadpoolctl controller, made on first use (it scans the loaded libraries)


def one_blas_thread() -> AbstractContextManager:
    """Context limiting BLAS to one thread. Perception's products are tall and thin ((N, 3) @
    (3, k) over the 300k-point cloud), where OpenBLAS threads only contend: 68 ms -> 4 ms (same
    values) per 640x480 point transform on a loaded 2-core machine."""
    global _blas
    if _blas is None:
        from threadpoolctl import ThreadpoolController

        _blas = ThreadpoolController()
    return _blas.limit(limits=1, user_api="blas")


def perceive(
    obs: Observation,
    config: PerceptionConfig | None = None,
    *,
    baseline: bool = False,
) -> PerceivedScene:
    """Run static perception on one observation (Sections V-A, VI-A of the paper).

    ``obs.rgb`` (H, W, 3) uint8 with ``obs.depth`` (H, W) float32 metres, or an organised
    ``obs.cloud`` when depth is absent. ``baseline=True`` runs the plain composition
    (scikit-image Felzenszwalb at full resolution, DBSCAN on every point) for benchmarking.
    BLAS runs on one thread meanwhile (``one_blas_thread``).
    """
    with one_blas_thread():
        return _perceive(obs, config, baseline)


def _perceive(obs: Observation, config: PerceptionConfig | None, baseline: bool) -> PerceivedScene:
    """``perceive`` without the BLAS thread limit."""
    cfg = config or PerceptionConfig()
    if obs.rgb is None or obs.rgb.ndim != 3 or obs.rgb.shape[2] != 3 or obs.rgb.dtype != np.uint8:
        shape = None if obs.rgb is None else (obs.rgb.shape, obs.rgb.dtype)
        raise PerceptionError(f"observation colour image must be (H, W, 3) uint8, got {shape}")
    t: dict[str, float] = {}
    t0 = time.perf_counter()
    pts, valid = observation_points(obs, cfg)
    t1 = time.perf_counter()
    t["cloud"] = (t1 - t0) * 1e3
    plane = fit_support_plane(pts, valid, obs.base_T_camera, cfg)
    cand = object_candidates(pts, valid, plane, cfg)
    t2 = time.perf_counter()
    t["plane"] = (t2 - t1) * 1e3
    clusters = euclidean_clusters(pts, cand, cfg, voxelized=not baseline)
    t3 = time.perf_counter()
    t["clusters"] = (t3 - t2) * 1e3
    if baseline:
        from dataclasses import replace

        plain = replace(cfg, superpixel_scale=1.0, superpixel_per_cluster=False)
        sp = compute_superpixels(obs.rgb, clusters, plain, use_skimage=True)
    else:
        sp = compute_superpixels(obs.rgb, clusters, cfg)
    # pixels of dropped fragments leave their cluster too, so masks and vertices agree
    clusters = np.where(sp >= 0, clusters, -1).astype(np.int32)
    t4 = time.perf_counter()
    t["superpixels"] = (t4 - t3) * 1e3
    graphs = build_graphs(obs.rgb, pts, clusters, sp, cfg)
    t5 = time.perf_counter()
    t["graph"] = (t5 - t4) * 1e3
    t["total"] = (t5 - t0) * 1e3
    return PerceivedScene(
        rgb=obs.rgb,
        points=pts,
        valid=valid,
        plane=plane,
        cluster_labels=clusters,
        superpixels=sp,
        graphs=graphs,
        K=np.asarray(obs.camera_info.K, dtype=np.float64),
        base_T_camera=np.asarray(obs.base_T_camera, dtype=np.float64),
        timings_ms=t,
    )


def project_masks_to_camera(
    scene: PerceivedScene, info: CameraInfo, base_T_cam: np.ndarray, labels: np.ndarray | None = None
) -> np.ndarray:
    """(H', W') int32 labels in another camera (the Bumblebee2): every labelled Xtion point is
    projected through ``base_T_cam`` (pose of that camera in the base frame) and ``info.K``; the
    nearest point wins each pixel (z-buffer); small holes are closed by a 3x3 dilation.
    ``labels`` defaults to ``scene.cluster_labels``; -1 = none."""
    import cv2

    lab = scene.cluster_labels if labels is None else labels
    sel = (lab >= 0) & scene.valid
    out = np.full((info.height, info.width), -1, dtype=np.int32)
    if not sel.any():
        return out
    cam_T_base = np.linalg.inv(np.asarray(base_T_cam, dtype=np.float64))
    pc = transform_points(cam_T_base, scene.points[sel]).astype(np.float64)
    lv = lab[sel]
    front = pc[:, 2] > 1e-3
    pc, lv = pc[front], lv[front]
    uv = np.round(project_points(pc, np.asarray(info.K, dtype=np.float64))).astype(np.int64)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < info.width) & (uv[:, 1] >= 0) & (uv[:, 1] < info.height)
    uv, lv, z = uv[inside], lv[inside], pc[inside, 2]
    order = np.argsort(-z)  # far first, near last: near points overwrite
    flat = uv[order, 1] * info.width + uv[order, 0]
    out.ravel()[flat] = lv[order]
    # fill the pinholes left by projecting a sparser cloud into a finer image
    shifted = out + 1
    grown = cv2.dilate(shifted.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32) - 1
    holes = out < 0
    out[holes] = grown[holes]
    return out
