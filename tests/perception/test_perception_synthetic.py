"""Static perception on ray-cast synthetic scenes with exact answers (table z = 0)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from interseg_cli.errors import ConfigError
from interseg_cli.jobs.pipeline import load_pipeline
from interseg_cli.perception import synthetic as sy
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.errors import PerceptionError
from interseg_cli.perception.graph import object_hypotheses
from interseg_cli.perception.pipeline import perceive, project_masks_to_camera
from interseg_cli.perception.superpixels import merge_small


@pytest.fixture(scope="module")
def demo():
    obs = sy.observation(sy.demo_boxes(), np.random.default_rng(0))
    return obs, perceive(obs)


def test_plane_is_the_table_within_1cm_2deg(demo):
    _, scene = demo
    angle = np.degrees(np.arccos(np.clip(scene.plane.normal @ [0, 0, 1], -1, 1)))
    assert angle < 2.0
    assert abs(scene.plane.offset) < 0.01  # table top is z = 0


def test_clusters_cover_the_objects(demo):
    obs, scene = demo
    gt = obs.instances
    cl = scene.cluster_labels
    # touching boxes share a cluster, separate ones do not: 5 boxes -> 3 groups
    assert len(scene.graphs) == 3
    for oid in range(1, 6):
        obj = gt == oid
        above = obj & (scene.plane.signed_distance(np.nan_to_num(scene.points)) > 0.02)
        covered = (cl[above] >= 0).mean()
        assert covered > 0.95, f"object {oid}: {covered:.2f} of its pixels clustered"
        # one cluster per object
        assert len(np.unique(cl[obj & (cl >= 0)])) == 1
    assert (gt[cl >= 0] > 0).mean() > 0.98  # clusters are (almost) only object pixels


def test_superpixels_inside_clusters_and_graph_consistent(demo):
    _, scene = demo
    sp = scene.superpixels
    assert ((sp >= 0) == (scene.cluster_labels >= 0)).all()
    ids = set()
    for g in scene.graphs:
        n = len(g.vertices)
        assert n >= 1
        A = g.adjacency()
        assert (A == A.T).all() and np.trace(A) == 0
        if len(g.edges):
            assert (g.edges[:, 0] < g.edges[:, 1]).all()
            assert g.spectral_norm() >= 1.0
        for v in g.vertices:
            assert np.isclose(v.hist.sum(), 1.0)
            assert (scene.cluster_labels.ravel()[v.pixels] == g.cluster).all()
            assert (sp.ravel()[v.pixels] == v.id).all()
            ids.add(v.id)
        assert 0 <= g.max_degree_vertex() < n
    assert ids == set(np.unique(sp[sp >= 0]).tolist())


def test_object_hypotheses_labels_start_at_one(demo):
    _, scene = demo
    lab = object_hypotheses(scene)
    assert lab.shape == scene.superpixels.shape
    assert lab.min() == -1 and lab[lab != -1].min() == 1
    assert ((lab > 0) == (scene.superpixels >= 0)).all()
    assert np.array_equal(object_hypotheses(scene), lab)


def test_perceive_is_deterministic(demo):
    obs, scene = demo
    again = perceive(obs)
    assert np.array_equal(again.superpixels, scene.superpixels)
    assert np.allclose(again.plane.normal, scene.plane.normal)


def test_project_masks_into_the_same_camera_reproduces_clusters(demo):
    obs, scene = demo
    lab = project_masks_to_camera(scene, obs.camera_info, obs.base_T_camera)
    # mask pixels without geometry (depth holes and artefacts filled for the mask) project nowhere
    inside = (scene.cluster_labels >= 0) & scene.valid
    assert (lab[inside] == scene.cluster_labels[inside]).mean() > 0.99


def test_project_masks_into_a_second_camera(demo):
    obs, scene = demo
    info, _ = sy.default_camera(320, 240)
    other = sy.look_at((0.15, -0.45, 0.6), (0.0, 0.0, 0.0))
    lab = project_masks_to_camera(scene, info, other)
    _, _, inst = sy.render(sy.demo_boxes(), info, other, np.random.default_rng(1))
    # each projected cluster lands on the boxes it contains in the second view
    hit = lab >= 0
    assert hit.sum() > 500
    assert (inst[hit] > 0).mean() > 0.85  # silhouette pixels of the 3x3 hole filling


def test_points_from_point_cloud_when_depth_absent(demo):
    from interseg_cli.io.geometry import unproject_depth
    from interseg_cli.io.types import PointCloud

    obs, scene = demo
    cloud = PointCloud(0, "camera", unproject_depth(obs.depth, obs.camera_info.K))
    obs2 = dataclasses.replace(obs, depth=None, cloud=cloud)
    s2 = perceive(obs2)
    assert np.array_equal(s2.cluster_labels, scene.cluster_labels)


def test_no_depth_is_a_perception_error(demo):
    obs, _ = demo
    bad = dataclasses.replace(obs, depth=np.full_like(obs.depth, np.nan))
    with pytest.raises(PerceptionError, match="valid depth points"):
        perceive(bad)
    with pytest.raises(PerceptionError, match="neither a depth image"):
        perceive(dataclasses.replace(obs, depth=None, cloud=None))


def test_wrong_tf_raises_a_clear_error():
    obs = sy.observation([], np.random.default_rng(2))  # only the table: no other plane
    flipped = obs.base_T_camera.copy()
    flipped[:3, :3] = flipped[:3, :3] @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    with pytest.raises(PerceptionError, match="base z axis"):
        perceive(dataclasses.replace(obs, base_T_camera=flipped))


def test_empty_table_gives_no_graph():
    obs = sy.observation([], np.random.default_rng(3))
    scene = perceive(obs)
    assert scene.graphs == [] and (scene.superpixels == -1).all()
    assert (object_hypotheses(scene) == -1).all()


def test_merge_small_joins_tiny_segment_to_its_longest_border():
    lab = np.array([[0, 0, 0, 1, 1], [0, 2, 0, 1, 1], [0, 0, 0, 1, 1]])
    grp = np.zeros_like(lab)
    out = merge_small(lab, grp, min_pixels=2)
    assert out[1, 1] == 0 and (out[:, 3:] == 1).all()
    # a tiny segment in another cluster is never merged across
    grp2 = grp.copy()
    grp2[1, 1] = 5
    assert merge_small(lab, grp2, min_pixels=2)[1, 1] == 2


def test_config_validation_names_the_key(tmp_path):
    with pytest.raises(ConfigError, match="perception.voxel_size"):
        PerceptionConfig(voxel_size=0.0)
    p = tmp_path / "x.toml"
    p.write_text("[perception]\nvoxel_sise = 0.01\n")
    with pytest.raises(ConfigError, match="voxel_sise"):
        load_pipeline(p).perception
    p.write_text("[perception]\ndbscan_eps = 'big'\n")
    with pytest.raises(ConfigError, match="perception.dbscan_eps"):
        load_pipeline(p).perception
    assert load_pipeline().perception == PerceptionConfig()
