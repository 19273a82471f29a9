"""Euclidean clusters of the points above the support plane (DBSCAN on a voxel grid).

DBSCAN runs on the occupied voxels of a ``voxel_size`` grid (two voxels are neighbours when
their centres are within ``dbscan_eps``) and every pixel takes its voxel's label: the same
clusters as on the full cloud for eps >> voxel size, at a fraction of the cost (measured in
bench/bench_perception.py). Two implementations of the same DBSCAN: numpy (``voxel_pairs``: one
dense-table lookup per voxel and neighbour offset, then ``dbscan_from_pairs``; the default: no
open3d import, whose start-up alone costs more than a warm frame) and open3d's
``cluster_dbscan`` on the voxel centres (``geometry_backend = "open3d"``; the tests check both
agree). ``dbscan_grid`` is the numpy DBSCAN of arbitrary points (cells of eps, exact distances).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from interseg_cli.perception.config import PerceptionConfig


@lru_cache(maxsize=8)
def _half_offsets(reach: int, cell: float, eps: float) -> np.ndarray:
    """Cell offsets (dx, dy, dz) > (0, 0, 0) lexicographically, |d| <= reach per axis, whose cells
    can hold two points closer than ``eps`` (the gap between the cells is at most eps): with the
    cell itself they visit every unordered pair of cells that can hold a pair once."""
    r = range(-reach, reach + 1)
    out = []
    for d in ((dx, dy, dz) for dx in r for dy in r for dz in r):
        gap = cell * np.sqrt(sum(max(abs(c) - 1, 0) ** 2 for c in d))
        if d > (0, 0, 0) and gap <= eps:
            out.append(d)
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def voxel_grid(pts: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Per point of (N, 3) points the index of its voxel (N,), and the integer grid coordinates of
    every occupied voxel (V, 3); voxels in order of their grid key. The occupied keys come from a
    dense occupancy table when the grid's box is small (the usual case: objects on a table),
    else from a sort."""
    keys = np.floor(pts / voxel).astype(np.int64)
    # per-column min / max: numpy's axis-0 reductions over (N, 3) are ~15x slower
    for k in range(3):  # column by column: a broadcast over the 3 columns is several times slower
        keys[:, k] -= keys[:, k].min()
    dims = np.array([keys[:, k].max() for k in range(3)]) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    n_cells = int(dims.prod())
    if n_cells <= 64 * len(flat) + (1 << 22):  # sorted occupied keys without sorting the points
        occ = np.zeros(n_cells, dtype=bool)
        occ[flat] = True
        occupied = np.flatnonzero(occ)
        rank = np.empty(n_cells, dtype=np.int32 if len(occupied) < 2**31 else np.int64)
        rank[occupied] = np.arange(len(occupied), dtype=rank.dtype)
        inverse = rank[flat].astype(np.int64)
    else:
        if n_cells < 2**31:  # int32 keys sort twice as fast
            flat = flat.astype(np.int32)
        occupied, inverse = np.unique(flat, return_inverse=True)
        inverse = inverse.ravel()
    d12 = int(dims[1] * dims[2])
    o = occupied.astype(np.int64)
    coords = np.stack((o // d12, (o // int(dims[2])) % int(dims[1]), o % int(dims[2])), axis=1)
    return inverse, coords


def voxelize(pts: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Voxel centroids (V, 3) of (N, 3) points, per point the index of its voxel (N,), and the
    integer grid coordinates of every voxel (V, 3); voxels in order of their grid key."""
    inverse, coords = voxel_grid(pts, voxel)
    n_vox = len(coords)
    counts = np.bincount(inverse, minlength=n_vox).astype(np.float64)
    cent = np.stack([np.bincount(inverse, weights=pts[:, k], minlength=n_vox) for k in range(3)], 1)
    return cent / counts[:, None], inverse, coords


def _expand_pairs(
    first: np.ndarray, n_first: np.ndarray, second: np.ndarray, n_second: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every (i, j) with i in [first[k], first[k] + n_first[k]) and j in [second[k], ... + n_second[k])
    for each cell pair k, as two flat index arrays."""
    reps = n_first * n_second
    total = int(reps.sum())
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pair = np.repeat(np.arange(len(reps)), reps)
    within = np.arange(total) - np.repeat(np.cumsum(reps) - reps, reps)
    return first[pair] + within // n_second[pair], second[pair] + within % n_second[pair]


def neighbour_pairs(
    points: np.ndarray, eps: float, cell: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """All unordered pairs (i, j), i != j, of (N, 3) points at most ``eps`` apart (two index arrays).

    Points are bucketed into cubic cells of side ``cell`` (default ``eps``); a pair can only join a
    cell to itself or to a cell within ``ceil(eps / cell)`` cells, so only those offsets are
    visited. With voxel centroids and ``cell`` = the voxel size every cell holds one point and the
    cell lookups are the pairs. Cells are found in a dense table when the grid is small, else by
    binary search of the sorted cell keys."""
    n = len(points)
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    cell = float(eps if cell is None else cell)
    reach = int(np.ceil(eps / cell - 1e-9))
    cidx = np.floor(points / cell).astype(np.int64)
    cidx -= np.array([cidx[:, k].min() for k in range(3)]) - reach  # margin: offsets stay inside
    dims = np.array([cidx[:, k].max() for k in range(3)]) + reach + 1
    key = (cidx[:, 0] * dims[1] + cidx[:, 1]) * dims[2] + cidx[:, 2]
    order = np.argsort(key, kind="stable")
    skey = key[order]
    ukeys, starts, counts = np.unique(skey, return_index=True, return_counts=True)
    spts = points[order]
    n_cells = int(dims.prod())
    lut = None
    if n_cells <= 32 * n + (1 << 22):  # dense cell -> position table: one gather per offset
        lut = np.full(n_cells, -1, dtype=np.int32 if n_cells < 2**31 else np.int64)
        lut[ukeys] = np.arange(len(ukeys))
    I, J = [], []
    if counts.max() > 1:  # pairs inside one cell (i < j)
        a, b = _expand_pairs(starts, counts, starts, counts)
        keep = a < b
        I.append(a[keep])
        J.append(b[keep])
    offsets = _half_offsets(reach, cell, eps)
    off_keys = (offsets[:, 0] * dims[1] + offsets[:, 1]) * dims[2] + offsets[:, 2]
    single = counts.max() == 1
    if single and lut is not None:  # every offset at once: one (cells, offsets) gather
        pos = lut[ukeys[:, None] + off_keys[None, :]]
        rows, cols = np.nonzero(pos >= 0)
        I.append(starts[rows])
        J.append(starts[pos[rows, cols]])
        offsets = offsets[:0]
    for dx, dy, dz in offsets:
        nk = ukeys + (dx * dims[1] + dy) * dims[2] + dz
        if lut is not None:
            pos = lut[nk]
            hit = np.flatnonzero(pos >= 0)
        else:
            pos = np.minimum(np.searchsorted(ukeys, nk), len(ukeys) - 1)
            hit = np.flatnonzero(ukeys[pos] == nk)
        if len(hit) == 0:
            continue
        if single:
            I.append(starts[hit])
            J.append(starts[pos[hit]])
        else:
            a, b = _expand_pairs(starts[hit], counts[hit], starts[pos[hit]], counts[pos[hit]])
            I.append(a)
            J.append(b)
    if not I:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    i, j = np.concatenate(I), np.concatenate(J)
    d = spts[i] - spts[j]
    close = (d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2) <= eps * eps
    return order[i[close]], order[j[close]]


def connected_labels(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) component id (the smallest member index) of each node of the graph with edges (a, b):
    hooking of roots onto the smaller root, then pointer jumping, until no edge joins two roots."""
    parent = np.arange(n, dtype=np.int64)
    if len(a) == 0:
        return parent
    while True:
        ra, rb = parent[a], parent[b]
        diff = ra != rb
        if not diff.any():
            return parent
        # an edge inside one tree stays inside it (trees only merge): not looked at again
        a, b, ra, rb = a[diff], b[diff], ra[diff], rb[diff]
        lo, hi = np.minimum(ra, rb), np.maximum(ra, rb)
        np.minimum.at(parent, hi, lo)
        while True:  # pointer jumping: every node points at its root
            nxt = parent[parent]
            if np.array_equal(nxt, parent):
                break
            parent = nxt


def dbscan_grid(points: np.ndarray, eps: float, min_points: int, cell: float | None = None) -> np.ndarray:
    """(N,) int labels of DBSCAN over (N, 3) points, -1 = noise (numpy).

    A point is a core point when at least ``min_points`` points (itself included) lie within
    ``eps``; clusters are the connected components of core points linked within ``eps``; a
    non-core point within ``eps`` of a core point joins that core point's cluster (the one with
    the smallest label when several reach it). Labels are 0..K-1 in order of each cluster's
    first point. ``cell``: bucket size of the neighbour search (``neighbour_pairs``)."""
    n = len(points)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    i, j = neighbour_pairs(np.asarray(points, dtype=np.float64), eps, cell)
    return dbscan_from_pairs(n, i, j, min_points)


@lru_cache(maxsize=8)
def _ball_offsets(reach: float) -> np.ndarray:
    """Voxel offsets (dx, dy, dz) > (0, 0, 0) lexicographically within ``reach`` voxel sizes."""
    r = int(np.floor(reach + 1e-9))
    return np.array(
        [
            (dx, dy, dz)
            for dx in range(-r, r + 1)
            for dy in range(-r, r + 1)
            for dz in range(-r, r + 1)
            if (dx, dy, dz) > (0, 0, 0) and dx * dx + dy * dy + dz * dz <= reach * reach + 1e-9
        ],
        dtype=np.int64,
    ).reshape(-1, 3)


def voxel_grid_pairs(
    pts: np.ndarray, voxel: float, reach: float
) -> tuple[np.ndarray, int, np.ndarray, np.ndarray] | None:
    """``voxel_grid`` and ``voxel_pairs`` of (N, 3) points in one dense occupancy table: per point
    its voxel (N,), the number of voxels, and the voxel pairs (the same, in the same order).
    The table is padded by the reach, so neighbour keys never wrap, and is looked up where it
    is occupied (no table of -1 to fill). None when the grid's box is too large for a table."""
    r = int(np.floor(reach + 1e-9))
    keys = np.floor(pts / voxel).astype(np.int64)
    for k in range(3):  # column by column: a broadcast over the 3 columns is several times slower
        keys[:, k] -= keys[:, k].min() - r
    dims = np.array([keys[:, k].max() for k in range(3)]) + r + 1
    n_cells = int(dims.prod())
    if n_cells > 64 * len(keys) + (1 << 22) or n_cells >= 2**31:
        return None
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    occ = np.zeros(n_cells, dtype=bool)
    occ[flat] = True
    occupied = np.flatnonzero(occ)  # in key order: the voxels' order in voxel_grid
    rank = np.empty(n_cells, dtype=np.int32)
    rank[occupied] = np.arange(len(occupied), dtype=np.int32)
    inverse = rank[flat].astype(np.int64)
    if len(occupied) < 2:
        return inverse, len(occupied), np.zeros(0, np.int64), np.zeros(0, np.int64)
    offsets = _ball_offsets(reach)
    off = (offsets[:, 0] * dims[1] + offsets[:, 1]) * dims[2] + offsets[:, 2]
    nb = (occupied[:, None] + off[None, :]).ravel()
    hit = np.flatnonzero(occ[nb])  # row-major: voxel by voxel, offset by offset
    return inverse, len(occupied), hit // len(off), rank[nb[hit]].astype(np.int64)


def voxel_pairs(coords: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """All unordered pairs of occupied voxels (integer grid coordinates (V, 3)) whose centres are
    at most ``reach`` voxel sizes apart: one dense-table gather per voxel and offset."""
    n = len(coords)
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    r = int(np.floor(reach + 1e-9))
    offsets = _ball_offsets(reach)
    c = coords - np.array([coords[:, k].min() for k in range(3)]) + r
    dims = np.array([c[:, k].max() for k in range(3)]) + r + 1
    key = (c[:, 0] * dims[1] + c[:, 1]) * dims[2] + c[:, 2]
    n_cells = int(dims.prod())
    if n_cells > 64 * n + (1 << 24):  # sparse huge grid: the general search
        return neighbour_pairs(coords.astype(np.float64), float(reach) + 1e-6, 1.0)
    kt = np.int32 if n_cells < 2**31 else np.int64
    lut = np.full(n_cells, -1, dtype=kt)
    lut[key] = np.arange(n, dtype=kt)
    off = ((offsets[:, 0] * dims[1] + offsets[:, 1]) * dims[2] + offsets[:, 2]).astype(kt)
    pos = lut[key.astype(kt)[:, None] + off[None, :]].ravel()
    hit = np.flatnonzero(pos >= 0)  # row-major, like np.nonzero of the (V, offsets) table
    return hit // len(off), pos[hit].astype(np.int64)


def dbscan_from_pairs(n: int, i: np.ndarray, j: np.ndarray, min_points: int) -> np.ndarray:
    """DBSCAN labels of n points from their neighbour pairs (i, j) (see ``dbscan_grid``)."""
    count = 1 + np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    core = count >= min_points
    both = core[i] & core[j]
    root = connected_labels(n, i[both], j[both])
    labels = np.where(core, root, -1)
    # border points: the smallest root among their core neighbours
    big = np.iinfo(np.int64).max
    border = np.full(n, big, dtype=np.int64)
    for x, y in ((i, j), (j, i)):
        sel = core[y] & ~core[x]
        np.minimum.at(border, x[sel], root[y[sel]])
    reach = (~core) & (border < big)
    labels[reach] = border[reach]
    # renumber 0..K-1 by first appearance
    ok = labels >= 0
    uniq, first = np.unique(labels[ok], return_index=True)
    rank = np.empty(len(uniq), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(uniq))
    out = np.full(n, -1, dtype=np.int64)
    out[ok] = rank[np.searchsorted(uniq, labels[ok])]
    return out


def dbscan_open3d(points: np.ndarray, eps: float, min_points: int) -> np.ndarray:
    """(N,) int labels of open3d DBSCAN over (N, 3) points, -1 = noise."""
    import open3d as o3d

    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    return np.asarray(pc.cluster_dbscan(eps, min_points, print_progress=False), dtype=np.int64)


def dbscan(
    points: np.ndarray, eps: float, min_points: int, backend: str = "numpy", cell: float | None = None
) -> np.ndarray:
    """(N,) DBSCAN labels (-1 = noise) from the chosen implementation ("numpy" or "open3d")."""
    if backend == "open3d":
        return dbscan_open3d(points, eps, min_points)
    return dbscan_grid(points, eps, min_points, cell)


def relabel_by_size(labels: np.ndarray, min_size: int) -> np.ndarray:
    """Drop labels with fewer than ``min_size`` members (-> -1) and renumber the rest 0..K-1 by
    decreasing size, so cluster ids are deterministic."""
    out = np.full(labels.shape, -1, dtype=np.int32)
    ok = labels >= 0
    if not ok.any():
        return out
    lab = labels[ok]
    counts = np.bincount(lab)
    keep = np.flatnonzero(counts >= min_size)
    keep = keep[np.argsort(-counts[keep], kind="stable")]
    lut = np.full(len(counts), -1, dtype=np.int32)
    lut[keep] = np.arange(len(keep), dtype=np.int32)
    out[ok] = np.take(lut, lab)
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
    reach = config.dbscan_eps / config.voxel_size
    table = (
        voxel_grid_pairs(p, config.voxel_size, reach)
        if voxelized and config.geometry_backend != "open3d"
        else None
    )
    if table is not None:  # the numpy DBSCAN on a dense voxel table (the usual case)
        inverse, n_vox, i, j = table
        labels = dbscan_from_pairs(n_vox, i, j, config.dbscan_min_points)[inverse]
    elif voxelized:
        inverse, coords = voxel_grid(p, config.voxel_size)
        if config.geometry_backend == "open3d":  # open3d on the voxel centres: the same neighbourhoods
            centres = (coords.astype(np.float64) + 0.5) * config.voxel_size
            vox = dbscan_open3d(centres, config.dbscan_eps, config.dbscan_min_points)
        else:
            i, j = voxel_pairs(coords, reach)
            vox = dbscan_from_pairs(len(coords), i, j, config.dbscan_min_points)
        labels = vox[inverse]
    else:
        labels = dbscan(p, config.dbscan_eps, config.dbscan_min_points, "open3d")
    # sizes and ids from the candidate pixels only (the others are -1 anyway)
    out[idx] = relabel_by_size(labels, config.min_cluster_points)
    return out.reshape(candidates.shape)
