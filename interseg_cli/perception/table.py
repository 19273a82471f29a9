"""The table's extent on its plane: which points stand on the table, which lie beyond it.

The support plane is infinite; the table is not. Plane inliers are rasterised on a grid of the
plane (``table_cell`` metres), closed morphologically (gaps of wood seams, noise), split into
8-connected regions; regions with at least ``table_min_share`` of the largest one's area are
candidates, and the table is the one nearest the robot (the base origin, i.e. the camera when
there is no TF). Its extent is that region's convex hull (objects hide the table behind them, so
the hull, not the visible inliers, bounds their footprints) grown by ``table_margin``: a point
whose foot lies outside it is not an object. A cluster stands on the table when at least half
of its feet lie inside the hull shrunk by ``table_inset`` (things behind the far edge, like a
chair back or a trolley rising above the table's height, reach only the edge band).

Clusters stacked on each other (a bowl's rim and its foot ring, split by the occlusion between
them; the floor inside a bowl) share their footprint on the table: ``merge_stacked`` joins two
clusters when ``stack_overlap`` of the smaller one's footprint lies inside the larger one's
footprint hull.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.types import Plane


def plane_basis(plane: Plane) -> np.ndarray:
    """(3, 2) orthonormal in-plane axes, for 2-D coordinates of points on the plane."""
    n = plane.normal
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return np.stack((u, v), axis=1)


def plane_coords(points: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """(N, 2) float32 in-plane coordinates of (N, 3) points (their feet on the plane)."""
    return points.astype(np.float32, copy=False) @ basis.astype(np.float32)


def grid_cells(q: np.ndarray, origin: np.ndarray, cell: float) -> np.ndarray:
    """(N, 2) float32 ``floor((q - origin) / cell)`` of (N, 2) float32 in-plane coordinates ``q``
    (in place: ``q`` is overwritten), column by column: a broadcast over the two columns costs
    ~15x more for the same values."""
    o = origin.astype(np.float32)
    c = np.float32(cell)
    for k in range(2):
        col = q[:, k]
        np.subtract(col, o[k], out=col)
        np.divide(col, c, out=col)
        np.floor(col, out=col)
    return q


@dataclass(frozen=True)
class TableRegion:
    """The table's extent: ``mask`` (rows, cols) uint8 on a grid of the plane with cell ``cell``
    metres whose cell (0, 0) starts at in-plane coordinates ``origin``; ``basis`` (3, 2) in-plane
    axes. ``hull`` (K, 2) in-plane vertices of the table region's convex hull (before the margin)."""

    basis: np.ndarray
    origin: np.ndarray
    cell: float
    mask: np.ndarray
    hull: np.ndarray
    inner: np.ndarray  # the hull shrunk by ``table_inset``: where an object's footprint must be

    def grid_coords(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) float32 grid coordinates (column, row; floored, NaN for NaN points) of the feet
        of (N, 3) points."""
        return grid_cells(plane_coords(points, self.basis), self.origin, self.cell)

    def flat_cells(self, points: np.ndarray) -> np.ndarray:
        """(N,) int32 flat grid cell (row * cols + col) of the foot of each (N, 3) point, -1 when it
        lies off the grid (or the point is NaN)."""
        q = self.grid_coords(points)
        rows, cols = self.mask.shape
        with np.errstate(invalid="ignore"):
            ok = (q[:, 0] >= 0) & (q[:, 0] < cols) & (q[:, 1] >= 0) & (q[:, 1] < rows)
        out = np.full(len(points), -1, dtype=np.int32)
        i = np.flatnonzero(ok)
        out[i] = q[i, 1].astype(np.int32) * np.int32(cols) + q[i, 0].astype(np.int32)
        return out

    def contains(self, points: np.ndarray, *, inner: bool = False) -> np.ndarray:
        """(N,) bool: the foot of each (N, 3) point lies on the table (grown by the margin; or
        ``inner``: inside the hull shrunk by the inset). NaN points: False."""
        return self.contains_cells(self.flat_cells(points), inner=inner)

    def contains_cells(self, cells: np.ndarray, *, inner: bool = False) -> np.ndarray:
        """``contains`` of feet given by their ``flat_cells``."""
        grid = np.append((self.inner if inner else self.mask).ravel(), 0)  # cell -1: off the grid
        return np.take(grid, cells) > 0

    def cells_of(self, points: np.ndarray) -> np.ndarray:
        """(N,) flat grid cell of the foot of each (N, 3) finite point, clipped to the grid."""
        q = self.grid_coords(points)
        rows, cols = self.mask.shape
        c = np.clip(q[:, 0], 0, cols - 1).astype(np.int64)
        r = np.clip(q[:, 1], 0, rows - 1).astype(np.int64)
        return r * cols + c


class TableCells:
    """The grid cell of the foot of each pixel's point of one (H, W, 3) cloud (``flat_cells``),
    computed on first use and kept: the rules of one frame that ask about the same points (object
    candidates, clusters on the table, stacked footprints) share one projection. ``forget`` the
    pixels whose points change."""

    def __init__(self, table: TableRegion, points: np.ndarray) -> None:
        self.table = table
        self.points = points.reshape(-1, 3)  # a view: later edits of the cloud are seen
        self.cell = np.full(len(self.points), -2, dtype=np.int32)  # -2 = not computed yet
        self._empty = True  # nothing computed yet: no lookup needed

    def of(self, pixels: np.ndarray) -> np.ndarray:
        """(N,) int32 ``flat_cells`` of the flat ``pixels``."""
        if self._empty:
            c = self.table.flat_cells(np.take(self.points, pixels, axis=0))
            self.cell[pixels] = c
            self._empty = False
            return c
        c = self.cell[pixels]
        miss = np.flatnonzero(c == -2)
        if len(miss):
            idx = pixels[miss]
            c[miss] = self.table.flat_cells(np.take(self.points, idx, axis=0))
            self.cell[idx] = c[miss]
        return c

    def forget(self, pixels: np.ndarray) -> None:
        """The points of the flat ``pixels`` changed: their cells are computed again when asked."""
        self.cell[pixels] = -2

    def cells_of(self, pixels: np.ndarray) -> np.ndarray:
        """``TableRegion.cells_of`` (clipped to the grid) of the points of the flat ``pixels``."""
        c = self.of(pixels).astype(np.int64)
        off = np.flatnonzero(c < 0)
        if len(off):
            c[off] = self.table.cells_of(np.take(self.points, pixels[off], axis=0))
        return c


def table_region(
    points: np.ndarray, on_plane: np.ndarray, plane: Plane, robot: np.ndarray, config: PerceptionConfig
) -> TableRegion | None:
    """The table region of a (H, W, 3) base-frame cloud given its (H, W) plane-inlier mask, or
    None when the plane has too few inliers to say (then nothing is cropped).

    ``robot``: (3,) base-frame point the table must be nearest to (the base origin)."""
    idx = np.flatnonzero(on_plane)
    if len(idx) < 50:
        return None
    step = max(1, len(idx) // 60000)  # ~60k inliers are plenty for a 1 cm grid
    basis = plane_basis(plane)
    q = plane_coords(np.take(points.reshape(-1, 3), idx[::step], axis=0), basis)
    cell = float(config.table_cell)
    margin = int(np.ceil(config.table_margin / cell))
    close = max(1, round(config.table_close / cell))
    pad = margin + close + 1
    lo = np.array([q[:, 0].min(), q[:, 1].min()], dtype=np.float64) - pad * cell
    hi = np.array([q[:, 0].max(), q[:, 1].max()], dtype=np.float64) + pad * cell
    size = np.ceil((hi - lo) / cell).astype(np.int64) + 1
    if size.prod() > 2e7:  # absurdly large plane (outliers): no crop
        return None
    cells = grid_cells(q, lo, cell).astype(np.int64)
    flat = np.zeros(int(size[1] * size[0]), dtype=np.uint8)
    flat[cells[:, 1] * size[0] + cells[:, 0]] = 1
    occ: np.ndarray = flat.reshape(int(size[1]), int(size[0]))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * close + 1, 2 * close + 1))
    occ = cv2.morphologyEx(occ, cv2.MORPH_CLOSE, kernel)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(occ, connectivity=8)
    if n < 2:
        return None
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.flatnonzero(areas >= config.table_min_share * areas.max()) + 1
    r2 = (np.asarray(robot, dtype=np.float64) @ basis - lo) / cell  # robot foot, grid units
    best, best_d = int(keep[0]), np.inf
    for k in keep:  # the candidate nearest the robot
        ys, xs = np.nonzero(comp == k)
        d = float(np.min((xs - r2[0]) ** 2 + (ys - r2[1]) ** 2))
        if d < best_d:
            best, best_d = int(k), d
    ys, xs = np.nonzero(comp == best)
    hull = cv2.convexHull(np.stack((xs, ys), axis=1).astype(np.int32))
    mask: np.ndarray = np.zeros_like(occ)
    cv2.fillConvexPoly(mask, hull, 1)
    inset = round(config.table_inset / cell)
    inner = (
        cv2.erode(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * inset + 1, 2 * inset + 1)))
        if inset > 0
        else mask.copy()
    )
    if margin > 0:
        mask = cv2.dilate(
            mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin + 1, 2 * margin + 1))
        )
    hull_xy = (hull.reshape(-1, 2).astype(np.float64) + 0.5) * cell + lo
    return TableRegion(basis=basis, origin=lo, cell=cell, mask=mask, hull=hull_xy, inner=inner)


def on_table_clusters(
    labels: np.ndarray, points: np.ndarray, table: TableRegion, cells: TableCells | None = None
) -> np.ndarray:
    """(K,) bool per cluster 0..K-1 of ``labels``: at least half of its finite points' feet lie
    inside the table's inner region. ``cells``: the frame's shared cells of ``points``."""
    n = int(labels.max()) + 1 if (labels >= 0).any() else 0
    idx = np.flatnonzero(labels.ravel() >= 0)
    fin = np.isfinite(points.reshape(-1, 3)[idx, 0])
    lab = labels.ravel()[idx][fin]
    if cells is None:
        inside = table.contains(np.take(points.reshape(-1, 3), idx[fin], axis=0), inner=True)
    else:
        inside = table.contains_cells(cells.of(idx[fin]), inner=True)
    total = np.bincount(lab, minlength=n)
    good = np.bincount(lab[inside], minlength=n)
    return good * 2 >= np.maximum(total, 1)


def merge_stacked(
    labels: np.ndarray,
    points: np.ndarray,
    table: TableRegion,
    overlap: float,
    cells: TableCells | None = None,
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Cluster labels with stacked clusters joined (labels of the merged clusters: the smaller
    id), and the joined pairs (a, b) of input labels. A footprint is the set of grid cells under
    a cluster's points; two clusters are joined when at least ``overlap`` of the smaller one's
    footprint lies inside the convex hull (grown one cell) of the larger one's: a bowl's floor
    inside its rim, its foot under it. ``cells``: the frame's shared cells of ``points``."""
    n = int(labels.max()) + 1 if (labels >= 0).any() else 0
    if n < 2 or overlap <= 0:
        return labels, []
    idx = np.flatnonzero(labels.ravel() >= 0)
    fin = np.isfinite(points.reshape(-1, 3)[idx, 0])
    lab = labels.ravel()[idx][fin].astype(np.int64)
    if cells is None:
        cell = table.cells_of(np.take(points.reshape(-1, 3), idx[fin], axis=0))
    else:
        cell = cells.cells_of(idx[fin])
    rows, cols = table.mask.shape
    # each cluster's cells (labels as int16 when they fit: numpy sorts those by radix)
    key = lab.astype(np.int16) if n < 2**15 else lab
    order = np.argsort(key, kind="stable")
    bounds = np.searchsorted(key[order], np.arange(n + 1))
    k3 = np.ones((3, 3), np.uint8)
    # footprint and hull (grown one cell) of each cluster on its box and one cell around it:
    # (row, column of the box's corner, footprint, hull)
    parts: list[tuple[int, int, np.ndarray, np.ndarray] | None] = []
    area = np.zeros(n, dtype=np.int64)
    for c in range(n):
        cc = cell[order[bounds[c] : bounds[c + 1]]]
        if len(cc) == 0:
            parts.append(None)
            continue
        ys, xs = cc // cols, cc % cols
        r0, c0 = max(int(ys.min()) - 1, 0), max(int(xs.min()) - 1, 0)
        r1, c1 = min(int(ys.max()) + 2, rows), min(int(xs.max()) + 2, cols)
        g = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
        g[ys - r0, xs - c0] = 1
        area[c] = int(np.count_nonzero(g))
        hull = np.zeros_like(g)
        gy, gx = np.nonzero(g)
        cv2.fillConvexPoly(hull, cv2.convexHull(np.stack((gx, gy), axis=1).astype(np.int32)), 1)
        parts.append((r0, c0, g, cv2.dilate(hull, k3)))
    from interseg_cli.perception.clusters import connected_labels

    a, b = [], []
    for i in range(n):
        for j in range(i + 1, n):
            if min(area[i], area[j]) == 0:
                continue
            big, small = (i, j) if area[i] >= area[j] else (j, i)
            r0, c0, _, hull = parts[big]  # type: ignore[misc]
            s0, t0, g, _ = parts[small]  # type: ignore[misc]
            # where the two boxes overlap (elsewhere the big hull is empty)
            ya, yb = max(s0, r0), min(s0 + g.shape[0], r0 + hull.shape[0])
            xa, xb = max(t0, c0), min(t0 + g.shape[1], c0 + hull.shape[1])
            if ya >= yb or xa >= xb:
                continue  # no shared cell (0 < overlap x area)
            win = hull[ya - r0 : yb - r0, xa - c0 : xb - c0] & g[ya - s0 : yb - s0, xa - t0 : xb - t0]
            shared = int(np.count_nonzero(win))
            if shared >= overlap * area[small]:
                a.append(i)
                b.append(j)
    if not a:
        return labels, []
    root = connected_labels(n, np.array(a), np.array(b))
    out = labels.copy()
    on = out >= 0
    out[on] = root[out[on]]
    return out, list(zip(a, b))
