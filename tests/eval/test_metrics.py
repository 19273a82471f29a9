"""Segmentation and graph measures on hand-built cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.eval.errors import EvalError

from interseg_cli.eval.metrics import (
    PRF, boundary_prf, boundary_tolerance, edge_accuracy, f75, overlap_prf, segmentation_metrics,
    singulation,
)
from interseg_cli.io.types import ObjectContacts
from interseg_cli.perception.types import Plane, PerceivedScene, SceneGraph, Vertex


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
        rgb=np.zeros((h, w, 3), np.uint8), points=np.zeros((h, w, 3), np.float32),
        valid=np.ones((h, w), bool), plane=Plane(np.array([0, 0, 1.0]), 0.0),
        cluster_labels=np.where(sp >= 0, 0, -1), superpixels=sp, graphs=[g],
        K=np.eye(3), base_T_camera=np.eye(4),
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
