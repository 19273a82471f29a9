"""Felzenszwalb superpixels of the colour image inside the cluster masks (OpenCV ximgproc).

Paper Section V-A: "we oversegment these image patches in to superpixels using the graph based
segmentation approach". Segments never straddle two clusters (each segment is split by cluster
label), and segments below ``min_superpixel_pixels`` are merged into the touching superpixel of
the same cluster with which they share the longest border. Pixels without usable depth (holes,
flying pixels) inside a colour segment that lies mostly in one cluster join that cluster's mask
(``fill_share``): the mask is filled, the geometry is not (their points stay NaN).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from interseg_cli.perception.config import PerceptionConfig

if TYPE_CHECKING:
    from concurrent.futures import ThreadPoolExecutor

Felzenszwalb = Callable[[np.ndarray, float, float, int], np.ndarray]
"""(rgb, sigma, k, min_size) -> (H, W) segment ids: :func:`felzenszwalb_cv` or the scikit-image one."""


def felzenszwalb_cv(rgb: np.ndarray, sigma: float, k: float, min_size: int) -> np.ndarray:
    """(H, W) int32 Felzenszwalb segment ids of an (H, W, 3) uint8 image (OpenCV contrib)."""
    seg = cv2.ximgproc.segmentation.createGraphSegmentation(sigma=sigma, k=k, min_size=min_size)
    return seg.processImage(np.ascontiguousarray(rgb)).astype(np.int32)


def felzenszwalb_skimage(rgb: np.ndarray, sigma: float, k: float, min_size: int) -> np.ndarray:
    """The same algorithm from scikit-image (the plain baseline of the benchmark)."""
    from skimage.segmentation import felzenszwalb

    return felzenszwalb(rgb, scale=k, sigma=sigma, min_size=min_size).astype(np.int32)


def _bbox(mask: np.ndarray, pad: int) -> tuple[slice, slice]:
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    return (
        slice(max(0, rows[0] - pad), min(h, rows[-1] + 1 + pad)),
        slice(max(0, cols[0] - pad), min(w, cols[-1] + 1 + pad)),
    )


def cluster_box(cluster_labels: np.ndarray) -> tuple[slice, slice] | None:
    """The box of the image ``superpixels`` works in: every cluster pixel and 4 pixels around
    (None without clusters). Nothing outside it is read."""
    mask = cluster_labels >= 0
    return _bbox(mask, pad=4) if mask.any() else None


def neighbour_pairs(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique 4-connected label pairs (P, 2) (a < b, both >= 0) and their border lengths (P,)."""
    n = max(int(labels.max()) + 1 if labels.size else 1, 1)
    parts = []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        keep = (a != b) & (a >= 0) & (b >= 0)
        x, y = a[keep].astype(np.int64), b[keep].astype(np.int64)
        parts.append(np.minimum(x, y) * n + np.maximum(x, y))
    code = np.concatenate(parts)
    if n * n <= 16 * len(code) + (1 << 16):  # a dense pair table: cheaper than sorting codes
        counts = np.bincount(code, minlength=n * n)
        codes = np.flatnonzero(counts)
        counts = counts[codes]
    else:
        codes, counts = np.unique(code, return_counts=True)
    return np.stack((codes // n, codes % n), axis=1), counts


def merge_small(labels: np.ndarray, group: np.ndarray, min_pixels: int, max_rounds: int = 8) -> np.ndarray:
    """Merge segments smaller than ``min_pixels`` into the touching segment of the same ``group``
    (cluster) sharing the longest border; isolated small segments are kept. Returns a copy.

    The image is scanned for borders once; later rounds carry sizes and borders through the
    merges (the border of a union is the sum of its parts' borders) and relabel at the end."""
    out = labels.copy()
    valid = out >= 0
    if not valid.any():
        return out
    n = int(out.max()) + 1
    ids = np.arange(n)
    on = out[valid]
    sizes = np.bincount(on, minlength=n)
    seg_group = np.full(n, -1, dtype=np.int64)
    seg_group[on] = group[valid]
    pairs, border = neighbour_pairs(out)
    same = seg_group[pairs[:, 0]] == seg_group[pairs[:, 1]]
    pairs, border = pairs[same], border[same]
    total = ids.copy()  # id -> id after all merges so far
    for _ in range(max_rounds):
        small = (sizes > 0) & (sizes < min_pixels)
        if not small.any() or len(pairs) == 0:
            break
        # each small segment -> neighbour with the longest shared border (ties: larger one)
        src = np.concatenate((pairs[:, 0], pairs[:, 1]))
        dst = np.concatenate((pairs[:, 1], pairs[:, 0]))
        blen = np.concatenate((border, border))
        take = small[src]
        src, dst, blen = src[take], dst[take], blen[take]
        if len(src) == 0:
            break
        order = np.lexsort((-sizes[dst], -blen, src))
        src, dst = src[order], dst[order]
        first = np.r_[True, src[1:] != src[:-1]]
        lut = ids.copy()
        lut[src[first]] = dst[first]
        # resolve chains (a -> b -> c) and 2-cycles between two small segments
        for _ in range(8):
            nxt = lut[lut]
            if np.array_equal(nxt, lut):
                break
            lut = nxt
        cyc = lut[lut] == ids
        both = cyc & (lut != ids)
        lut[both] = np.minimum(ids, lut)[both]
        if np.array_equal(lut, ids):
            break  # the small segments left are isolated: nothing more to merge
        total = lut[total]
        sizes = np.bincount(lut, weights=sizes, minlength=n).astype(np.int64)
        # borders under the new labels: pairs inside a merge vanish, parallel ones add up
        a, b = lut[pairs[:, 0]], lut[pairs[:, 1]]
        keep = a != b
        code = np.minimum(a, b)[keep] * n + np.maximum(a, b)[keep]
        codes, inv = np.unique(code, return_inverse=True)
        border = np.bincount(inv.ravel(), weights=border[keep], minlength=len(codes)).astype(np.int64)
        pairs = np.stack((codes // n, codes % n), axis=1)
    out[valid] = total[on]
    return out


def compact(labels: np.ndarray) -> np.ndarray:
    """Renumber labels >= 0 to 0..K-1 in order of first appearance (row-major)."""
    out = np.full(labels.shape, -1, dtype=np.int32)
    valid = labels >= 0
    if not valid.any():
        return out
    vals = labels[valid].astype(np.int64)
    n = int(vals.max()) + 1
    if n > 4 * vals.size + 4096:  # sparse huge ids: sort instead of a dense table
        uniq, first, inv = np.unique(vals, return_index=True, return_inverse=True)
        rank = np.empty(len(uniq), dtype=np.int32)
        rank[np.argsort(first, kind="stable")] = np.arange(len(uniq), dtype=np.int32)
        out[valid] = rank[inv.ravel()]
        return out
    # first position of every id, then ids ranked by it
    first = np.full(n, vals.size, dtype=np.int64)
    np.minimum.at(first, vals, np.arange(vals.size, dtype=np.int64))
    present = np.flatnonzero(first < vals.size)
    rank = np.full(n, -1, dtype=np.int32)
    rank[present[np.argsort(first[present], kind="stable")]] = np.arange(len(present), dtype=np.int32)
    out[valid] = rank[vals]
    return out


def label_boxes(labels: np.ndarray, n: int) -> list[tuple[slice, slice] | None]:
    """Bounding box (row slice, column slice) of each label 0..n-1 of a (H, W) image (None when a
    label is absent)."""
    h, w = labels.shape
    # which rows / columns each label occupies: (n, H) and (n, W) occupancy tables
    if n <= 16:  # a few labels (clusters): one mask each, ~3x faster than the tables' bincounts
        rows = np.zeros((n, h), dtype=bool)
        cols = np.zeros((n, w), dtype=bool)
        for k in range(n):
            m = labels == k
            m.any(axis=1, out=rows[k])
            m.any(axis=0, out=cols[k])
    else:
        pix = np.flatnonzero(labels >= 0)  # row-major, like np.nonzero
        lab = labels.ravel()[pix].astype(np.int64)
        ys, xs = pix // w, pix % w
        rows = np.bincount(lab * h + ys, minlength=n * h).reshape(n, h) > 0
        cols = np.bincount(lab * w + xs, minlength=n * w).reshape(n, w) > 0
    present = np.asarray(rows.any(axis=1))
    y0, y1 = rows.argmax(axis=1), h - rows[:, ::-1].argmax(axis=1)
    x0, x1 = cols.argmax(axis=1), w - cols[:, ::-1].argmax(axis=1)
    return [
        (slice(int(y0[k]), int(y1[k])), slice(int(x0[k]), int(x1[k]))) if present[k] else None
        for k in range(n)
    ]


def superpixels(
    rgb: np.ndarray,
    cluster_labels: np.ndarray,
    config: PerceptionConfig,
    *,
    use_skimage: bool = False,
    fillable: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) int32 superpixel ids inside the cluster masks (-1 elsewhere; isolated fragments
    below ``min_superpixel_pixels`` are dropped, see the pipeline).

    ``fillable``: (H, W) bool pixels without usable depth; with ``superpixel_per_cluster`` one
    outside every cluster joins cluster c when its colour segment (in c's box) has at least
    ``fill_share`` of its pixels with depth in c (the superpixel then covers it).

    ``rgb``: (H, W, 3) uint8; ``cluster_labels``: (H, W) int32 (-1 = no cluster). The
    segmentation runs on each cluster's bounding box (``superpixel_per_cluster``, else once on
    the box of all clusters), resized by ``superpixel_scale``.
    ``use_skimage`` selects scikit-image's implementation (benchmark baseline).
    """
    box = cluster_box(cluster_labels)
    if box is None:
        return np.full(cluster_labels.shape, -1, dtype=np.int32)
    rs, cs = box
    cl = cluster_labels[rs, cs].astype(np.int32)  # ids as int32: half the memory traffic
    fn = felzenszwalb_skimage if use_skimage else felzenszwalb_cv
    crop = rgb[rs, cs]
    if config.superpixel_per_cluster:
        # one segmentation per cluster box: fewer pixels than the union box of spread clusters
        joint = np.full(cl.shape, -1, dtype=np.int32)
        group = np.full(cl.shape, -1, dtype=np.int32)  # the cluster of each joint pixel (filled ones too)
        offset = 0
        h, w = cl.shape
        fill = fillable[rs, cs] if fillable is not None else None
        boxes = [
            (
                c,
                slice(max(0, b[0].start - 4), min(h, b[0].stop + 4)),
                slice(max(0, b[1].start - 4), min(w, b[1].stop + 4)),
            )
            for c, b in enumerate(label_boxes(cl, int(cl.max()) + 1))  # box of label c, None if absent
            if b is not None
        ]
        # each box is segmented and cut by its cluster on worker threads (OpenCV and numpy
        # release the GIL); this thread fills holes and numbers the pieces, in cluster order
        # (a hole taken by one cluster is not another's)
        jobs = [
            (crop[r2, c2], cl[r2, c2], c, None if fill is None else fill[r2, c2], fn, config)
            for c, r2, c2 in boxes
        ]
        for (c, r2, c2), result in zip(boxes, _in_workers(_cut_box, jobs)):
            seg, sub, piece, candidates = result()
            if fill is not None:
                holes = fill[r2, c2] & (cl[r2, c2] < 0) & (joint[r2, c2] < 0)
                piece = _fill_holes(
                    piece, seg, sub, holes, fill[r2, c2], config.fill_share, candidates=candidates
                )
                sub = piece >= 0
            joint[r2, c2][sub] = piece[sub] + offset
            group[r2, c2][sub] = c
            offset += int(piece.max()) + 1
    else:
        seg = _segment(crop, fn, config)
        n_seg = int(seg.max()) + 1
        joint = np.where(cl >= 0, cl.astype(np.int64) * n_seg + seg, -1)
        # a cut-out piece of one segment can fall apart into pieces: split it into components
        joint = _split_components(joint)
        group = np.where(cl >= 0, cl, -1)
    joint = merge_small(joint, group, config.min_superpixel_pixels)
    # what is still tiny is isolated from its cluster's other segments (depth speckle, a pixel
    # touching only diagonally): dropped, it would only make a junk vertex
    valid = joint >= 0
    sizes = np.bincount(joint[valid], minlength=int(joint.max()) + 1 if valid.any() else 0)
    lut = np.append(np.where(sizes >= config.min_superpixel_pixels, np.arange(len(sizes)), -1), -1)
    joint = np.take(lut, joint)  # lut[-1] = -1: no superpixel stays none
    out = np.full(cluster_labels.shape, -1, dtype=np.int32)
    out[rs, cs] = compact(joint)
    return out


def _fill_holes(
    piece: np.ndarray,
    seg: np.ndarray,
    inside: np.ndarray,
    holes: np.ndarray,
    no_depth: np.ndarray,
    share: float,
    rounds: int = 12,
    candidates: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Grow the superpixel pieces of one cluster box into pixels without depth (``holes``).

    A hole pixel is a candidate when its colour segment may be filled (``_fill_candidates``, or
    ``candidates`` computed before). Candidates are taken one ring at a time (3x3), each by the
    single piece around it (of its own segment, unless enclosed); a candidate between two pieces
    stays empty, so filling never joins two pieces (two objects of one colour stay apart)."""
    if not holes.any():
        return piece
    ok, enclosed = candidates if candidates is not None else _fill_candidates(seg, inside, no_depth, share)
    todo = holes & ok[seg]
    if not todo.any() or not (piece >= 0).any():
        return piece
    out = piece.astype(np.int64)  # a copy
    piece_seg = np.full(int(out.max()) + 1, -1, dtype=np.int64)
    on = out >= 0
    piece_seg[out[on]] = seg[on]
    # only the box of the candidates (and one pixel around) can change
    rows, cols = np.flatnonzero(todo.any(axis=1)), np.flatnonzero(todo.any(axis=0))
    win = (slice(max(rows[0] - 1, 0), rows[-1] + 2), slice(max(cols[0] - 1, 0), cols[-1] + 2))
    sub, todo, seg = out[win].copy(), todo[win].copy(), np.ascontiguousarray(seg[win])
    k3 = np.ones((3, 3), np.uint8)
    # the labels as float32 twice: -1 where empty (for the max) and 2**24 (for the min), kept
    # up to date pixel by pixel instead of rebuilt every ring
    hi_src = sub.astype(np.float32)
    lo_src = np.where(sub >= 0, hi_src, np.float32(2**24))
    todo_f, seg_f, sub_f = todo.ravel(), seg.ravel(), sub.reshape(-1)
    hi_f, lo_f = hi_src.ravel(), lo_src.ravel()
    for _ in range(rounds):
        hi = cv2.dilate(hi_src, k3).ravel()  # -1 = none, so the max is a piece when any is near
        lo = cv2.erode(lo_src, k3).ravel()
        # todo pixels are empty (sub < 0) by construction
        take = np.flatnonzero(todo_f & (hi >= 0) & (hi == lo))
        if len(take) == 0:
            break
        cand = hi[take].astype(np.int64)
        st = seg_f[take]
        same = (piece_seg[cand] == st) | enclosed[st]
        if not same.any():
            break
        idx, val = take[same], cand[same]
        sub_f[idx] = val
        hi_f[idx] = val
        lo_f[idx] = val
        todo_f[idx] = False
    out[win] = sub
    return out


def _fill_candidates(
    seg: np.ndarray, inside: np.ndarray, no_depth: np.ndarray, share: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per segment id of ``seg``: may its holes be filled (``ok``: at least ``share`` of its
    pixels with depth lie ``inside`` the cluster, or it has no depth at all and is enclosed by
    the cluster, >= 90 % of its border: a specular patch), and is it such an ``enclosed`` one."""
    n_seg = int(seg.max()) + 1
    n_in = np.bincount(seg[inside], minlength=n_seg)
    n_out = np.bincount(seg[~inside & ~no_depth], minlength=n_seg)
    ok = (n_in > 0) & (n_in >= share * (n_in + n_out))
    # a segment without any depth (a specular patch) enclosed by the cluster: its border
    # pixels (4-neighbours in other segments) are >= 90 % in the cluster
    blind = (n_in + n_out) == 0
    if blind.any():
        border_in = np.zeros(n_seg, np.int64)
        border_all = np.zeros(n_seg, np.int64)
        for a, b, ia, ib in (
            (seg[:, :-1], seg[:, 1:], inside[:, :-1], inside[:, 1:]),
            (seg[:-1, :], seg[1:, :], inside[:-1, :], inside[1:, :]),
        ):
            diff = a != b
            for s_, other in ((a[diff], ib[diff]), (b[diff], ia[diff])):
                border_all += np.bincount(s_, minlength=n_seg)
                border_in += np.bincount(s_[other], minlength=n_seg)
        enclosed = blind & (border_all > 0) & (border_in >= 0.9 * border_all)
        ok |= enclosed
    else:
        enclosed = blind
    return ok, enclosed


_pool: ThreadPoolExecutor | None = None


def _drop_pool() -> None:
    """A forked child has no worker threads: it makes its own pool."""
    global _pool
    _pool = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_drop_pool)


def _cut_box(
    crop: np.ndarray,
    labels: np.ndarray,
    c: int,
    no_depth: np.ndarray | None,
    fn: Callable[..., np.ndarray],
    config: PerceptionConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """One cluster's box: its segment ids (``_segment`` of ``crop``), the cluster's mask
    (``labels == c``), the 4-connected pieces the cluster cuts the segments into (each its own
    id) and, with ``no_depth``, the segments whose holes may be filled (``_fill_candidates``)."""
    seg = _segment(crop, fn, config)
    sub = labels == c
    piece = _split_components(np.where(sub, seg, -1))
    candidates = None if no_depth is None else _fill_candidates(seg, sub, no_depth, config.fill_share)
    return seg, sub, piece, candidates


def _in_workers(fn: Callable[..., Any], jobs: list[tuple[Any, ...]]) -> list[Callable[[], Any]]:
    """``fn(*job)`` of every job, started at once on up to two worker threads (the machine's
    cores, at most 2); each returned callable waits for its job's result. A single job, a
    single core, or cores kept busy by other work (1-minute load average >= the cores: extra
    threads then only queue, measured ~10 % slower): run here when its result is asked for."""
    global _pool
    if len(jobs) < 2 or _workers() < 2 or _busy():
        return [functools.partial(fn, *job) for job in jobs]
    if _pool is None:
        from concurrent.futures import ThreadPoolExecutor  # only when threads run: ~4 ms to import

        _pool = ThreadPoolExecutor(max_workers=_workers(), thread_name_prefix="superpixels")
    return [_pool.submit(fn, *job).result for job in jobs]


def _busy() -> bool:
    """The machine's cores are taken by other work (1-minute load average >= the cores)."""
    try:
        return os.getloadavg()[0] >= _workers()
    except OSError:  # no load average
        return False


@functools.cache
def _workers() -> int:
    """Worker threads for the segmentations: the cores this process may run on, at most 2."""
    try:
        return max(1, min(2, len(os.sched_getaffinity(0))))
    except AttributeError:  # no sched_getaffinity (macOS)
        return max(1, min(2, os.cpu_count() or 1))


def _segment(crop: np.ndarray, fn: Felzenszwalb, config: PerceptionConfig) -> np.ndarray:
    """(h, w) int32 Felzenszwalb segment ids of a (h, w, 3) crop at ``superpixel_scale``, back at
    (h, w)."""
    s = config.superpixel_scale
    min_size = max(1, round(config.felzenszwalb_min_size * s * s))
    small: np.ndarray = cv2.resize(crop, None, fx=s, fy=s, interpolation=cv2.INTER_AREA) if s < 1.0 else crop
    if min(small.shape[:2]) < 2:
        small = crop
    seg = fn(np.ascontiguousarray(small), config.felzenszwalb_sigma, config.felzenszwalb_k, min_size)
    if seg.shape != crop.shape[:2]:
        seg = cv2.resize(seg, (crop.shape[1], crop.shape[0]), interpolation=cv2.INTER_NEAREST)
    return seg.astype(np.int32, copy=False)  # ids < H x W: int32 halves the traffic of the cuts


def _split_components(labels: np.ndarray) -> np.ndarray:
    """Give every 4-connected piece of each label its own id (labels >= 0), ids compacted.

    OpenCV labels binary images only, so the pixels go on a grid of twice the resolution where
    the cell between two 4-neighbours is set when they carry the same label: a component of
    that grid is a 4-connected piece of one label."""
    h, w = labels.shape
    g = np.zeros((2 * h - 1, 2 * w - 1), dtype=np.uint8)
    on = labels >= 0
    g[::2, ::2] = on
    g[::2, 1::2] = (labels[:, :-1] == labels[:, 1:]) & on[:, :-1]
    g[1::2, ::2] = (labels[:-1, :] == labels[1:, :]) & on[:-1, :]
    _, cc = cv2.connectedComponents(g, connectivity=4, ltype=cv2.CV_32S)
    return compact(cc[::2, ::2].astype(np.int64) - 1)
