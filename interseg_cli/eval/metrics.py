"""Segmentation and graph measures of ../shared/design/METHOD.md.

Overlap and boundary P/R/F and %F75 follow the OCID/OSD protocol as published in
``multilabel_metrics`` of chrisdxie/uois ``src/evaluation.py``: predicted segments and
ground-truth objects are assigned one-to-one (Hungarian) on pairwise overlap F-measure, and that
one assignment scores the overlap, the boundaries and %F75. Labels <= 0 are "no object" in both
images (predictions use -1, ground truth 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from interseg_cli.eval.errors import EvalError
from interseg_cli.groundtruth.contacts import singulation
from interseg_cli.io.types import Observation
from interseg_cli.jsonsafe import jsonable
from interseg_cli.perception.graph import object_hypotheses
from interseg_cli.perception.types import PerceivedScene


@dataclass(frozen=True)
class PRF:
    """Precision, recall and their harmonic mean F."""

    precision: float
    recall: float
    f: float


def _f(p: float, r: float) -> float:
    return 0.0 if p + r <= 0 else 2 * p * r / (p + r)


def _relabel(lab: np.ndarray) -> tuple[np.ndarray, int]:
    """Map labels > 0 to 1..K (0 = none); returns the map and K."""
    lab = np.asarray(lab)
    out = np.zeros(lab.shape, dtype=np.int64)
    pos = lab > 0
    if not pos.any():
        return out, 0
    uniq, inv = np.unique(lab[pos], return_inverse=True)
    out[pos] = inv.ravel() + 1
    return out, len(uniq)


def _check(pred: np.ndarray, gt: np.ndarray) -> None:
    if np.shape(pred) != np.shape(gt):
        raise EvalError(f"prediction {np.shape(pred)} and ground truth {np.shape(gt)} differ in shape")


def _assignment(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one (Hungarian) assignment maximising the summed pairwise overlap F-measure.

    ``F`` is (predicted, ground truth). Every assigned pair is kept, those with F = 0 too
    (min(K_pred, K_gt) pairs), as ``multilabel_metrics`` of chrisdxie/uois ``src/evaluation.py``
    does with munkres on ``F.max() - F``: such a pair adds nothing to the overlap scores but its
    boundaries may still lie within the tolerance of each other. Where several assignments reach
    the same total, scipy and munkres may pick different ones."""
    from scipy.optimize import linear_sum_assignment

    if F.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    rows, cols = linear_sum_assignment(F, maximize=True)
    return rows.astype(np.int64), cols.astype(np.int64)


@dataclass(frozen=True)
class _Tables:
    """Relabelled images (1..K, 0 = none), pairwise overlap tables and their assignment."""

    pred: np.ndarray
    gt: np.ndarray
    tp: np.ndarray  # (Kp, Kg) intersecting pixels
    psize: np.ndarray  # (Kp,)
    gsize: np.ndarray  # (Kg,)
    F: np.ndarray  # (Kp, Kg) overlap F-measure
    rows: np.ndarray  # assigned predicted segments (0-based)
    cols: np.ndarray  # their ground-truth objects (0-based)


def _tables(pred: np.ndarray, gt: np.ndarray) -> _Tables:
    _check(pred, gt)
    p, kp = _relabel(pred)
    g, kg = _relabel(gt)
    inter = np.bincount((p * (kg + 1) + g).ravel(), minlength=(kp + 1) * (kg + 1)).reshape(kp + 1, kg + 1)
    tp = inter[1:, 1:].astype(np.float64)
    psize = inter[1:, :].sum(axis=1).astype(np.float64)
    gsize = inter[:, 1:].sum(axis=0).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        F = np.nan_to_num(2 * tp / (psize[:, None] + gsize[None, :]))
    rows, cols = _assignment(F)
    return _Tables(p, g, tp, psize, gsize, F, rows, cols)


def _empty_case(kp: int, kg: int) -> PRF | None:
    """The published edge cases: nothing predicted of nothing = 1; only one side empty = 0."""
    if kp == 0 and kg == 0:
        return PRF(1.0, 1.0, 1.0)
    if kp == 0:
        return PRF(1.0, 0.0, 0.0)
    if kg == 0:
        return PRF(0.0, 1.0, 0.0)
    return None


def _overlap(t: _Tables) -> PRF:
    empty = _empty_case(len(t.psize), len(t.gsize))
    if empty is not None:
        return empty
    hit = t.tp[t.rows, t.cols].sum()
    P, R = float(hit / t.psize.sum()), float(hit / t.gsize.sum())
    return PRF(P, R, _f(P, R))


def overlap_prf(pred: np.ndarray, gt: np.ndarray) -> PRF:
    """Overlap P/R/F of (H, W) int predicted segments against (H, W) int ground-truth objects.

    P = true-positive pixels of the assigned pairs / all predicted object pixels; R = the same /
    all ground-truth object pixels. No prediction and no object: P = R = F = 1; no prediction:
    P = 1, R = 0, F = 0; no object: P = 0, R = 1, F = 0.

    >>> overlap_prf(np.array([[1, 1, -1]]), np.array([[1, 1, 0]]))
    PRF(precision=1.0, recall=1.0, f=1.0)
    """
    return _overlap(_tables(pred, gt))


def boundary_tolerance(shape: tuple[int, ...]) -> int:
    """ceil(0.003 x image diagonal) pixels (3 px at 640x480)."""
    return int(math.ceil(0.003 * math.hypot(shape[0], shape[1])))


_SQUARE3 = np.ones((3, 3), np.uint8)


def mask_boundary(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels of ``mask`` that its 3x3 erosion removes, i.e. those with one of
    their 8 neighbours outside the mask; outside the image counts as outside the mask, so mask
    pixels on the image border are boundary pixels.

    >>> mask_boundary(np.ones((3, 4), bool)).astype(int)
    array([[1, 1, 1, 1],
           [1, 0, 0, 1],
           [1, 1, 1, 1]])
    """
    m = np.asarray(mask, dtype=np.uint8)
    inner = cv2.erode(m, _SQUARE3, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return (m > 0) & (inner == 0)


class _Boundaries:
    """Boundary pixels of each segment of a relabelled image, on the segment's bounding box
    grown by ``margin`` (clipped to the image), for cheap per-pair matching."""

    def __init__(self, labels: np.ndarray, k: int, margin: int) -> None:
        self.shape = labels.shape
        self.boxes: list[tuple[int, int, int, int]] = []
        self.maps: list[np.ndarray] = []
        h, w = labels.shape
        from scipy import ndimage

        for i, sl in enumerate(ndimage.find_objects(labels, max_label=k)):
            if sl is None:  # a label with no pixel cannot occur after relabelling
                self.boxes.append((0, 0, 0, 0))
                self.maps.append(np.zeros((0, 0), bool))
                continue
            y0, y1 = max(0, sl[0].start - margin), min(h, sl[0].stop + margin)
            x0, x1 = max(0, sl[1].start - margin), min(w, sl[1].stop + margin)
            crop = labels[y0:y1, x0:x1] == i + 1
            # the grown box reaches past the mask by >= 1 px except at the image border, where
            # the erosion's constant-0 border is the image-border rule
            self.boxes.append((y0, y1, x0, x1))
            self.maps.append(mask_boundary(crop))
        self.counts = np.array([int(b.sum()) for b in self.maps], dtype=np.float64)

    def full(self, i: int) -> np.ndarray:
        out = np.zeros(self.shape, dtype=bool)
        y0, y1, x0, x1 = self.boxes[i]
        out[y0:y1, x0:x1] = self.maps[i]
        return out


def _near(a: np.ndarray, b: np.ndarray, disk: np.ndarray) -> int:
    """Pixels of boundary ``a`` within the ``disk`` dilation of boundary ``b`` (full images)."""
    rows = np.flatnonzero(a.any(axis=1) | b.any(axis=1))
    cols = np.flatnonzero(a.any(axis=0) | b.any(axis=0))
    if len(rows) == 0 or not a.any() or not b.any():
        return 0
    r = disk.shape[0] // 2
    y0, y1 = max(0, rows[0] - r), min(a.shape[0], rows[-1] + r + 1)
    x0, x1 = max(0, cols[0] - r), min(a.shape[1], cols[-1] + r + 1)
    grown = cv2.dilate(b[y0:y1, x0:x1].astype(np.uint8), disk)
    return int((a[y0:y1, x0:x1] & (grown > 0)).sum())


def _boundary(t: _Tables, tolerance: int | None) -> PRF:
    kp, kg = len(t.psize), len(t.gsize)
    empty = _empty_case(kp, kg)
    if empty is not None:
        return empty
    from skimage.morphology import disk as skdisk

    tol = boundary_tolerance(t.pred.shape) if tolerance is None else int(tolerance)
    disk = skdisk(tol).astype(np.uint8)  # type: ignore[no-untyped-call]  # scikit-image leaves disk unannotated
    bp = _Boundaries(t.pred, kp, tol + 1)
    bg = _Boundaries(t.gt, kg, tol + 1)
    hit_p = hit_r = 0
    for i, j in zip(t.rows.tolist(), t.cols.tolist()):
        a, b = bp.full(i), bg.full(j)
        hit_p += _near(a, b, disk)  # predicted boundary near the object's boundary
        hit_r += _near(b, a, disk)  # the object's boundary near the predicted one
    P = float(hit_p / bp.counts.sum())
    R = float(hit_r / bg.counts.sum())
    return PRF(P, R, _f(P, R))


def boundary_prf(pred: np.ndarray, gt: np.ndarray, tolerance: int | None = None) -> PRF:
    """Boundary P/R/F as in the OCID/OSD protocol of ``multilabel_metrics`` in chrisdxie/uois
    ``src/evaluation.py`` (after Dave et al. 2019).

    The predicted segments and ground-truth objects are paired by the overlap assignment
    (:func:`overlap_prf`'s Hungarian on overlap F). Each segment's boundary is
    :func:`mask_boundary` of its own mask. For an assigned pair, a predicted boundary pixel is a
    true positive when it lies within the object's boundary dilated by a disk of radius
    ``tolerance`` (``skimage.morphology.disk``; default :func:`boundary_tolerance`), and an object
    boundary pixel is recalled when it lies within the predicted boundary dilated the same way.
    P = precision true positives / all predicted boundary pixels, R = recall true positives / all
    object boundary pixels. Empty cases as :func:`overlap_prf`.
    """
    return _boundary(_tables(pred, gt), tolerance)


def f75(pred: np.ndarray, gt: np.ndarray) -> float:
    """Share of ground-truth objects whose assigned overlap F-measure exceeds 0.75 (unassigned
    objects count as F = 0); 1.0 when there is no ground-truth object."""
    return _f75(_tables(pred, gt))


def _f75(t: _Tables) -> float:
    if len(t.gsize) == 0:
        return 1.0
    return float((t.F[t.rows, t.cols] > 0.75).sum() / len(t.gsize))


def segmentation_metrics(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """All static segmentation measures in one dict: overlap_p/r/f, boundary_p/r/f, f75."""
    t = _tables(pred, gt)
    o = _overlap(t)
    b = _boundary(t, None)
    return {
        "overlap_p": o.precision,
        "overlap_r": o.recall,
        "overlap_f": o.f,
        "boundary_p": b.precision,
        "boundary_r": b.recall,
        "boundary_f": b.f,
        "f75": _f75(t),
    }


def _pr(tp: int, n_pred: int, n_true: int) -> tuple[float, float]:
    return (tp / n_pred if n_pred else 1.0), (tp / n_true if n_true else 1.0)


def edge_accuracy(
    scene: PerceivedScene, gt_instances: np.ndarray, dynamic: Sequence[np.ndarray] | None = None
) -> dict[str, float]:
    """Precision/recall of "dynamic" (between two objects) and "rigid" (within one object) edges.

    Truth: an edge is rigid when both superpixels' majority ground-truth id is the same object
    (> 0); edges with an end mostly on no object are excluded. Prediction: ``dynamic[g]`` (E_g,)
    bool per graph (e.g. ``GraphMatch.dynamic``); None = every edge predicted rigid (a static
    graph claims its edges). No predicted edges of a class: its precision is 1.
    """
    gt = np.asarray(gt_instances).ravel()
    true_dyn, pred_dyn = [], []
    for gi, g in enumerate(scene.graphs):
        if not len(g.edges):
            continue
        maj = np.array(
            [np.bincount(gt[v.pixels].astype(np.int64)).argmax() if len(v.pixels) else 0 for v in g.vertices]
        )
        a, b = maj[g.edges[:, 0]], maj[g.edges[:, 1]]
        keep = (a > 0) & (b > 0)
        true_dyn.append((a != b)[keep])
        pd = np.zeros(len(g.edges), dtype=bool) if dynamic is None else np.asarray(dynamic[gi], dtype=bool)
        pred_dyn.append(pd[keep])
    t = np.concatenate(true_dyn) if true_dyn else np.zeros(0, dtype=bool)
    p = np.concatenate(pred_dyn) if pred_dyn else np.zeros(0, dtype=bool)
    dp, dr = _pr(int((t & p).sum()), int(p.sum()), int(t.sum()))
    rp, rr = _pr(int((~t & ~p).sum()), int((~p).sum()), int((~t).sum()))
    return {
        "edges": int(len(t)),
        "true_dynamic": int(t.sum()),
        "true_rigid": int((~t).sum()),
        "dynamic_precision": dp,
        "dynamic_recall": dr,
        "rigid_precision": rp,
        "rigid_recall": rr,
        "accuracy": float((t == p).mean()) if len(t) else 1.0,
    }


def segmentation_against_truth(scene: PerceivedScene, obs: Observation) -> dict[str, Any] | None:
    """Metrics of the object hypotheses of ``scene`` (its current graphs' connected components)
    against ``obs.instances``; None when the observation carries no ground truth."""
    if obs.instances is None:
        return None
    pred = object_hypotheses(scene)
    m = dict(segmentation_metrics(pred, np.asarray(obs.instances)))
    out: dict[str, Any] = {k: m[k] for k in ("overlap_f", "boundary_f", "f75") if k in m}
    out.update({k: v for k, v in m.items() if k not in out and np.isscalar(v)})
    # Graph accuracy: the current graphs claim each remaining edge rigid (the loop removed the
    # edges it found dynamic), so rigid precision = share of remaining edges within one object.
    edges = edge_accuracy(scene, np.asarray(obs.instances))
    out["edges"] = edges["edges"]
    out["edges_between_objects"] = edges["true_dynamic"]
    out["edge_rigid_precision"] = edges["rigid_precision"]
    if obs.contacts is not None:
        sing = singulation(obs.contacts)  # objects, singulated (count), share, all_singulated
        out["singulated"] = sing["singulated_share"]
        out["singulated_objects"] = sing["singulated"]
        out["objects"] = sing["objects"]
        out["all_singulated"] = sing["all_singulated"]
    return jsonable(out)
