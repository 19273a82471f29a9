"""Static perception on simulator views against their ground truth (MuJoCo SimRobot)."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.eval.metrics import edge_accuracy, segmentation_metrics
from interseg_cli.perception.graph import object_hypotheses
from interseg_cli.perception.pipeline import perceive

sim_robot = pytest.importorskip("interseg_cli.robot.sim_robot")


@pytest.fixture(scope="module", params=[0, 1, 2])
def view(request):
    robot = sim_robot.SimRobot(request.param, objects=(3, 8), noise=True)
    try:
        obs = robot.observe(bumblebee=False)
        table_z = float(robot.config.table_center[2])
    finally:
        robot.close()
    return obs, perceive(obs), table_z


def test_plane_is_the_table(view):
    _, scene, table_z = view
    angle = np.degrees(np.arccos(np.clip(scene.plane.normal @ [0, 0, 1], -1, 1)))
    assert angle < 2.0
    assert abs(-scene.plane.offset - table_z) < 0.01  # plane z = table top height


def test_clusters_cover_their_objects(view):
    obs, scene, _ = view
    gt = obs.instances.astype(np.int64)
    height = scene.plane.signed_distance(np.nan_to_num(scene.points))
    cl = scene.cluster_labels
    for oid in np.unique(gt[gt > 0]):
        part = (gt == oid) & scene.valid & (height > 0.02)
        if part.sum() < 200:  # mostly hidden or flat: nothing to cover
            continue
        assert (cl[part] >= 0).mean() > 0.9, f"object {oid}"
    assert (gt[cl >= 0] > 0).mean() > 0.9  # clusters hold object pixels, not table


def test_graph_edges_against_ground_truth(view):
    obs, scene, _ = view
    acc = edge_accuracy(scene, obs.instances)
    assert acc["edges"] == acc["true_rigid"] + acc["true_dynamic"]
    # a static graph predicts every edge rigid: its rigid precision is the within-object share
    if acc["edges"]:
        assert acc["rigid_recall"] == 1.0 and acc["dynamic_recall"] == (0.0 if acc["true_dynamic"] else 1.0)
        assert acc["rigid_precision"] == pytest.approx(acc["true_rigid"] / acc["edges"])
    m = segmentation_metrics(object_hypotheses(scene), obs.instances)
    assert 0.0 <= m["overlap_f"] <= 1.0 and m["overlap_p"] > 0.5
