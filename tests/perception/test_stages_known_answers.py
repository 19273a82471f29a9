"""Known answers of the static perception stages on inputs built by hand: plane, clusters,
superpixel neighbours and merging, graph components."""

from __future__ import annotations

import numpy as np

from interseg_cli.perception.clusters import euclidean_clusters
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.graph import graph_components
from interseg_cli.perception.plane import fit_support_plane
from interseg_cli.perception.superpixels import label_boxes, merge_small, neighbour_pairs
from interseg_cli.perception.types import SceneGraph, Vertex

CFG = PerceptionConfig()


def _table_cloud(h: int = 60, w: int = 80, z: float = 0.72, noise: float = 0.002):
    """A table top at height ``z`` (x 0.4..0.8, y -0.2..0.2) with a box 6 cm tall on it."""
    rng = np.random.default_rng(0)
    xs, ys = np.meshgrid(np.linspace(0.4, 0.8, w), np.linspace(-0.2, 0.2, h))
    zs = z + rng.normal(0, noise, (h, w))
    box = (np.abs(xs - 0.6) < 0.03) & (np.abs(ys) < 0.03)
    zs[box] = z + 0.06
    return np.stack([xs, ys, zs], axis=-1), box


def test_plane_is_the_table_top():
    pts, box = _table_cloud()
    valid = np.ones(pts.shape[:2], bool)
    camera = np.eye(4)
    camera[:3, 3] = [0.0, 0.0, 1.42]  # the head camera above the table
    plane = fit_support_plane(pts, valid, camera, CFG)
    assert plane.normal @ np.array([0.0, 0.0, 1.0]) > 0.999  # up, towards the camera
    assert abs(float(plane.signed_distance(np.array([0.6, 0.0, 0.72])))) < 0.003
    assert abs(float(plane.signed_distance(np.array([0.6, 0.0, 0.78]))) - 0.06) < 0.003


def test_two_separated_blobs_are_two_clusters():
    h, w = 40, 80
    pts = np.zeros((h, w, 3))
    xs, ys = np.meshgrid(np.linspace(0.0, 0.4, w), np.linspace(0.0, 0.2, h))
    pts[..., 0], pts[..., 1], pts[..., 2] = xs, ys, 0.05
    cand = np.zeros((h, w), bool)
    cand[5:35, 5:30] = True  # x 0.025..0.15
    cand[5:35, 50:75] = True  # x 0.25..0.38: 10 cm away
    labels = euclidean_clusters(pts, cand, CFG)
    assert labels[~cand].max() == -1
    assert len(np.unique(labels[cand])) == 2
    assert labels[20, 10] != labels[20, 60]


def test_neighbour_pairs_and_merging_of_small_segments():
    lab = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [2, 2, 2, 3]])
    pairs, border = neighbour_pairs(lab)
    got = {tuple(p): int(b) for p, b in zip(pairs.tolist(), border.tolist())}
    assert got == {(0, 1): 2, (0, 2): 2, (1, 2): 1, (1, 3): 1, (2, 3): 1}
    # segment 3 (one pixel) joins the neighbour it shares the longest border with, in its group
    merged = merge_small(lab, group=np.zeros(lab.shape, int), min_pixels=2)
    assert merged[2, 3] in (1, 2) and (merged == 3).sum() == 0
    assert (merged[:2, :2] == 0).all()


def test_label_boxes_are_the_bounding_boxes_of_each_label():
    lab = np.full((5, 6), -1)
    lab[1:3, 2:5] = 0
    lab[4, 0] = 2
    assert label_boxes(lab, 3) == [(slice(1, 3), slice(2, 5)), None, (slice(4, 5), slice(0, 1))]
    # few labels (a mask each) and many (occupancy tables) against np.nonzero, absent ones too
    rng = np.random.default_rng(0)
    for n in (3, 16, 17, 40):
        lab = np.where(rng.random((30, 40)) < 0.7, -1, rng.integers(0, n, (30, 40)))
        want = []
        for k in range(n):
            ys, xs = np.nonzero(lab == k)
            box = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1)) if len(ys) else None
            want.append(box)
        assert label_boxes(lab, n + 2) == want + [None, None]


def test_graph_components_follow_the_edges():
    def v(i: int) -> Vertex:
        return Vertex(
            id=i,
            pixels=np.array([i]),
            bbox=(0, 0, 1, 1),
            centroid=np.zeros(3),
            extent=np.zeros(3),
            hist=np.zeros(4),
        )

    g = SceneGraph(cluster=0, vertices=[v(i) for i in range(5)], edges=np.array([[0, 1], [1, 2], [3, 4]]))
    comp = graph_components(g)
    assert comp[0] == comp[1] == comp[2] and comp[3] == comp[4] and comp[0] != comp[3]
    assert sorted(set(comp.tolist())) == [0, 1]


def test_a_vertex_whose_sampled_pixels_lack_depth_still_gets_a_centroid() -> None:
    """Holes are filled for the mask, not the geometry: a superpixel may have depth on only a
    few pixels, which the evenly spaced samples can all miss; its centroid comes from those."""
    from interseg_cli.perception.config import PerceptionConfig
    from interseg_cli.perception.graph import build_graphs

    h, w = 20, 30
    rgb = np.full((h, w, 3), 128, dtype=np.uint8)
    points = np.full((h, w, 3), np.nan, dtype=np.float32)
    labels = np.full((h, w), -1, dtype=np.int32)
    sp = np.full((h, w), -1, dtype=np.int32)
    labels[2:18, 2:28] = 0
    sp[2:18, 2:15], sp[2:18, 15:28] = 0, 1
    ys, xs = np.mgrid[0:h, 0:w]
    points[2:18, 2:15] = np.dstack([xs, ys, np.zeros_like(xs)])[2:18, 2:15] * 0.01  # all with depth
    points[9, 20] = (0.5, 0.25, 0.1)  # superpixel 1: one pixel of depth among 208
    (g,) = build_graphs(rgb, points, labels, sp, PerceptionConfig())
    by_id = {v.id: v for v in g.vertices}
    np.testing.assert_allclose(by_id[1].centroid, (0.5, 0.25, 0.1), atol=1e-6)
    assert np.isfinite(by_id[0].centroid).all()
    sp2, pts2 = sp.copy(), points.copy()
    pts2[9, 20] = np.nan  # no depth at all: the centroid stays NaN
    (g2,) = build_graphs(rgb, pts2, labels, sp2, PerceptionConfig())
    assert np.isnan({v.id: v for v in g2.vertices}[1].centroid).all()
