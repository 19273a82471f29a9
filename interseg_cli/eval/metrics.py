"""Segmentation and graph measures of ../shared/design/METHOD.md, written from its definitions.

Overlap and boundary P/R/F follow the OCID/OSD protocol: predicted segments and ground-truth
objects are matched one-to-one (Hungarian) on pairwise F-measure; labels <= 0 are "no object" in
both images (predictions use -1, ground truth 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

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
        raise ValueError(f"prediction {np.shape(pred)} and ground truth {np.shape(gt)} differ in shape")


def _hungarian_f(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from scipy.optimize import linear_sum_assignment

    if F.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    rows, cols = linear_sum_assignment(-F)
    keep = F[rows, cols] > 0
    return rows[keep], cols[keep]


def _overlap_tables(pred: np.ndarray, gt: np.ndarray):
    p, kp = _relabel(pred)
    g, kg = _relabel(gt)
    inter = np.bincount((p * (kg + 1) + g).ravel(), minlength=(kp + 1) * (kg + 1)).reshape(kp + 1, kg + 1)
    tp = inter[1:, 1:].astype(np.float64)
    psize = inter[1:, :].sum(axis=1).astype(np.float64)
    gsize = inter[:, 1:].sum(axis=0).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        F = np.nan_to_num(2 * tp / (psize[:, None] + gsize[None, :]))
    return tp, psize, gsize, F


def overlap_prf(pred: np.ndarray, gt: np.ndarray) -> PRF:
    """Overlap P/R/F of (H, W) int predicted segments against (H, W) int ground-truth objects.

    P = true-positive pixels of the matched pairs / all predicted object pixels; R = the same /
    all ground-truth object pixels. No predictions: P = 1, R = 0, F = 0.

    >>> overlap_prf(np.array([[1, 1, -1]]), np.array([[1, 1, 0]]))
    PRF(precision=1.0, recall=1.0, f=1.0)
    """
    _check(pred, gt)
    tp, psize, gsize, F = _overlap_tables(pred, gt)
    if psize.sum() == 0:
        return PRF(1.0, 0.0, 0.0)
    if gsize.sum() == 0:
        return PRF(0.0, 1.0, 0.0)
    r, c = _hungarian_f(F)
    t = tp[r, c].sum()
    P, R = float(t / psize.sum()), float(t / gsize.sum())
    return PRF(P, R, _f(P, R))


def boundary_tolerance(shape: tuple[int, ...]) -> int:
    """ceil(0.003 x image diagonal) pixels (2 px at 640x480)."""
    return int(math.ceil(0.003 * math.hypot(shape[0], shape[1])))


def boundaries(labels: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels of a segment (> 0) with a 4-neighbour of another label."""
    lab = np.asarray(labels)
    b = np.zeros(lab.shape, dtype=bool)
    dh = lab[:, 1:] != lab[:, :-1]
    dv = lab[1:, :] != lab[:-1, :]
    b[:, 1:] |= dh
    b[:, :-1] |= dh
    b[1:, :] |= dv
    b[:-1, :] |= dv
    return b & (lab > 0)


def boundary_prf(pred: np.ndarray, gt: np.ndarray, tolerance: int | None = None) -> PRF:
    """Boundary P/R/F: per-object boundary pixels matched within ``tolerance`` pixels
    (default :func:`boundary_tolerance`); pairs matched by Hungarian on boundary F-measure."""
    _check(pred, gt)
    p, kp = _relabel(pred)
    g, kg = _relabel(gt)
    bp, bg = boundaries(p), boundaries(g)
    n_bp = np.bincount(p[bp], minlength=kp + 1)[1:].astype(np.float64)
    n_bg = np.bincount(g[bg], minlength=kg + 1)[1:].astype(np.float64)
    if n_bp.sum() == 0:
        return PRF(1.0, 0.0, 0.0)
    if n_bg.sum() == 0:
        return PRF(0.0, 1.0, 0.0)
    tol = boundary_tolerance(p.shape) if tolerance is None else int(tolerance)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * tol + 1, 2 * tol + 1))
    # prec[i, j]: boundary pixels of pred i near gt j's boundary; rec[i, j]: the converse
    prec = np.zeros((kp, kg))
    rec = np.zeros((kp, kg))
    for j in range(kg):
        near = cv2.dilate((bg & (g == j + 1)).astype(np.uint8), kernel).astype(bool)
        prec[:, j] = np.bincount(p[bp & near], minlength=kp + 1)[1:]
    for i in range(kp):
        near = cv2.dilate((bp & (p == i + 1)).astype(np.uint8), kernel).astype(bool)
        rec[i, :] = np.bincount(g[bg & near], minlength=kg + 1)[1:]
    with np.errstate(invalid="ignore", divide="ignore"):
        Pm = np.nan_to_num(prec / n_bp[:, None])
        Rm = np.nan_to_num(rec / n_bg[None, :])
        F = np.nan_to_num(2 * Pm * Rm / (Pm + Rm))
    r, c = _hungarian_f(F)
    P = float(prec[r, c].sum() / n_bp.sum())
    R = float(rec[r, c].sum() / n_bg.sum())
    return PRF(P, R, _f(P, R))


def f75(pred: np.ndarray, gt: np.ndarray) -> float:
    """Share of ground-truth objects whose matched overlap F-measure exceeds 0.75 (unmatched
    objects count as F = 0); 1.0 when there is no ground-truth object."""
    _check(pred, gt)
    _, _, gsize, F = _overlap_tables(pred, gt)
    if len(gsize) == 0:
        return 1.0
    r, c = _hungarian_f(F)
    return float((F[r, c] > 0.75).sum() / len(gsize))


def segmentation_metrics(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """All static segmentation measures in one dict: overlap_p/r/f, boundary_p/r/f, f75."""
    o = overlap_prf(pred, gt)
    b = boundary_prf(pred, gt)
    return {
        "overlap_p": o.precision, "overlap_r": o.recall, "overlap_f": o.f,
        "boundary_p": b.precision, "boundary_r": b.recall, "boundary_f": b.f,
        "f75": f75(pred, gt),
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
        maj = np.array([np.bincount(gt[v.pixels].astype(np.int64)).argmax() if len(v.pixels) else 0
                        for v in g.vertices])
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
        "dynamic_precision": dp, "dynamic_recall": dr,
        "rigid_precision": rp, "rigid_recall": rr,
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
