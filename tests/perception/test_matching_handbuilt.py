"""Matching passes and graph update on hand-built graphs with known answers."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.matching import (
    EDGE_DYNAMIC,
    bhattacharyya,
    match,
    update_graphs,
)
from interseg_cli.perception.tracking import Prediction
from interseg_cli.perception.types import PerceivedScene, Plane, SceneGraph, Vertex

W, H = 40, 30
HISTS = {  # appearance histograms over 4 bins; "b2" is face "b" re-lit after toppling
    "a": np.array([0.7, 0.3, 0.0, 0.0]),
    "b": np.array([0.15, 0.35, 0.5, 0.0]),
    "b2": np.array([0.55, 0.1, 0.1, 0.25]),
    "c": np.array([0.0, 0.0, 0.0, 1.0]),
}


def vertex(i: int, x0: int, centroid, hist: str, cluster: int = 0) -> Vertex:
    ys, xs = np.mgrid[0:4, x0 : x0 + 4]
    return Vertex(
        i,
        (ys * W + xs).ravel(),
        (x0, 0, x0 + 4, 4),
        np.asarray(centroid, float),
        np.full(3, 0.02),
        HISTS[hist],
        cluster,
    )


def scene(graphs: list[SceneGraph]) -> PerceivedScene:
    return PerceivedScene(
        rgb=np.zeros((H, W, 3), np.uint8),
        points=np.full((H, W, 3), np.nan, np.float32),
        valid=np.zeros((H, W), bool),
        plane=Plane(np.array([0.0, 0, 1]), -0.72),
        cluster_labels=np.full((H, W), -1, np.int32),
        superpixels=np.full((H, W), -1, np.int32),
        graphs=graphs,
        K=np.array([[500.0, 0, 20], [0, 500, 15], [0, 0, 1]]),
        base_T_camera=np.eye(4),
    )


def prediction(old: PerceivedScene, centroids) -> Prediction:
    keys = [(gi, vi) for gi, g in enumerate(old.graphs) for vi in range(len(g.vertices))]
    verts = [old.graphs[g].vertices[v] for g, v in keys]
    return Prediction(
        old,
        keys,
        np.zeros((len(keys), 2)),
        [v.pixels for v in verts],
        np.asarray(centroids, float),
        np.stack([v.hist for v in verts]),
    )


def pushed_object() -> tuple[PerceivedScene, PerceivedScene, Prediction]:
    """Object {0: 'a', 1: 'b'} pushed 15 cm along +x; the tracker moved vertex 0 with it but
    vertex 1 (occluded by the hand) stayed behind and looks different now (re-lit: 'b2').
    Vertex 2 ('c') is another object, still."""
    old = scene(
        [
            SceneGraph(
                0,
                [
                    vertex(0, 0, [0.5, 0, 0.75], "a"),
                    vertex(1, 4, [0.5, 0.03, 0.75], "b"),
                    vertex(2, 8, [0.5, 0.06, 0.75], "c"),
                ],
                np.array([[0, 1], [1, 2]]),
            )
        ]
    )
    new = scene(
        [
            SceneGraph(
                0,
                [vertex(0, 20, [0.65, 0, 0.75], "a"), vertex(1, 24, [0.65, 0.03, 0.75], "b2")],
                np.array([[0, 1]]),
            ),
            SceneGraph(1, [vertex(0, 8, [0.5, 0.06, 0.75], "c", 1)]),
        ]
    )
    pred = prediction(old, [[0.65, 0, 0.75], [0.5, 0.03, 0.75], [0.5, 0.06, 0.75]])
    return old, new, pred


def test_neighbour_consensus_recovers_the_vertex_the_tracker_left_behind():
    old, new, pred = pushed_object()
    cfg = PerceptionConfig()
    d = bhattacharyya(HISTS["b"][None], HISTS["b2"][None])[0, 0]
    assert cfg.match_recover_bhattacharyya < d < cfg.match_bhattacharyya_max  # the premise
    # alone, the 15 cm left behind is beyond the main gate and the re-lit face fails the
    # recovery pass's stricter appearance gate
    off = replace(PerceptionConfig(), match_neighbour_consensus=False, match_merged=False)
    assert (0, 1) not in match(pred, new, off).mapping
    m = match(pred, new, replace(PerceptionConfig(), match_merged=False))
    assert m.mapping == {(0, 0): (0, 0), (0, 1): (0, 1), (0, 2): (1, 0)}
    # the pushed object's internal edge stays rigid, the edge to the still object is dynamic
    assert m.edge_state[0][0] != EDGE_DYNAMIC and m.edge_state[0][1] == EDGE_DYNAMIC
    updated = update_graphs(old, m, new)
    assert sorted(len(g.vertices) for g in updated) == [1, 2]


def test_consensus_does_not_pull_a_distinct_vertex_onto_the_moved_object():
    _, new, pred = pushed_object()
    m = match(pred, new)
    # vertex 2 ('c') has a matched neighbour that moved, but its own match stays where it is
    assert m.mapping[(0, 2)] == (1, 0)


def test_update_joins_faces_of_one_old_body_that_touch_after_resegmentation():
    # one object, three faces in a chain 0-1-2; after a rotation faces 0 and 2 touch directly
    # and 1 is hidden: the observed edge (0, 2) joins two vertices of one old rigid body
    old = scene(
        [
            SceneGraph(
                0,
                [
                    vertex(0, 0, [0.5, 0, 0.75], "a"),
                    vertex(1, 4, [0.5, 0.03, 0.75], "b"),
                    vertex(2, 8, [0.5, 0.06, 0.75], "c"),
                ],
                np.array([[0, 1], [1, 2]]),
            )
        ]
    )
    new = scene(
        [
            SceneGraph(
                0,
                [vertex(0, 0, [0.5, 0, 0.75], "a"), vertex(1, 8, [0.5, 0.03, 0.75], "c")],
                np.array([[0, 1]]),
            )
        ]
    )
    pred = prediction(old, [[0.5, 0, 0.75], [0.5, 0.03, 0.75], [0.5, 0.03, 0.75]])
    m = match(pred, new, replace(PerceptionConfig(), match_merged=False))
    assert m.mapping == {(0, 0): (0, 0), (0, 2): (0, 1)} and (0, 1) in m.disappeared
    updated = update_graphs(old, m, new)
    assert len(updated) == 1 and updated[0].edges.tolist() == [[0, 1]]


def test_update_keeps_two_old_objects_apart_when_they_come_to_touch():
    old = scene(
        [
            SceneGraph(0, [vertex(0, 0, [0.5, 0, 0.75], "a")]),
            SceneGraph(1, [vertex(0, 8, [0.5, 0.1, 0.75], "c", 1)]),
        ]
    )
    new = scene(
        [
            SceneGraph(
                0,
                [vertex(0, 0, [0.5, 0, 0.75], "a"), vertex(1, 4, [0.5, 0.04, 0.75], "c")],
                np.array([[0, 1]]),
            )
        ]
    )
    pred = prediction(old, [[0.5, 0, 0.75], [0.5, 0.04, 0.75]])
    m = match(pred, new)
    assert m.mapping == {(0, 0): (0, 0), (1, 0): (0, 1)}
    assert sorted(len(g.vertices) for g in update_graphs(old, m, new)) == [1, 1]
