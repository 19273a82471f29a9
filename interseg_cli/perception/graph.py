"""Scene graphs: a vertex per superpixel, an edge between superpixels touching in the image and
close in 3-D (paper Section V-A, Fig. 2); object hypotheses are the graphs' connected components.
"""

from __future__ import annotations

import cv2
import numpy as np

from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.types import PerceivedScene, SceneGraph, Vertex


def hue_sat_bins(rgb: np.ndarray, pixels: np.ndarray, config: PerceptionConfig) -> np.ndarray:
    """(M,) int32 joint hue x saturation bin of the flat ``pixels`` of an (H, W, 3) uint8 RGB image
    (converted to HSV on the rows the pixels span only: the conversion is per pixel)."""
    if len(pixels) == 0:
        return np.zeros(0, dtype=np.int32)
    w = rgb.shape[1]
    r0, r1 = int(pixels.min()) // w, int(pixels.max()) // w + 1
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb[r0:r1]), cv2.COLOR_RGB2HSV)
    idx = pixels - r0 * w
    # hue and saturation gathered one plane at a time (value is not used)
    hue = hsv[..., 0].ravel()[idx].astype(np.int32)  # H < 180
    sat = hsv[..., 1].ravel()[idx].astype(np.int32)
    hb = (hue * config.hist_hue_bins) // 180
    sb = (sat * config.hist_sat_bins) // 256
    return hb * config.hist_sat_bins + sb


def appearance_histograms(bins: np.ndarray, ids: np.ndarray, n: int, n_bins: int) -> np.ndarray:
    """(n, n_bins) normalised hue-sat histograms of superpixels 0..n-1 (rows sum to 1) from the
    bins and superpixel ids of their pixels."""
    code = ids.astype(np.int64) * n_bins + bins
    hist = np.bincount(code, minlength=n * n_bins).reshape(n, n_bins).astype(np.float64)
    hist /= np.maximum(hist.sum(axis=1, keepdims=True), 1.0)
    return hist


def _padded(a: np.ndarray, d: int, fill: float) -> np.ndarray:
    """``a`` (H, W, ...) inside a border of ``d`` pixels of ``fill`` (``np.pad`` with a constant,
    writing each value once)."""
    out = np.empty((a.shape[0] + 2 * d, a.shape[1] + 2 * d, *a.shape[2:]), dtype=a.dtype)
    if d > 0:
        out[:d] = fill
        out[-d:] = fill
        out[d:-d, :d] = fill
        out[d:-d, -d:] = fill
    out[d : d + a.shape[0], d : d + a.shape[1]] = a
    return out


def touching_pairs(
    superpixels: np.ndarray, points: np.ndarray, config: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Superpixel pairs (P, 2), a < b, touching within ``touch_pixels`` in the image, with the
    number of their touching pixel pairs that are within ``adjacency_distance`` in 3-D (P,)."""
    d = config.touch_pixels
    rows = np.flatnonzero((superpixels >= 0).any(axis=1))
    cols = np.flatnonzero((superpixels >= 0).any(axis=0))
    if len(rows) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    # the bounding box of the superpixels, padded with d pixels of -1 / NaN so that shifted
    # flat indices never wrap around a row (only the padding is filled: the box is copied in)
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    sp = _padded(superpixels[r0:r1, c0:c1], d, -1)
    pts = _padded(points[r0:r1, c0:c1], d, np.nan)
    w = sp.shape[1]
    shifts = [(0, s) for s in range(1, d + 1)] + [(s, 0) for s in range(1, d + 1)]
    shifts += [(s, s) for s in range(1, d)] + [(s, -s) for s in range(1, d)]
    # only pixels whose shifted partners do not all carry their own label can start a pair:
    # min != max over the window of the pixel and its partners (anchor: the pixel, column d)
    f = sp.astype(np.float32)
    kernel = np.zeros((d + 1, 2 * d + 1), np.uint8)
    kernel[0, d] = 1
    for dy, dx in shifts:
        kernel[dy, d + dx] = 1
    edge = (cv2.dilate(f, kernel, anchor=(d, 0)) != cv2.erode(f, kernel, anchor=(d, 0))) & (sp >= 0)
    start = np.flatnonzero(edge)
    sp_flat, pts_flat = sp.ravel(), pts.reshape(-1, 3)
    a_all = sp_flat[start]
    los, his, close = [], [], []
    for dy, dx in shifts:
        b_all = sp_flat[start + (dy * w + dx)]
        sel = (a_all != b_all) & (b_all >= 0)
        if not sel.any():
            continue
        ia = start[sel]
        pa, pb = np.take(pts_flat, ia, axis=0), np.take(pts_flat, ia + (dy * w + dx), axis=0)
        dp = pa - pb
        # the norm's squares summed column by column: numpy's norm over axis 1, in the same order
        sq = dp * dp
        with np.errstate(invalid="ignore"):
            near = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2]) < config.adjacency_distance
        la, lb = a_all[sel].astype(np.int64), b_all[sel].astype(np.int64)
        los.append(np.minimum(la, lb))
        his.append(np.maximum(la, lb))
        close.append(near)
    if not los:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    lo, hi, near = np.concatenate(los), np.concatenate(his), np.concatenate(close)
    n = int(sp.max()) + 1
    code = lo * n + hi
    if n * n <= 16 * len(code) + (1 << 16):  # a dense pair table: cheaper than sorting codes
        seen = np.bincount(code, minlength=n * n)
        codes = np.flatnonzero(seen)
        counts = np.bincount(code, weights=near.astype(np.float64), minlength=n * n)[codes]
    else:
        codes, inv = np.unique(code, return_inverse=True)
        counts = np.bincount(inv.ravel(), weights=near.astype(np.float64), minlength=len(codes))
    return np.stack((codes // n, codes % n), axis=1), counts.astype(np.int64)


def _row_quantiles(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, 5th and 95th percentile over axis 1 of (S, N, 3) samples ignoring NaN (NaN rows
    give a NaN median and zero spread): one sort instead of per-row nan-aware calls."""
    S = np.sort(P, axis=1)  # NaN sorts last
    n = np.isfinite(S).sum(axis=1)  # (S, 3)
    last = np.maximum(n - 1, 0)

    def at(q: float) -> np.ndarray:
        pos = q * last
        i0 = np.floor(pos).astype(np.int64)
        i1 = np.minimum(i0 + 1, last)
        f = pos - i0
        v0 = np.take_along_axis(S, i0[:, None, :], axis=1)[:, 0]
        v1 = np.take_along_axis(S, i1[:, None, :], axis=1)[:, 0]
        return v0 * (1 - f) + v1 * f

    med, lo, hi = at(0.5), at(0.05), at(0.95)
    empty = n == 0
    med[empty] = np.nan
    lo[empty] = 0.0
    hi[empty] = 0.0
    return med, lo, hi


def build_graphs(
    rgb: np.ndarray,
    points: np.ndarray,
    cluster_labels: np.ndarray,
    superpixels: np.ndarray,
    config: PerceptionConfig,
) -> list[SceneGraph]:
    """One SceneGraph per cluster with superpixels (in cluster id order; ``graph.cluster`` is the
    cluster id) from the superpixel image.

    Vertices carry flat pixel indices, bbox, robust 3-D centroid (median) and extent (5-95th
    percentile range), and the hue-sat histogram used for matching.
    """
    n_clusters = int(cluster_labels.max()) + 1 if (cluster_labels >= 0).any() else 0
    graphs = [SceneGraph(cluster=c, vertices=[]) for c in range(n_clusters)]
    valid = superpixels >= 0
    if not valid.any():
        return graphs
    h, w = superpixels.shape
    flat = superpixels.ravel()
    # pixels of every superpixel, grouped by id (stable: row-major within a superpixel)
    pix_valid = np.flatnonzero(valid)
    key = flat[pix_valid]
    if int(key.max()) < 2**15:  # numpy sorts 16-bit keys by radix: same stable order, faster
        key = key.astype(np.int16)
    order = pix_valid[np.argsort(key, kind="stable")]
    sp_sorted = flat[order]
    n_sp = int(sp_sorted[-1]) + 1
    bounds = np.searchsorted(sp_sorted, np.arange(n_sp + 1))
    n_bins = config.hist_hue_bins * config.hist_sat_bins
    hists = appearance_histograms(hue_sat_bins(rgb, order, config), sp_sorted, n_sp, n_bins)
    pts_flat = points.reshape(-1, 3)
    cl_flat = cluster_labels.ravel()
    pos_in_graph = np.full(n_sp, -1, dtype=np.int64)
    counts = np.diff(bounds)
    # robust statistics on 96 evenly spaced pixels of every superpixel, all vertices at once
    # (one nanmedian / nanpercentile call instead of one per vertex)
    samp = bounds[:-1, None] + (np.linspace(0, 1, 96)[None, :] * np.maximum(counts - 1, 0)[:, None]).astype(
        np.int64
    )
    P = np.take(pts_flat, order[np.minimum(samp, len(order) - 1)], axis=0).astype(np.float64)  # (S, 96, 3)
    centroids, lo, hi = _row_quantiles(P)
    # a superpixel whose samples all fell on pixels without depth (holes filled for the mask
    # only) takes its statistics from all its pixels; one with no depth at all stays NaN
    for s in np.flatnonzero(~np.isfinite(centroids).all(axis=1) & (counts > 0)).tolist():
        every = np.take(pts_flat, order[bounds[s] : bounds[s + 1]], axis=0).astype(np.float64)[None]
        centroids[s], lo[s], hi[s] = (q[0] for q in _row_quantiles(every))
    extents = np.nan_to_num(hi - lo)
    # bounding boxes of all superpixels at once: min / max over each id's run of pixels
    nonempty = np.flatnonzero(counts > 0)
    ys, xs = order // w, order % w
    heads = bounds[nonempty]
    x0, x1 = np.minimum.reduceat(xs, heads), np.maximum.reduceat(xs, heads) + 1
    y0, y1 = np.minimum.reduceat(ys, heads), np.maximum.reduceat(ys, heads) + 1
    for k, s in enumerate(nonempty.tolist()):
        pix = order[bounds[s] : bounds[s + 1]].copy()  # int64 flat indices
        c = int(cl_flat[pix[0]])
        g = graphs[c]
        pos_in_graph[s] = len(g.vertices)
        g.vertices.append(
            Vertex(
                id=s,
                pixels=pix,
                bbox=(int(x0[k]), int(y0[k]), int(x1[k]), int(y1[k])),
                centroid=centroids[s],
                extent=extents[s],
                hist=hists[s],
                cluster=c,
            )
        )
    pairs, close = touching_pairs(superpixels, points, config)
    keep = close >= config.min_touching_pairs
    pairs = pairs[keep]
    sp_cluster = np.full(n_sp, -1, dtype=np.int64)
    sp_cluster[flat[pix_valid]] = cl_flat[pix_valid]
    same = sp_cluster[pairs[:, 0]] == sp_cluster[pairs[:, 1]]
    pairs = pairs[same]
    for g in graphs:
        sel = sp_cluster[pairs[:, 0]] == g.cluster
        e = pos_in_graph[pairs[sel]]
        e = np.sort(e, axis=1)
        g.edges = e[np.lexsort((e[:, 1], e[:, 0]))] if len(e) else np.zeros((0, 2), dtype=np.int64)
    return [g for g in graphs if g.vertices]


def graph_components(graph: SceneGraph) -> np.ndarray:
    """(V,) component index of each vertex of one graph (0..C-1, in order of each component's
    first vertex)."""
    from interseg_cli.perception.clusters import connected_labels

    n = len(graph.vertices)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    e = np.asarray(graph.edges, dtype=np.int64).reshape(-1, 2)
    root = connected_labels(n, e[:, 0], e[:, 1])
    _, comp = np.unique(root, return_inverse=True)  # roots are smallest members: order kept
    return comp.ravel().astype(np.int64)


def object_hypotheses(scene: PerceivedScene) -> np.ndarray:
    """(H, W) int32 object-hypothesis labels: one per connected component of every graph,
    numbered from 1; -1 = none. Dynamic edges are already removed from updated graphs
    (matching.update_graphs), so the components are what the graph says now."""
    h, w = scene.superpixels.shape
    out = np.full(h * w, -1, dtype=np.int32)
    next_label = 1
    for g in scene.graphs:
        comp = graph_components(g)
        for v, c in zip(g.vertices, comp):
            out[v.pixels] = next_label + int(c)
        next_label += int(comp.max()) + 1 if len(comp) else 0
    return out.reshape(h, w)


def graph_stats(graph: SceneGraph) -> dict[str, float | int]:
    """Summary of one graph: vertices, edges, spectral norm, max-degree vertex id, components."""
    comp = graph_components(graph)
    return {
        "cluster": graph.cluster,
        "vertices": len(graph.vertices),
        "edges": len(graph.edges),
        "spectral_norm": graph.spectral_norm(),
        "max_degree_vertex": graph.vertices[graph.max_degree_vertex()].id if graph.vertices else -1,
        "components": int(comp.max()) + 1 if len(comp) else 0,
    }
