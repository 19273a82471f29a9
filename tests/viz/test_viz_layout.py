"""Drawing geometry: graph nodes/edges, dynamic-edge masks, plane patch, projection."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.perception.types import Plane
from interseg_cli.viz.errors import VizError
from interseg_cli.viz.layout import dynamic_edge_masks, graph_drawing, plane_patch, project_to_image


def test_nodes_sit_at_superpixel_centroids(scene) -> None:
    d = graph_drawing(scene)
    # superpixel 0 covers rows 8..19, cols 6..15 -> centre (10.5, 13.5)
    assert d.nodes_px[0] == pytest.approx([10.5, 13.5])
    assert d.node_labels == ["g0/v0", "g0/v1", "g0/v2", "g1/v0", "g1/v1"]
    assert d.node_cluster.tolist() == [0, 0, 0, 1, 1]
    assert d.edges_px.shape == (3, 2, 2) and d.edges_xyz.shape == (3, 2, 3)
    assert not d.edge_dynamic.any()
    # box tops at 0.1 m in the base frame
    assert np.allclose(d.nodes_xyz[:, 2], 0.1, atol=1e-5)


def test_dynamic_edges_in_every_accepted_form(scene) -> None:
    by_pairs = dynamic_edge_masks(scene, {0: np.array([[2, 1]])})
    by_mask = dynamic_edge_masks(scene, [np.array([False, True]), None])
    assert [m.tolist() for m in by_pairs] == [[False, True], [False]]
    assert [m.tolist() for m in by_mask] == [m.tolist() for m in by_pairs]
    assert graph_drawing(scene, {0: np.array([[1, 2]])}).edge_dynamic.tolist() == [False, True, False]


def test_dynamic_edge_errors(scene) -> None:
    with pytest.raises(VizError, match="sequence of 1 entries for 2 graphs"):
        dynamic_edge_masks(scene, [None])
    with pytest.raises(VizError, match="graph index 7 outside 0..1"):
        dynamic_edge_masks(scene, {7: np.array([[0, 1]])})
    with pytest.raises(VizError, match=r"bool mask of shape \(3,\), graph has 2 edges"):
        dynamic_edge_masks(scene, {0: np.array([True, False, True])})


def test_plane_patch_lies_on_the_plane_under_the_points(scene) -> None:
    corners = plane_patch(scene.plane, scene.points, scene.valid)
    assert np.allclose(corners[:, 2], 0.0)
    lo, hi = corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)
    pts = scene.points[scene.valid]
    assert (lo <= np.percentile(pts[:, :2], 5, axis=0)).all()
    assert (hi >= np.percentile(pts[:, :2], 95, axis=0)).all()
    tilted = plane_patch(Plane(np.array([0.0, 0.6, 0.8]), -0.2), scene.points)
    assert np.allclose(tilted @ np.array([0.0, 0.6, 0.8]) - 0.2, 0.0)
    with pytest.raises(VizError, match="is not a direction"):
        plane_patch(Plane(np.zeros(3), 0.0), scene.points)


def test_projection_inverts_the_unprojection(scene) -> None:
    uv, front = project_to_image(scene.points[20:22, 30:33].reshape(-1, 3), scene.K, scene.base_T_camera)
    assert front.all()
    expect = np.array([[u, v] for v in (20, 21) for u in (30, 31, 32)], dtype=float)
    assert uv == pytest.approx(expect, abs=1e-3)
    behind, front = project_to_image(np.array([[0.0, 0.0, 2.0]]), scene.K, scene.base_T_camera)
    assert not front[0] and np.isnan(behind).all()
