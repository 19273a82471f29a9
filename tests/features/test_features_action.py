"""Action-conditioned features: the per-primitive block rotates with the primitive (known
answers on ray-cast scenes) and reachability filters blocked approaches."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.features.action import (
    ACTION_NAMES,
    ACTION_SIZE,
    HM_ACROSS,
    HM_ALONG,
    HandGeometry,
    Location,
    ObjectCloud,
    action_block,
    reachable,
)
from interseg_cli.features.config import FeatureConfig
from interseg_cli.features.synthetic import Box, render
from interseg_cli.features.vector import FeatureExtractor, candidate_layout

HAND = HandGeometry()


def _scene(boxes: list[Box]):
    return render(boxes, rng=np.random.default_rng(0)).scene


def _location(scene, pile: int) -> Location:
    """The vertex of cluster ``pile`` nearest the cluster's centre."""
    g = next(g for g in scene.graphs if g.cluster == pile)
    cents = np.stack([v.centroid for v in g.vertices])
    mid = np.array([np.mean(cents[:, 0]), np.mean(cents[:, 1])])
    v = int(np.argmin(np.linalg.norm(cents[:, :2] - mid, axis=1)))
    return Location(g, v, True)


def _block(scene, loc, prim) -> dict[str, float]:
    cloud = ObjectCloud.from_scene(scene)
    f = action_block(cloud, loc, prim, scene_queued=1, hand=HAND)
    assert f.shape == (ACTION_SIZE,)
    return dict(zip(ACTION_NAMES, f.tolist()))


def _hm(d: dict[str, float]) -> np.ndarray:
    return np.array([[d[f"hm_{i}_{j}"] for j in range(HM_ACROSS)] for i in range(HM_ALONG)])


@pytest.fixture(scope="module")
def neighbour_ahead():
    """Box A (pile 0) at the origin, a taller box B (pile 1) touching it at +x."""
    return _scene(
        [Box(0.0, 0.0, 0.06, 0.06, 0.05, pile=0), Box(0.065, 0.0, 0.06, 0.06, 0.09, (40, 160, 60), pile=1)]
    )


def test_neighbour_is_ahead_of_push_forward_and_behind_pull_backward(neighbour_ahead) -> None:
    loc = _location(neighbour_ahead, 0)
    fwd = _block(neighbour_ahead, loc, "push_forward")
    back = _block(neighbour_ahead, loc, "pull_backward")
    left = _block(neighbour_ahead, loc, "push_left")
    assert fwd["other_ahead"] > 0.05 and fwd["other_behind"] == 0.0
    assert back["other_behind"] > 0.05 and back["other_ahead"] == 0.0
    # sideways the 8-cm corridor only grazes B's near edge
    assert left["other_ahead"] < fwd["other_ahead"] / 3
    assert fwd["touch_cluster_ahead"] > 0 and fwd["touch_cluster_behind"] == 0
    assert back["touch_cluster_behind"] > 0 and back["touch_cluster_ahead"] == 0
    # B's near face is at x = 0.035: the first other-cluster point ahead is that far away
    cx = float(loc.graph.vertices[loc.vertex].centroid[0])
    assert fwd["other_ahead_dist"] == pytest.approx(0.035 - cx, abs=0.004)
    assert back["other_ahead_dist"] == pytest.approx(0.2)
    assert fwd["cluster_gap"] < 0.012  # touching: within the touch gap


def test_heightmap_rotates_with_the_push_direction(neighbour_ahead) -> None:
    loc = _location(neighbour_ahead, 0)
    fwd = _hm(_block(neighbour_ahead, loc, "push_forward"))
    back = _hm(_block(neighbour_ahead, loc, "pull_backward"))
    left = _hm(_block(neighbour_ahead, loc, "push_left"))
    right = _hm(_block(neighbour_ahead, loc, "push_right"))
    # reversing the direction turns the grid by 180 degrees, exactly (same points, mirrored cells)
    np.testing.assert_array_equal(back, fwd[::-1, ::-1])
    np.testing.assert_array_equal(right, left[::-1, ::-1])
    # the tall neighbour (0.09 m) lies in the rows ahead of push_forward, A's own 0.05 m behind it
    assert fwd[HM_ALONG // 2 + 1 :].max() == pytest.approx(0.09, abs=0.005)
    assert fwd[0].max() == 0.0 and fwd[: HM_ALONG // 2].max() == pytest.approx(0.05, abs=0.005)
    # for push_left (+y) the neighbour at +x is on its right: the last column holds it
    assert left[:, -1].max() == pytest.approx(0.09, abs=0.005)
    assert left[:, 0].max() < 0.06


def test_grasp_with_a_tall_object_under_a_finger_is_unreachable() -> None:
    free = _scene([Box(0.0, 0.0, 0.05, 0.05, 0.05, pile=0)])
    loc = _location(free, 0)
    ok, why = reachable(ObjectCloud.from_scene(free), loc.graph.vertices[loc.vertex].centroid, "grasp", HAND)
    assert ok and why == ""
    # a tall box where the +y finger comes down (0.077 m off the location)
    blocked = _scene(
        [Box(0.0, 0.0, 0.05, 0.05, 0.05, pile=0), Box(0.0, 0.075, 0.04, 0.04, 0.10, (40, 160, 60), pile=1)]
    )
    loc = _location(blocked, 0)
    cloud = ObjectCloud.from_scene(blocked)
    centroid = loc.graph.vertices[loc.vertex].centroid
    ok, why = reachable(cloud, centroid, "grasp", HAND)
    assert not ok and why == "approach blocked"
    # pushing forward still has a free standoff behind
    assert reachable(cloud, centroid, "push_forward", HAND) == (True, "")


def test_target_off_the_seen_table_is_unreachable() -> None:
    scene = _scene([Box(0.0, 0.0, 0.05, 0.05, 0.05, pile=0)])
    cloud = ObjectCloud.from_scene(scene)
    x1 = cloud.table_box[2]
    ok, why = reachable(cloud, np.array([x1 + 0.1, 0.0, 0.03]), "grasp", HAND)
    assert not ok and why == "target is not over the table"
    ok, why = reachable(cloud, np.array([x1 - 0.05, 0.0, 0.03]), "push_forward", HAND)
    assert not ok and why == "the push would end off the table"


def test_candidate_features_are_vertex_features_plus_the_action_block(neighbour_ahead) -> None:
    ex = FeatureExtractor(FeatureConfig())
    loc = _location(neighbour_ahead, 0)
    phi = ex.candidate_features(
        neighbour_ahead, loc, ["push_forward", "pull_backward"], scene_queued=1, hand=HAND
    )
    layout = candidate_layout(FeatureConfig())
    assert phi.shape == (2, layout.total) and layout.names[-1] == "action_v1"
    base = ex.at(neighbour_ahead, loc.graph, loc.vertex)
    np.testing.assert_array_equal(phi[0, :112], base)
    np.testing.assert_array_equal(phi[1, :112], base)
    assert not np.array_equal(phi[0, 112:], phi[1, 112:])
