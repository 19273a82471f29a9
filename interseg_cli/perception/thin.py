"""Thin objects lying on the table, found by colour where depth cannot tell them from the table.

A marker or a lid 1-3 cm tall is within a few noise sigmas of the plane, so the height test
misses part or all of it. On the table region, a robust colour model of the table (mean and
covariance of the table pixels' RGB after trimming the outliers, two passes) scores every
pixel by its Mahalanobis distance; pixels further than ``thin_color_distance`` form blobs
(opened and closed with a 3x3 square at ``thin_scale``); a blob is a thin object when it is
compact (solidity >= ``thin_min_solidity``), at least ``thin_min_width`` wide and at most
``thin_max_length`` long on the table, covers at least ``min_cluster_points`` pixels, is not cut
by the image border and has depth near the plane on ``thin_min_depth_share`` of its pixels (no
depth at all: beyond the sensor, not on the table). Its 3-D points are the feet of its pixels'
rays on the table plane. Candidate pixels with the table's colour (``smear_color_distance``) are
depth smear and fattened silhouettes, not objects (``table_coloured``).
"""

from __future__ import annotations

import cv2
import numpy as np

from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.plane import median as _median
from interseg_cli.perception.table import TableRegion, plane_coords
from interseg_cli.perception.types import Plane


def rays_on_plane(
    u: np.ndarray, v: np.ndarray, K: np.ndarray, base_T_camera: np.ndarray, plane: Plane
) -> np.ndarray:
    """(N, 3) float32 base-frame points where the rays of pixels (u, v) meet the plane (NaN for a
    ray parallel to it or meeting it behind the camera)."""
    T = np.asarray(base_T_camera, dtype=np.float64)
    R, o = T[:3, :3], T[:3, 3]
    n = np.asarray(plane.normal, dtype=np.float64)
    x = ((u - K[0, 2]) / K[0, 0]).astype(np.float32)
    y = ((v - K[1, 2]) / K[1, 1]).astype(np.float32)
    cam = np.stack((x, y, np.ones_like(x)), axis=1)
    d = cam @ R.T.astype(np.float32)  # ray directions in the base frame
    denom = cam @ (R.T @ n).astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.float32(-(o @ n + plane.offset)) / denom
    t[~(t > 0)] = np.nan
    return o.astype(np.float32)[None, :] + t[:, None] * d


def grid_rays_on_plane(
    us: np.ndarray, vs: np.ndarray, K: np.ndarray, base_T_camera: np.ndarray, plane: Plane
) -> np.ndarray:
    """``rays_on_plane`` of the pixel grid (columns ``us`` (W',), rows ``vs`` (H',)), row-major
    (H' x W', 3): a ray's direction is linear in its pixel's x and y, so every term is an outer
    sum of a row and a column."""
    T = np.asarray(base_T_camera, dtype=np.float64)
    R, o = T[:3, :3], T[:3, 3]
    n = np.asarray(plane.normal, dtype=np.float64)
    x = ((us - K[0, 2]) / K[0, 0]).astype(np.float32)[None, :]
    y = ((vs - K[1, 2]) / K[1, 1]).astype(np.float32)[:, None]
    a = (R.T @ n).astype(np.float32)
    denom = x * a[0] + (y * a[1] + a[2])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.float32(-(o @ n + plane.offset)) / denom
    t[~(t > 0)] = np.nan
    Rf, of = R.astype(np.float32), o.astype(np.float32)
    out = np.empty((len(vs), len(us), 3), dtype=np.float32)
    for k in range(3):
        out[..., k] = of[k] + t * (x * Rf[k, 0] + (y * Rf[k, 1] + Rf[k, 2]))
    return out.reshape(-1, 3)


def table_color_model(lab: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Robust (mean (3,), inverse covariance (3, 3)) of (N, 3) RGB table samples: pass 1 keeps
    the 80 % nearest the median, pass 2 those within a chi-square 97.5 % Mahalanobis ball."""
    if len(lab) < 50:
        return None
    x = lab.astype(np.float64)
    med = np.array([_median(x[:, k]) for k in range(3)])
    sq = _minus(x, med) ** 2
    d = sq[:, 0] + sq[:, 1] + sq[:, 2]  # .sum(axis=1), column by column
    cut = int(0.8 * (len(d) - 1))
    core = x[d <= np.partition(d, cut)[cut]]
    for _ in range(2):
        mean = core.mean(axis=0)
        cov = np.cov(core.T) + np.eye(3) * 4.0  # 2 grey levels of spread at least: flat-shaded tables
        inv = np.linalg.inv(cov)
        m2 = _mahalanobis2(_minus(x, mean), inv)
        core = x[m2 < 9.35]
        if len(core) < 20:
            break
    return mean, inv


def _minus(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``x - v`` of (N, 3) ``x`` and a (3,) vector, column by column (a broadcast over the three
    columns is ~5x slower for the same values)."""
    out = np.empty(x.shape, dtype=np.result_type(x, v))
    for k in range(x.shape[1]):
        np.subtract(x[:, k], v[k], out=out[:, k])
    return out


def _mahalanobis2(d: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """(N,) ``((d @ inv) * d).sum(axis=1)`` of (N, 3) ``d``, summed column by column (the same
    additions in the same order; numpy's reduction over a length-3 axis is several times slower)."""
    p = (d @ inv) * d
    return p[:, 0] + p[:, 1] + p[:, 2]


class TableColour:
    """The table's colour model on the image resized by ``thin_scale``: per small pixel its RGB
    colour (``lab``), the full-resolution pixel it samples (``full``), its ray's foot on the plane
    (``foot``), whether that foot is on the table (``on_table``) and its squared Mahalanobis
    distance from the table colour (``m2``; None when the table showed too few pixels)."""

    def __init__(
        self,
        rgb: np.ndarray,
        height: np.ndarray,
        threshold: np.ndarray,
        valid: np.ndarray,
        candidates: np.ndarray,
        plane: Plane,
        table: TableRegion,
        K: np.ndarray,
        base_T_camera: np.ndarray,
        config: PerceptionConfig,
    ) -> None:
        h, w = height.shape
        s = float(config.thin_scale)
        hs, ws = max(1, round(h * s)), max(1, round(w * s))
        self.shape_small = (hs, ws)
        self.shape = (h, w)
        small = cv2.resize(rgb, (ws, hs), interpolation=cv2.INTER_AREA)
        # Mahalanobis distances are affine invariant, so plain RGB serves as well as any linear
        # colour space (and needs no conversion tables, whose first use costs ~100 ms)
        self.lab = small.reshape(-1, 3).astype(np.float32)
        us = (np.arange(ws, dtype=np.float64) + 0.5) * (w / ws) - 0.5  # small pixel centres, full res
        vs = (np.arange(hs, dtype=np.float64) + 0.5) * (h / hs) - 0.5
        iu = np.clip(np.round(us).astype(np.int64), 0, w - 1)
        iv = np.clip(np.round(vs).astype(np.int64), 0, h - 1)
        self.full = (iv[:, None] * w + iu[None, :]).ravel()
        self.foot = grid_rays_on_plane(us, vs, K, base_T_camera, plane)
        self.on_table = table.contains(self.foot)
        with np.errstate(invalid="ignore"):
            flat = valid.ravel()[self.full] & (
                np.abs(height.ravel()[self.full]) <= threshold.ravel()[self.full]
            )
        sample = self.on_table & flat & ~candidates.ravel()[self.full]
        sel = np.flatnonzero(sample)
        model = table_color_model(self.lab[sel[:: max(1, len(sel) // 6000)]])
        self.m2: np.ndarray | None = None
        self.model = model
        if model is not None:
            mean, inv = model
            self.m2 = _mahalanobis2(_minus(self.lab, mean.astype(np.float32)), inv.astype(np.float32))
            self._m2_full = cv2.resize(
                self.m2.reshape(hs, ws), (w, h), interpolation=cv2.INTER_NEAREST
            ).ravel()

    def distance_at(self, pixels: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distance from the table colour of full-resolution flat
        ``pixels`` (their small-image sample; +inf without a model)."""
        if self.m2 is None:
            return np.full(len(pixels), np.inf)
        return self._m2_full[pixels]

    def distance_of(self, colours: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distance from the table colour of (N, 3) RGB ``colours`` (+inf
        without a model)."""
        if self.model is None:
            return np.full(len(colours), np.inf)
        mean, inv = self.model
        return _mahalanobis2(
            _minus(colours.astype(np.float32), mean.astype(np.float32)), inv.astype(np.float32)
        )


def table_coloured(
    colour: TableColour, candidates: np.ndarray, config: PerceptionConfig, rgb: np.ndarray | None = None
) -> np.ndarray:
    """(H, W) bool: candidate pixels whose colour is the table's (squared distance below
    ``smear_color_distance``^2): depth smear and fattened silhouettes over the table.

    Each pixel is scored by its sample in the small image, or with ``rgb`` (the (H, W, 3)
    full-resolution image) by its own colour: for a one-pixel ring along a silhouette, whose
    small-image samples blend the object's colour with the table's."""
    out = np.zeros(candidates.shape, dtype=bool)
    if config.smear_color_distance <= 0 or colour.m2 is None:
        return out
    idx = np.flatnonzero(candidates)
    d2 = colour.distance_at(idx) if rgb is None else colour.distance_of(rgb.reshape(-1, 3)[idx])
    out.ravel()[idx[d2 < config.smear_color_distance**2]] = True
    return out


def thin_objects(
    colour: TableColour,
    height: np.ndarray,
    valid: np.ndarray,
    taken: np.ndarray,
    plane: Plane,
    table: TableRegion,
    K: np.ndarray,
    base_T_camera: np.ndarray,
    config: PerceptionConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Thin-object blobs: (H, W) int32 labels (0..B-1, -1 none) and (H, W, 3) float32 points on
    the plane for their pixels (NaN elsewhere).

    ``taken``: (H, W) bool pixels already in a cluster (they and a band of
    ``thin_exclusion_px`` around them are not searched: object bases, smear and shadows
    border them)."""
    h, w = height.shape
    hs, ws = colour.shape_small
    s = float(config.thin_scale)
    full = colour.full
    foot = colour.foot
    hgt = height.ravel()[full]
    ok_depth = valid.ravel()[full]
    with np.errstate(invalid="ignore"):
        measured = ok_depth & (np.abs(hgt) <= np.float32(config.thin_max_height))
    low = ~ok_depth | measured
    band = int(np.ceil(config.thin_exclusion_px))
    near = cv2.dilate(taken.astype(np.uint8), np.ones((2 * band + 1, 2 * band + 1), np.uint8)) > 0
    free = ~near.ravel()[full]

    def empty() -> tuple[np.ndarray, np.ndarray]:
        return np.full((h, w), -1, dtype=np.int32), np.full((h, w, 3), np.nan, dtype=np.float32)

    if colour.m2 is None:
        return empty()
    off = (colour.m2 > config.thin_color_distance**2) & colour.on_table & low & free
    mask = off.reshape(hs, ws).astype(np.uint8)
    k3 = np.ones((3, 3), np.uint8)
    mask = cv2.morphologyEx(cv2.morphologyEx(mask, cv2.MORPH_OPEN, k3), cv2.MORPH_CLOSE, k3)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    labels_small = np.full(hs * ws, -1, dtype=np.int32)
    comp = comp.ravel()
    min_px = config.min_cluster_points * s * s
    n_out = 0
    foot2 = None
    for k in range(1, n):
        x0, y0, bw, bh, area = stats[k]
        if area < min_px or x0 <= 1 or y0 <= 1 or x0 + bw >= ws - 1 or y0 + bh >= hs - 1:
            continue  # too small, or cut by the image border (its shape is unknown)
        sel = np.flatnonzero(comp == k)
        if np.count_nonzero(measured[sel]) < config.thin_min_depth_share * len(sel):
            continue  # mostly without depth: beyond the sensor's range, not on the table
        ys, xs = sel // ws, sel % ws
        hull = cv2.convexHull(np.stack((xs, ys), axis=1).astype(np.int32))
        solidity = len(sel) / max(cv2.contourArea(hull) + 0.5 * cv2.arcLength(hull, True) + 1.0, 1.0)
        if solidity < config.thin_min_solidity:
            continue
        if foot2 is None:
            foot2 = plane_coords(np.nan_to_num(foot), table.basis)
        (_, _), (a, b), _ = cv2.minAreaRect(foot2[sel].astype(np.float32))
        if min(a, b) < config.thin_min_width or max(a, b) > config.thin_max_length:
            continue
        labels_small[sel] = n_out
        n_out += 1
    if n_out == 0:
        return empty()
    # back to full resolution (nearest), then only pixels not taken and on the table
    labels = cv2.resize(labels_small.reshape(hs, ws), (w, h), interpolation=cv2.INTER_NEAREST)
    labels[taken] = -1
    idx = np.flatnonzero(labels.ravel() >= 0)
    pts = np.full((h * w, 3), np.nan, dtype=np.float32)
    if len(idx):
        p = rays_on_plane(
            (idx % w).astype(np.float64), (idx // w).astype(np.float64), K, base_T_camera, plane
        )
        pts[idx] = p
        bad = idx[~np.isfinite(p[:, 0])]
        labels.ravel()[bad] = -1
    return labels.astype(np.int32), pts.reshape(h, w, 3)
