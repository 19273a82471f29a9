"""Segmentation and graph measures on hand-built cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.eval.errors import EvalError
from interseg_cli.eval.metrics import (
    PRF,
    boundary_prf,
    boundary_tolerance,
    edge_accuracy,
    f75,
    mask_boundary,
    overlap_prf,
    segmentation_metrics,
    singulation,
)
from interseg_cli.io.types import ObjectContacts
from interseg_cli.perception.types import PerceivedScene, Plane, SceneGraph, Vertex


@pytest.fixture()
def gt() -> np.ndarray:
    g = np.zeros((20, 20), dtype=np.int64)
    g[2:8, 2:8] = 1  # 36 px
    g[10:18, 10:18] = 2  # 64 px
    return g


def test_perfect_prediction(gt):
    pred = np.where(gt > 0, gt + 10, -1)  # ids need not agree
    m = segmentation_metrics(pred, gt)
    assert m == pytest.approx({k: 1.0 for k in m})


def test_one_merge(gt):
    pred = np.where(gt > 0, 1, -1)
    o = overlap_prf(pred, gt)
    # the merged segment matches object 2: 64 TP of 100 predicted, of 100 true
    assert o.precision == pytest.approx(0.64) and o.recall == pytest.approx(0.64)
    assert o.f == pytest.approx(0.64)
    assert f75(pred, gt) == pytest.approx(0.5)  # object 2: F = 2*64/(100+64) = 0.78 > 0.75
    b = boundary_prf(pred, gt)
    # boundaries: 20 px (object 1) + 28 px (object 2); the match keeps object 2's
    assert b.precision == pytest.approx(28 / 48) and b.recall == pytest.approx(28 / 48)


def test_one_split(gt):
    pred = np.where(gt > 0, gt, -1)
    pred[2:5, 2:8] = 3  # object 1 cut into two halves of 18 px
    o = overlap_prf(pred, gt)
    assert o.precision == pytest.approx(82 / 100) and o.recall == pytest.approx(82 / 100)
    assert f75(pred, gt) == pytest.approx(0.5)  # the half has F = 2*18/54 = 0.67
    b = boundary_prf(pred, gt)
    assert b.recall < 1.0 and b.precision < 1.0


def test_empty_prediction(gt):
    pred = -np.ones_like(gt)
    assert overlap_prf(pred, gt) == PRF(1.0, 0.0, 0.0)
    assert boundary_prf(pred, gt) == PRF(1.0, 0.0, 0.0)
    assert f75(pred, gt) == 0.0


def test_zero_and_negative_are_no_object(gt):
    a = np.where(gt > 0, gt, 0)
    b = np.where(gt > 0, gt, -1)
    assert segmentation_metrics(a, gt) == segmentation_metrics(b, gt)


def test_boundary_tolerance_counts_near_misses():
    g = np.zeros((480, 640), dtype=np.int64)
    g[100:200, 100:200] = 1
    p = np.zeros_like(g)
    p[101:201, 101:201] = 1  # shifted by one pixel
    assert boundary_tolerance(g.shape) == 3
    assert boundary_prf(p, g).f == pytest.approx(1.0)
    assert boundary_prf(p, g, tolerance=0).f < 0.5
    assert overlap_prf(p, g).f == pytest.approx(99 * 99 / 10000)


def test_shape_mismatch_is_reported(gt):
    with pytest.raises(EvalError, match="differ in shape"):
        overlap_prf(gt[:5], gt)


def _scene(sp: np.ndarray, edges: list[tuple[int, int]]) -> PerceivedScene:
    h, w = sp.shape
    verts = []
    for i in range(int(sp.max()) + 1):
        pix = np.flatnonzero(sp.ravel() == i)
        verts.append(Vertex(i, pix, (0, 0, w, h), np.zeros(3), np.zeros(3), np.ones(4) / 4, 0))
    g = SceneGraph(0, verts, np.array(edges, dtype=np.int64).reshape(-1, 2))
    return PerceivedScene(
        rgb=np.zeros((h, w, 3), np.uint8),
        points=np.zeros((h, w, 3), np.float32),
        valid=np.ones((h, w), bool),
        plane=Plane(np.array([0, 0, 1.0]), 0.0),
        cluster_labels=np.where(sp >= 0, 0, -1),
        superpixels=sp,
        graphs=[g],
        K=np.eye(3),
        base_T_camera=np.eye(4),
    )


def test_edge_accuracy_against_ground_truth():
    sp = np.array([[0, 0, 1, 1, 2, 2, 3, 3]])
    gt = np.array([[1, 1, 1, 1, 2, 2, 0, 0]])
    scene = _scene(sp, [(0, 1), (1, 2), (2, 3)])  # rigid, dynamic, excluded (background)
    static = edge_accuracy(scene, gt)
    assert static["edges"] == 2 and static["true_dynamic"] == 1 and static["true_rigid"] == 1
    assert static["dynamic_recall"] == 0.0 and static["dynamic_precision"] == 1.0
    assert static["rigid_precision"] == 0.5 and static["accuracy"] == 0.5
    right = edge_accuracy(scene, gt, dynamic=[np.array([False, True, False])])
    assert right["accuracy"] == 1.0 and right["dynamic_recall"] == 1.0
    wrong = edge_accuracy(scene, gt, dynamic=[np.array([True, False, True])])
    assert wrong["accuracy"] == 0.0 and wrong["dynamic_precision"] == 0.0


def test_singulation():
    c = ObjectContacts(0, "base", np.array([1, 2, 3, 4]), np.array([[1, 2]]), np.array([5]), np.zeros((4, 7)))
    s = singulation(c)
    assert s["objects"] == 5 and s["singulated"] == 3
    assert s["singulated_share"] == pytest.approx(0.6) and s["all_singulated"] is False
    done = ObjectContacts(0, "base", np.array([1, 2]), np.zeros((0, 2)), np.zeros(0), np.zeros((2, 7)))
    assert singulation(done)["all_singulated"] is True


# -- the published protocol (chrisdxie/uois src/evaluation.py), hand-computed answers ---------


def test_mask_boundary_is_mask_minus_its_3x3_erosion():
    m = np.zeros((6, 7), bool)
    m[1:5, 1:6] = True  # 4 x 5 block: 4*5 - 2*3 interior = 14 boundary pixels
    b = mask_boundary(m)
    assert b.sum() == 14 and not b[2:4, 2:5].any() and b[1, 1:6].all()
    diag = np.zeros((5, 5), bool)
    diag[1:4, 1:4] = True
    diag[1, 1] = False  # the centre now has an 8-neighbour (diagonal) outside: boundary too
    assert mask_boundary(diag)[2, 2]


def test_image_border_pixels_are_boundary():
    m = np.zeros((5, 5), bool)
    m[:3, :3] = True  # touches the top and left image border
    b = mask_boundary(m)
    # only (1, 1) has all 8 neighbours inside; (0, 0), (0, 1), (1, 0) are boundary because the
    # image border counts as outside (else the boundary would be 5 pixels)
    assert b.sum() == 8 and not b[1, 1] and b[0, 0] and b[0, 1] and b[1, 0]
    full = np.ones((4, 4), bool)
    assert mask_boundary(full).sum() == 12  # a whole-image mask: its frame


def test_empty_prediction_of_empty_scene_scores_one():
    nothing = np.zeros((8, 8), np.int64)
    m = segmentation_metrics(-np.ones_like(nothing), nothing)
    assert m == {k: 1.0 for k in m}
    only_pred = np.where(np.arange(64).reshape(8, 8) < 10, 1, -1)
    assert overlap_prf(only_pred, nothing) == PRF(0.0, 1.0, 0.0)
    assert boundary_prf(only_pred, nothing) == PRF(0.0, 1.0, 0.0)
    assert f75(only_pred, nothing) == 1.0


def test_boundary_reuses_the_overlap_assignment():
    # object A (1) 4x4 at the left, object B (2) 4x4 at the right, 1 px gap. Prediction: segment
    # 7 = A's left half + B, segment 9 = A's right half. Overlap F: 7-A 8/(24+16)*2 = 0.4,
    # 7-B 2*16/40 = 0.8, 9-A 2*8/24 = 0.667, 9-B 0: the assignment is 7-B, 9-A (total 1.467).
    gt = np.zeros((6, 11), np.int64)
    gt[1:5, 1:5] = 1
    gt[1:5, 6:10] = 2
    pred = -np.ones_like(gt)
    pred[1:5, 1:3] = 7
    pred[1:5, 6:10] = 7
    pred[1:5, 3:5] = 9
    o = overlap_prf(pred, gt)
    assert o.precision == pytest.approx(24 / 32) and o.recall == pytest.approx(24 / 32)
    # boundaries with tolerance 0 (exact): A 12 px, B 12 px; segment 7: left half 8 + B 12 = 20;
    # segment 9 (4x2 block, all boundary) 8. Pair 7-B: 12 of 7's pixels on B's boundary, B's 12
    # recalled; pair 9-A: 9 covers columns 3-4 of rows 1-4, where A's boundary is row 1, row 4
    # and column 4: 6 px either way.
    b = boundary_prf(pred, gt, tolerance=0)
    assert b.precision == pytest.approx((12 + 6) / (20 + 8))
    assert b.recall == pytest.approx((12 + 6) / (12 + 12))
    assert b.f == pytest.approx(2 * (18 / 28) * (18 / 24) / (18 / 28 + 18 / 24))


def test_zero_overlap_pairs_of_the_assignment_count_for_boundaries():
    # one object, one segment beside it (no overlap, 1 px gap): overlap F = 0 but the pair is
    # assigned (min(K_pred, K_gt) = 1 pair), and within a 2 px tolerance the facing columns match
    gt = np.zeros((6, 10), np.int64)
    gt[1:5, 1:4] = 1  # 4x3: boundary 10 px, its right column x=3
    pred = -np.ones_like(gt)
    pred[1:5, 5:8] = 1  # 4x3: boundary 10 px, left column x=5
    assert overlap_prf(pred, gt).f == 0.0
    b = boundary_prf(pred, gt, tolerance=2)
    # disk(2) reaches 2 px along a row, 1 px diagonally: from x=5 it reaches x=3 on the same row
    # (all 4 rows) -> 4 of pred's px near gt's boundary, and symmetrically 4 of gt's
    assert b.precision == pytest.approx(4 / 10) and b.recall == pytest.approx(4 / 10)


def _reference_overlap_and_f75(pred: np.ndarray, gt: np.ndarray) -> tuple[float, float]:
    """Overlap F and %F75 computed mask by mask (pairwise F, Hungarian on F, pixel sums)."""
    from scipy.optimize import linear_sum_assignment

    ps, gs = np.unique(pred[pred > 0]), np.unique(gt[gt > 0])
    F = np.zeros((len(ps), len(gs)))
    tp = np.zeros_like(F)
    for i, p in enumerate(ps):
        for j, g in enumerate(gs):
            a, b = pred == p, gt == g
            tp[i, j] = (a & b).sum()
            F[i, j] = 2 * tp[i, j] / (a.sum() + b.sum())
    r, c = linear_sum_assignment(-F)
    P, R = tp[r, c].sum() / (pred > 0).sum(), tp[r, c].sum() / (gt > 0).sum()
    return 2 * P * R / (P + R), float((F[r, c] > 0.75).sum() / len(gs))


def test_overlap_and_f75_match_mask_by_mask_on_fixture_frames(fixture_bags):
    from interseg_cli.io.episode import load_episode
    from interseg_cli.perception.graph import object_hypotheses
    from interseg_cli.perception.pipeline import perceive

    ep = load_episode(fixture_bags / "sim_3obj_full.mcap")
    views = [o for o in ep.observations if o.instances is not None]
    first, last = views[0], views[-1]
    cases = [
        (object_hypotheses(perceive(o)), np.asarray(o.instances).astype(np.int64)) for o in (first, last)
    ]
    gt = np.asarray(first.instances).astype(np.int64)
    merged = np.where(gt > 0, np.minimum(gt, 2), -1)  # objects 2.. merged into one segment
    cases.append((merged, gt))
    for pred, truth in cases:
        m = segmentation_metrics(pred, truth)
        ref_f, ref_f75 = _reference_overlap_and_f75(pred, truth)
        assert m["overlap_f"] == pytest.approx(ref_f, abs=1e-12)
        assert m["f75"] == pytest.approx(ref_f75, abs=1e-12)
        assert 0.0 < m["boundary_f"] <= 1.0
