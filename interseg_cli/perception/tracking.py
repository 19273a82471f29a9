"""Track scene-graph vertices through the frames of a primitive with Farneback optical flow.

Paper Section V-B: "the positions of the vertices of the graph are updated using the Gunnar
Farneback Optical Flow algorithm to obtain the predicted scene graph". Each vertex moves rigidly
by the median flow over its (moved) pixels, frame to frame; the moved masks, 2-D displacements and
3-D centroids form the :class:`Prediction` that matching compares with the next observation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from interseg_cli.io.geometry import transform_points
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.errors import PerceptionError
from interseg_cli.perception.types import PerceivedScene, Vertex


@dataclass
class Prediction:
    """The predicted graph: the old scene's vertices moved by the tracked flow.

    ``keys[i]`` = (graph index, vertex position) of vertex i in ``scene``; ``displacement``
    (N, 2) total image motion (dx, dy) in pixels; ``pixels[i]`` flat indices of the moved mask
    (clipped to the image); ``centroids`` (N, 3) predicted base-frame centroids; ``hists`` (N, B)
    the vertices' appearance histograms; ``timings_ms`` per tracked frame.
    """

    scene: PerceivedScene
    keys: list[tuple[int, int]]
    displacement: np.ndarray
    pixels: list[np.ndarray]
    centroids: np.ndarray
    hists: np.ndarray
    timings_ms: list[float] = field(default_factory=list)


def farneback(
    prev_grey: np.ndarray, next_grey: np.ndarray, config: PerceptionConfig, init: np.ndarray | None = None
) -> np.ndarray:
    """(h, w, 2) float32 Farneback flow between two grey images (OpenCV), at their resolution.
    ``init``: the previous frame's flow as the starting estimate (motion is coherent)."""
    flags = cv2.OPTFLOW_USE_INITIAL_FLOW if init is not None else 0
    return cv2.calcOpticalFlowFarneback(
        prev_grey,
        next_grey,
        None if init is None else init.copy(),
        config.farneback_pyr_scale,
        config.farneback_levels,
        config.farneback_winsize,
        config.farneback_iterations,
        config.farneback_poly_n,
        config.farneback_poly_sigma,
        flags,
    )


def _grey(rgb: np.ndarray, scale: float) -> np.ndarray:
    g = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    return cv2.resize(g, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else g


def group_median(values: np.ndarray, groups: np.ndarray, n: int) -> np.ndarray:
    """(n,) median of ``values`` per group id 0..n-1 (NaN for an empty group)."""
    out = np.full(n, np.nan)
    if len(values) == 0:
        return out
    order = np.lexsort((values, groups))
    counts = np.bincount(groups, minlength=n)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    ok = counts > 0
    lo = starts[ok] + (counts[ok] - 1) // 2
    hi = starts[ok] + counts[ok] // 2
    sv = values[order]
    out[ok] = 0.5 * (sv[lo] + sv[hi])
    return out


def track(
    scene: PerceivedScene,
    frames: Sequence[np.ndarray],
    config: PerceptionConfig | None = None,
    *,
    depths: Sequence[np.ndarray] | None = None,
    last_depth: np.ndarray | None = None,
) -> Prediction:
    """Move every vertex of ``scene`` through ``frames`` ((H, W, 3) uint8, in time order; the
    first flow is from ``scene.rgb`` to ``frames[0]``).

    ``depths`` ((H, W) metres per frame, optional): pixels seen more than
    ``occlusion_margin`` nearer than the vertex was are occluded (the hand passing over) and do
    not vote; a vertex with fewer than ``min_visible_share`` visible pixels holds still.
    ``last_depth`` ((H, W) metres, same camera pose; defaults to ``depths[-1]``) re-samples the
    3-D centroids at the moved masks; without it a centroid shifts by the image motion.
    """
    from interseg_cli.perception.pipeline import one_blas_thread

    with one_blas_thread():  # tall-thin point transforms: BLAS threads only contend
        return _track(scene, frames, config or PerceptionConfig(), depths, last_depth)


def _track(
    scene: PerceivedScene,
    frames: Sequence[np.ndarray],
    cfg: PerceptionConfig,
    depths: Sequence[np.ndarray] | None,
    last_depth: np.ndarray | None,
) -> Prediction:
    """``track`` without the BLAS thread limit."""
    h, w = scene.superpixels.shape
    keys = [(gi, vi) for gi, g in enumerate(scene.graphs) for vi in range(len(g.vertices))]
    verts = [scene.graphs[gi].vertices[vi] for gi, vi in keys]
    n = len(verts)
    pix0 = np.concatenate([v.pixels for v in verts]) if n else np.zeros(0, dtype=np.int64)
    owner = np.repeat(np.arange(n), [len(v.pixels) for v in verts]) if n else np.zeros(0, dtype=np.int64)
    x0 = (pix0 % w).astype(np.float64)
    y0 = (pix0 // w).astype(np.float64)
    disp = np.zeros((n, 2))
    cam_T_base = np.linalg.inv(scene.base_T_camera)
    z0 = transform_points(cam_T_base, scene.points.reshape(-1, 3)[pix0])[:, 2] if n else np.zeros(0)
    if depths is not None and len(depths) != len(frames):
        raise PerceptionError(f"tracking got {len(frames)} frames but {len(depths)} depth images")
    if last_depth is None and depths is not None and len(depths):
        last_depth = depths[-1]
    flat_points = scene.points.reshape(-1, 3)
    s = cfg.flow_scale
    prev = _grey(scene.rgb, s)
    times: list[float] = []
    flow: np.ndarray | None = None
    import time

    for k, frame in enumerate(frames):
        if frame.shape[:2] != (h, w):
            raise PerceptionError(f"tracking frame {k} is {frame.shape[:2]}, the scene is {(h, w)}")
        t0 = time.perf_counter()
        nxt = _grey(frame, s)
        if n and cfg.flow_roi_pad > 0:
            # flow only where the vertices are now (their box, padded): the rest of the view
            # never votes; the previous frame's flow seeds the crop when warm-starting
            rs, cs = _roi(x0 + disp[owner, 0], y0 + disp[owner, 1], cfg.flow_roi_pad, s, prev.shape)
            init = flow[rs, cs] if (flow is not None and cfg.flow_warm_start) else None
            part = farneback(prev[rs, cs], nxt[rs, cs], cfg, init)
            flow = np.zeros(prev.shape + (2,), np.float32)
            flow[rs, cs] = part
        else:
            flow = farneback(prev, nxt, cfg, flow if (cfg.flow_warm_start and k > 0) else None)
        if n:
            xs = np.clip(np.round((x0 + disp[owner, 0]) * s).astype(np.int64), 0, flow.shape[1] - 1)
            ys = np.clip(np.round((y0 + disp[owner, 1]) * s).astype(np.int64), 0, flow.shape[0] - 1)
            f = flow[ys, xs] / s
            vote = np.ones(len(f), dtype=bool)
            if depths is not None:
                cx, cy = x0 + disp[owner, 0], y0 + disp[owner, 1]
                if k > 0:
                    z_prev = _sample(depths[k - 1], cx, cy)
                else:  # the scene's own camera depth, only where it is sampled
                    z_prev = transform_points(cam_T_base, flat_points[_flat_index(cx, cy, h, w)])[:, 2]
                z_next = _sample(depths[k], cx + f[:, 0], cy + f[:, 1])
                with np.errstate(invalid="ignore"):
                    # the pixel shows the vertex (nothing in front of it, e.g. the hand) and the
                    # flow lands on a surface at the same depth (not dragged onto the hand/table)
                    vote = ~(z_prev < z0 - cfg.occlusion_margin) & (
                        np.abs(z_next - z_prev) < cfg.occlusion_margin
                    )
            share = np.bincount(owner, weights=vote, minlength=n) / np.maximum(
                np.bincount(owner, minlength=n), 1
            )
            step = np.stack(
                (group_median(f[vote, 0], owner[vote], n), group_median(f[vote, 1], owner[vote], n)), 1
            )
            step[share < cfg.min_visible_share] = 0.0
            disp += np.nan_to_num(step)
        prev = nxt
        times.append((time.perf_counter() - t0) * 1e3)
    pixels: list[np.ndarray] = []
    for i, v in enumerate(verts):
        xs = (v.pixels % w) + int(round(disp[i, 0]))
        ys = (v.pixels // w) + int(round(disp[i, 1]))
        keep = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
        pixels.append((ys[keep] * w + xs[keep]).astype(np.int64))
    centroids = _predicted_centroids(scene, verts, disp, pixels, last_depth, cfg.min_height)
    hists = np.stack([v.hist for v in verts]) if n else np.zeros((0, cfg.hist_hue_bins * cfg.hist_sat_bins))
    return Prediction(scene, keys, disp, pixels, centroids, hists, times)


def _roi(x: np.ndarray, y: np.ndarray, pad: int, scale: float, shape: tuple[int, int]) -> tuple[slice, slice]:
    """Rows/columns of the (scaled) image covering full-resolution points (x, y) plus ``pad``
    pixels on every side, at least 32 scaled pixels across (so the flow pyramid has a base)."""
    h, w = shape
    x0 = max(int(np.floor((x.min() - pad) * scale)), 0)
    x1 = min(int(np.ceil((x.max() + pad) * scale)) + 1, w)
    y0 = max(int(np.floor((y.min() - pad) * scale)), 0)
    y1 = min(int(np.ceil((y.max() + pad) * scale)) + 1, h)
    if x1 - x0 < 32:
        x1 = min(x0 + 32, w)
        x0 = max(x1 - 32, 0)
    if y1 - y0 < 32:
        y1 = min(y0 + 32, h)
        y0 = max(y1 - 32, 0)
    return slice(y0, y1), slice(x0, x1)


def _flat_index(x: np.ndarray, y: np.ndarray, h: int, w: int) -> np.ndarray:
    """Flat indices of the nearest pixels of an (h, w) image at float coordinates (clipped)."""
    return np.clip(np.round(y).astype(np.int64), 0, h - 1) * w + np.clip(
        np.round(x).astype(np.int64), 0, w - 1
    )


def _sample(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Nearest-pixel values of an (H, W) image at float coordinates (clipped to the image)."""
    h, w = img.shape
    return img.reshape(-1)[_flat_index(x, y, h, w)]


def _points_at(
    depth: np.ndarray, K: np.ndarray, base_T_camera: np.ndarray, pixels: list[np.ndarray]
) -> list[np.ndarray]:
    """Per mask of flat ``pixels``, the (M, 3) base-frame points of ``depth`` there: the same
    arithmetic as unprojecting and transforming the whole image, on the masks' pixels only."""
    h, w = depth.shape
    sizes = [len(p) for p in pixels]
    flat = np.concatenate(pixels) if pixels else np.zeros(0, dtype=np.int64)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    u = (flat % w).astype(np.float32)
    v = (flat // w).astype(np.float32)
    z = depth.reshape(-1)[flat].astype(np.float32)
    cam = np.stack(((u - cx) / fx * z, (v - cy) / fy * z, z), axis=-1)
    return np.split(transform_points(base_T_camera, cam), np.cumsum(sizes)[:-1]) if sizes else []


def _predicted_centroids(
    scene: PerceivedScene,
    verts: list[Vertex],
    disp: np.ndarray,
    pixels: list[np.ndarray],
    last_depth: np.ndarray | None,
    min_height: float,
) -> np.ndarray:
    """(N, 3) base-frame centroids at the moved masks (depth re-sampled, else shifted). Only
    re-sampled points above the support plane count: a mask that slid off its object onto the
    table would otherwise predict a centroid on the table."""
    n = len(verts)
    out = np.array([v.centroid for v in verts], dtype=np.float64).reshape(n, 3)
    T = scene.base_T_camera
    cam_T_base = np.linalg.inv(T)
    K = scene.K
    pts_last = None
    if last_depth is not None:
        if last_depth.shape != scene.superpixels.shape:
            raise PerceptionError(f"last depth is {last_depth.shape}, the scene is {scene.superpixels.shape}")
        # base-frame points of the last depth, only at the moved masks' pixels
        pts_last = _points_at(last_depth, K, T, pixels)
    for i in range(n):
        if pts_last is not None and len(pixels[i]):
            p = pts_last[i]
            p = p[np.isfinite(p).all(axis=1)]
            p = p[scene.plane.signed_distance(p) > min_height]
            if len(p) >= 5:
                out[i] = np.median(p, axis=0)
                continue
        if not np.isfinite(out[i]).all():
            continue
        c = cam_T_base[:3, :3] @ out[i] + cam_T_base[:3, 3]
        c[0] += disp[i, 0] * c[2] / K[0, 0]
        c[1] += disp[i, 1] * c[2] / K[1, 1]
        out[i] = T[:3, :3] @ c + T[:3, 3]
    return out
