"""Static perception of one observation: cloud -> plane -> clusters -> superpixels -> graphs.

``perceive`` is the single entry point used by features, the online loop, `interseg segment` and
the evaluation; each stage's wall time (``STAGES``) is recorded in ``PerceivedScene.timings_ms``.
"""

from __future__ import annotations

import time
from contextlib import AbstractContextManager, nullcontext

import numpy as np

from interseg_cli.io.geometry import add_to_rows, project_points, transform_points
from interseg_cli.io.types import CameraInfo, Observation
from interseg_cli.perception.artefacts import flying_pixels
from interseg_cli.perception.clusters import euclidean_clusters, relabel_by_size
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.errors import PerceptionError
from interseg_cli.perception.graph import build_graphs
from interseg_cli.perception.plane import (
    fit_support_plane,
    height_threshold,
    heights,
    noise_scale,
    object_candidates,
    observation_points,
)
from interseg_cli.perception.superpixels import cluster_box
from interseg_cli.perception.superpixels import superpixels as compute_superpixels
from interseg_cli.perception.table import TableCells, merge_stacked, on_table_clusters, table_region
from interseg_cli.perception.thin import TableColour, table_coloured, thin_objects
from interseg_cli.perception.types import ColourCamera, PerceivedScene, SceneGraph

_blas = None  # threadpoolctl controller, made on first use (it scans the loaded libraries)
_blas_single = False  # numpy's OpenBLAS was loaded with one thread: nothing to limit


def one_blas_thread() -> AbstractContextManager[object]:
    """Context limiting BLAS to one thread. Perception's products are tall and thin ((N, 3) @
    (3, k) over the 300k-point cloud), where OpenBLAS threads only contend: 68 ms -> 4 ms (same
    values) per 640x480 point transform on a loaded 2-core machine. Nothing to do after
    ``blas_loaded_single_threaded``."""
    global _blas
    if _blas_single:
        return nullcontext()
    if _blas is None:
        from threadpoolctl import ThreadpoolController

        _blas = ThreadpoolController()
    return _blas.limit(limits=1, user_api="blas")


def blas_loaded_single_threaded() -> bool:
    """Record that numpy's BLAS runs on one thread for the whole process, when it does: called
    by whoever set ``OPENBLAS_NUM_THREADS=1`` before numpy was first imported (the ``interseg``
    command for static perception), and numpy's BLAS is OpenBLAS (which reads the variable
    when it loads). ``one_blas_thread`` then skips threadpoolctl's scan of the loaded libraries
    (~6 ms at start-up). True when recorded."""
    global _blas_single
    blas = np.__config__.CONFIG.get("Build Dependencies", {}).get("blas", {})
    _blas_single = "openblas" in str(blas.get("name", "")).lower()
    return _blas_single


# wall time of each rule, in ``PerceivedScene.timings_ms`` (they add up to "total"): the cloud, the
# depth artefacts (found, then given back to their cluster), the support plane (RANSAC),
# the noise-scaled height threshold, the table's extent and the object candidates on it, the
# table's colour model (smear and hole tests), the Euclidean clusters, thin objects by colour,
# clusters on the table and stacked ones joined, superpixels, graphs
STAGES: tuple[str, ...] = (
    "cloud",
    "artefacts",
    "plane",
    "threshold",
    "table",
    "colour",
    "clusters",
    "thin",
    "on_table",
    "superpixels",
    "graph",
    "total",
)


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
    t = dict.fromkeys(STAGES, 0.0)
    t0 = mark = time.perf_counter()

    def lap(stage: str) -> None:  # the time since the last lap goes to ``stage``
        nonlocal mark
        now = time.perf_counter()
        t[stage] += (now - mark) * 1e3
        mark = now

    K = np.asarray(obs.camera_info.K, dtype=np.float64)
    T = np.asarray(obs.base_T_camera, dtype=np.float64)
    pts, valid, z = observation_points(obs, cfg)
    lap("cloud")
    flying = flying_pixels(z, float(K[0, 0]), cfg)
    lap("artefacts")
    plane = fit_support_plane(pts, valid & ~flying, T, cfg)
    height = heights(pts, plane)
    lap("plane")
    with np.errstate(invalid="ignore"):
        on_plane = np.abs(height) < np.float32(cfg.ransac_distance)
    scale = noise_scale(height, z, on_plane)
    threshold = height_threshold(z, scale, cfg)
    lap("threshold")
    table = table_region(pts, on_plane, plane, np.zeros(3), cfg) if cfg.hull_crop else None
    # the table cell under each point, shared by the rules below (computed once per point)
    cells = TableCells(table, pts) if table is not None else None
    cand = object_candidates(pts, height, threshold, table, cfg, cells)
    lap("table")
    colour = None
    if table is not None and not baseline and (cfg.thin_objects or cfg.smear_color_distance > 0):
        colour = TableColour(obs.rgb, height, threshold, valid, cand, plane, table, K, T, cfg)
        cand &= ~table_coloured(colour, cand, cfg)
    lap("colour")
    clusters = euclidean_clusters(pts, cand & ~flying, cfg, voxelized=not baseline)
    lap("clusters")
    if flying.any():
        clusters = attach_artefacts(clusters, cand & flying, cfg.flying_radius + 1)
        # their depth is the sensor's guess between two surfaces: no geometry from it
        valid &= ~flying
        pts.reshape(-1, 3)[np.flatnonzero(flying)] = np.nan
        if cells is not None:
            cells.forget(np.flatnonzero(flying))
    lap("artefacts")
    fillable = ~valid  # holes a superpixel may fill; table-coloured ones are dropped below
    if cfg.thin_objects and colour is not None and table is not None:
        thin, thin_pts = thin_objects(colour, height, valid, clusters >= 0, plane, table, K, T, cfg)
        sel = np.flatnonzero(thin.ravel() >= 0)
        if len(sel):
            n_cl = int(clusters.max()) + 1 if (clusters >= 0).any() else 0
            clusters.ravel()[sel] = thin.ravel()[sel] + n_cl
            pts.reshape(-1, 3)[sel] = thin_pts.reshape(-1, 3)[sel]
            if cells is not None:
                cells.forget(sel)
            valid.ravel()[sel] = True
            fillable.ravel()[sel] = False
    lap("thin")
    links: list[tuple[int, int]] = []
    if table is not None and not baseline and (clusters >= 0).any():
        keep = on_table_clusters(clusters, pts, table, cells)
        lut = np.append(np.where(keep, np.arange(len(keep)), -1), -1).astype(np.int32)  # lut[-1] = -1
        clusters = np.take(lut, clusters)
        merged, links = merge_stacked(clusters, pts, table, cfg.stack_overlap, cells)
        parts = clusters
        clusters = relabel_by_size(merged, cfg.min_cluster_points)
    lap("on_table")
    box = cluster_box(clusters)
    if colour is not None and box is not None:
        # a hole with the table's colour is the table beside an edge, not the object; only the
        # superpixels' box is read
        fill = fillable[box]
        fill &= ~table_coloured(colour, fill, cfg, obs.rgb[box])
    lap("colour")
    if baseline:
        from dataclasses import replace

        plain = replace(cfg, superpixel_scale=1.0, superpixel_per_cluster=False)
        sp = compute_superpixels(obs.rgb, clusters, plain, use_skimage=True)
    else:
        sp = compute_superpixels(obs.rgb, clusters, cfg, fillable=fillable)
    if box is not None:  # superpixels lie in the clusters' box: the rest is -1 anyway
        clusters[box] = _clusters_of_superpixels(sp[box], clusters[box], valid[box])
    else:
        clusters = _clusters_of_superpixels(sp, clusters, valid)
    sp = np.where(clusters >= 0, sp, -1).astype(np.int32, copy=False)
    lap("superpixels")
    graphs = build_graphs(obs.rgb, pts, clusters, sp, cfg)
    if links:
        link_stacks(graphs, parts, links)
    lap("graph")
    t["total"] = (mark - t0) * 1e3
    return PerceivedScene(
        rgb=obs.rgb,
        points=pts,
        valid=valid,
        plane=plane,
        cluster_labels=clusters,
        superpixels=sp,
        graphs=graphs,
        K=K,
        base_T_camera=T,
        timings_ms=t,
        table=table,
        noise_scale=scale,
        colour_camera=colour_camera_of(obs),
    )


def attach_artefacts(clusters: np.ndarray, pixels: np.ndarray, rings: int) -> np.ndarray:
    """Cluster labels with the artefact ``pixels`` (kept out of the clustering, so they chain
    nothing) given back to the mask of the one cluster around them: ring by ring (3x3), a
    pixel whose labelled neighbours all carry one cluster takes it; one between two clusters
    stays out."""
    import cv2

    out = clusters.copy()
    todo = pixels & (out < 0)
    if rings <= 0 or not todo.any():
        return out
    # only the box of the artefact pixels (and one pixel around) can change
    rows, cols = np.flatnonzero(todo.any(axis=1)), np.flatnonzero(todo.any(axis=0))
    win = (slice(max(rows[0] - 1, 0), rows[-1] + 2), slice(max(cols[0] - 1, 0), cols[-1] + 2))
    sub, todo = out[win].copy(), todo[win].copy()
    k3 = np.ones((3, 3), np.uint8)
    # the labels as float32 twice, -1 (for the max) and 2**24 (for the min) where empty, kept up
    # to date pixel by pixel instead of rebuilt every ring
    hi_src = sub.astype(np.float32)
    lo_src = np.where(sub >= 0, hi_src, np.float32(2**24))
    sub_f, todo_f, hi_f, lo_f = sub.reshape(-1), todo.reshape(-1), hi_src.reshape(-1), lo_src.reshape(-1)
    for _ in range(rings):
        hi = cv2.dilate(hi_src, k3).reshape(-1)
        lo = cv2.erode(lo_src, k3).reshape(-1)
        take = np.flatnonzero(todo_f & (hi >= 0) & (hi == lo))
        if len(take) == 0:
            break
        val = hi[take]
        sub_f[take] = val.astype(np.int32)
        hi_f[take] = val
        lo_f[take] = val
        todo_f[take] = False
    out[win] = sub
    return out


def link_stacks(graphs: list[SceneGraph], parts: np.ndarray, links: list[tuple[int, int]]) -> None:
    """Join stacked parts in the graphs (in place): for every stacked pair (a, b) of clusters
    before the merge (``parts``: their labels per pixel), an edge between the two vertices of a
    and b whose 3-D centroids are nearest, unless they are already connected. The occlusion
    that split a bowl's rim from its foot also keeps their superpixels from touching in 3-D."""
    from interseg_cli.perception.graph import graph_components

    flat = parts.ravel()
    n_parts = max(int(flat.max()), 0) + 2  # bins of np.maximum(part, 0) + 1
    for g in graphs:
        if len(g.vertices) < 2:
            continue
        # the most frequent part (+1) of each vertex's pixels, ties to the smaller: one table
        sizes = [len(v.pixels) for v in g.vertices]
        vid = np.repeat(np.arange(len(g.vertices)), sizes)
        pix = np.concatenate([v.pixels for v in g.vertices])
        votes = np.bincount(vid * n_parts + np.maximum(flat[pix], 0) + 1, minlength=len(sizes) * n_parts)
        part = votes.reshape(len(sizes), n_parts).argmax(axis=1) - 1
        cent = np.array([v.centroid for v in g.vertices], dtype=np.float64)
        new = []
        for a, b in links:
            ia, ib = np.flatnonzero(part == a), np.flatnonzero(part == b)
            if len(ia) == 0 or len(ib) == 0:
                continue
            d = np.linalg.norm(cent[ia][:, None, :] - cent[ib][None, :, :], axis=2)
            d = np.where(np.isfinite(d), d, np.inf)
            i, j = np.unravel_index(int(np.argmin(d)), d.shape)
            new.append(tuple(sorted((int(ia[i]), int(ib[j])))))
        if not new:
            continue
        comp = graph_components(g)
        e = [tuple(x) for x in np.asarray(g.edges).reshape(-1, 2).tolist()]
        for u, v in new:
            if comp[u] != comp[v] and (u, v) not in e:
                e.append((u, v))
                comp = np.where(comp == comp[v], comp[u], comp)
        arr = np.array(sorted(set(e)), dtype=np.int64).reshape(-1, 2)
        g.edges = arr


def _clusters_of_superpixels(sp: np.ndarray, clusters: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Cluster labels that agree with the superpixels: every superpixel pixel takes its
    superpixel's cluster (mask holes filled from colour segments join it), pixels without a
    superpixel (dropped fragments) leave their cluster, and a superpixel without one valid 3-D
    point (only filled pixels: it would have no centroid) is dropped."""
    out = np.full(sp.shape, -1, dtype=np.int32)
    on = sp >= 0
    if not on.any():
        return out
    n = int(sp.max()) + 1
    both = on & (clusters >= 0)
    sp_cluster = np.full(n + 1, -1, dtype=np.int32)  # sp_cluster[-1]: no superpixel, no cluster
    sp_cluster[sp[both]] = clusters[both]
    has_point = np.bincount(sp[on & valid], minlength=n) > 0
    sp_cluster[:n][~has_point] = -1
    np.take(sp_cluster, sp, out=out)
    return out


def colour_camera_of(obs: Observation) -> ColourCamera | None:
    """The observation's Bumblebee2 view when it has the image, its CameraInfo and a pose (TF);
    None otherwise (and for an image whose size disagrees with its CameraInfo)."""
    bb, info, pose = obs.bumblebee, obs.bumblebee_info, obs.base_T_bumblebee
    if bb is None or info is None or pose is None:
        return None
    rgb = np.asarray(bb.array)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        return None
    if (info.width, info.height) != (rgb.shape[1], rgb.shape[0]):
        return None
    return ColourCamera(
        "bumblebee", rgb, info, np.asarray(pose, dtype=np.float64), bool(obs.bumblebee_rectified)
    )


def camera_pixels(pts_cam: np.ndarray, info: CameraInfo, *, rectified: bool = True) -> np.ndarray:
    """(N, 2) float pixel coordinates (u, v) in the image of camera ``info`` of (N, 3) points in
    its optical frame (z > 0).

    ``rectified``: the image is the rectified one, so pixels follow the projection matrix P
    applied to the points rotated by R (ROS ``image_geometry``); a CameraInfo without P (all
    zero) falls back to K. Raw image: K with the plumb_bob distortion D (``cv2.projectPoints``).
    """
    import cv2

    pts = np.asarray(pts_cam, dtype=np.float64).reshape(-1, 3)
    P = np.asarray(info.P, dtype=np.float64).reshape(3, 4)
    K = np.asarray(info.K, dtype=np.float64).reshape(3, 3)
    if rectified and np.any(P[:, :3]):
        R = np.asarray(info.R, dtype=np.float64).reshape(3, 3)
        if not np.any(R):
            R = np.eye(3)
        h = add_to_rows((pts @ R.T) @ P[:, :3].T, P[:, 3])  # the sums of ``+ P[:, 3]``
        uv = np.empty((len(h), 2))
        np.divide(h[:, 0], h[:, 2], out=uv[:, 0])
        np.divide(h[:, 1], h[:, 2], out=uv[:, 1])
        return uv
    D = np.asarray(info.D, dtype=np.float64).ravel()
    if rectified or not np.any(D) or len(pts) == 0:
        return project_points(pts, K)
    distorted, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    return np.asarray(distorted).reshape(-1, 2)


def project_masks_to_camera(
    scene: PerceivedScene,
    info: CameraInfo,
    base_T_cam: np.ndarray,
    labels: np.ndarray | None = None,
    *,
    rectified: bool = True,
) -> np.ndarray:
    """(H', W') int32 labels in another camera (the Bumblebee2): every labelled Xtion point is
    projected through ``base_T_cam`` (pose of that camera in the base frame) and the camera's
    calibration (:func:`camera_pixels`: P for a rectified image, K and D for a raw one); the
    nearest point wins each pixel (z-buffer). The pinholes a sparser cloud leaves in a finer image
    are filled from a 3x3 neighbour, only inside the 3x3 closing of the covered pixels, so masks
    do not grow past their silhouette. ``labels`` (H, W) int defaults to
    ``scene.cluster_labels``; -1 = none."""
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
    uv = np.round(camera_pixels(pc, info, rectified=rectified)).astype(np.int64)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < info.width) & (uv[:, 1] >= 0) & (uv[:, 1] < info.height)
    uv, lv, z = uv[inside], lv[inside], pc[inside, 2]
    order = np.argsort(-z, kind="stable")  # far first, near last: near points overwrite
    flat = uv[order, 1] * info.width + uv[order, 0]
    out.ravel()[flat] = lv[order]
    covered = (out >= 0).astype(np.uint8)
    square = np.ones((3, 3), np.uint8)
    holes = (out < 0) & (cv2.morphologyEx(covered, cv2.MORPH_CLOSE, square) > 0)
    if holes.any():
        # labels may exceed float32's exact integers only past 2**24, far beyond an image's
        grown = cv2.dilate((out + 1).astype(np.float32), square).astype(np.int64) - 1
        out[holes] = grown[holes]
    return out
