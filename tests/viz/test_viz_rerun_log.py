"""RerunLog: write every kind of entity, verify with the shipped rerun CLI, read back."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from interseg_cli.io.types import PRIMITIVES, PointCloud
from interseg_cli.viz.errors import VizError
from interseg_cli.viz.rerun_log import RerunLog
from interseg_cli.viz.rrd import rrd_column, rrd_entity_paths, rrd_entity_timelines, verify_rrd

EXPECTED = {
    "world",
    "world/camera/xtion",
    "world/camera/xtion/image",
    "world/camera/xtion/image/rgb",
    "world/camera/xtion/image/depth",
    "world/camera/xtion/image/ground_truth",
    "world/camera/xtion/image/clusters",
    "world/camera/xtion/image/superpixels",
    "world/camera/xtion/image/hypotheses",
    "world/camera/xtion/image/graph/nodes",
    "world/camera/xtion/image/graph/edges",
    "world/camera/xtion/image/action",
    "world/camera/bumblebee",
    "world/camera/bumblebee/image",
    "world/camera/bumblebee/image/rgb",
    "world/points",
    "world/clusters",
    "world/graph/nodes",
    "world/graph/edges",
    "world/plane",
    "world/plane/normal",
    "world/action",
    "world/action/vertex",
    "world/ground_truth/objects",
    "world/ground_truth/contacts",
    "plots/probabilities/grasp",
    "plots/probabilities/push_left",
    "plots/reward/observed",
    "plots/weights/norm_grasp",
    "plots/scene/dynamic_edges",
    "log",
}


def _write_everything(path: Path, observation, scene) -> None:
    probs = dict(zip(PRIMITIVES, [0.1, 0.2, 0.3, 0.15, 0.25], strict=True))
    with RerunLog(path, recording_id="test-run") as log:
        for frame in range(2):
            obs = replace(observation, index=frame, stamp_ns=observation.stamp_ns + frame * 100_000_000)
            log.log_observation(obs)
            log.log_scene(scene, dynamic_edges={0: np.array([[1, 2]])})
            log.log_segmentation("hypotheses", scene.cluster_labels)
            log.log_decision(
                frame,
                graph_index=0,
                vertex_pos=1,
                vertex_centroid=scene.graphs[0].vertices[1].centroid,
                primitive="push_left" if frame else "grasp",
                direction=np.array([0.0, 1.0, 0.0]) if frame else None,
                probabilities=probs,
            )
            log.log_scalars("reward", {"observed": 0.5 * frame})
            log.log_scalars("weights", {"norm_grasp": 1.0 + frame})
            log.log_text(f"frame {frame} done", level="DEBUG")


def test_every_method_writes_a_verified_rrd(tmp_path: Path, observation, scene) -> None:
    path = tmp_path / "run.rrd"
    _write_everything(path, observation, scene)
    verify_rrd(path)
    paths = rrd_entity_paths(path)
    assert EXPECTED <= paths, sorted(EXPECTED - paths)
    timelines = rrd_entity_timelines(path)
    assert {"frame", "stamp"} <= timelines["world/camera/xtion/image/rgb"]
    assert "step" in timelines["plots/probabilities/grasp"]
    assert "log_time" not in timelines["world/points"]  # wall clock off: content = inputs only
    assert timelines["world"] == set()  # static view coordinates
    assert [tmp for tmp in tmp_path.iterdir() if tmp.name != "run.rrd"] == []


def test_logged_values_read_back(tmp_path: Path, observation, scene) -> None:
    path = tmp_path / "run.rrd"
    _write_everything(path, observation, scene)
    probs = rrd_column(path, "plots/probabilities/push_left", "Scalars:scalars")
    assert [float(p[0]) for p in probs] == pytest.approx([0.15, 0.15])
    # Points are in the base frame: the table lies at z = 0, box tops at z = 0.1.
    pts = rrd_column(path, "world/points", "Points3D:positions")[0]
    z = np.asarray(pts.tolist(), dtype=float)[:, 2]
    assert np.allclose(np.unique(np.round(z, 4)), [0.0, 0.1], atol=1e-4)
    T = rrd_column(path, "world/camera/xtion", "Transform3D:translation")[0]
    assert np.allclose(np.asarray(T.tolist(), dtype=float).reshape(3), observation.base_T_camera[:3, 3])
    # Grasp arrow ends at the vertex from above; push arrow starts at the vertex along +y.
    vec = rrd_column(path, "world/action", "Arrows3D:vectors")
    assert np.allclose(np.asarray(vec[0].tolist(), dtype=float), [[0, 0, -0.1]])
    assert np.allclose(np.asarray(vec[1].tolist(), dtype=float), [[0, 0.1, 0]])
    # One dynamic (red) edge out of three in the image graph.
    colors = np.asarray(
        rrd_column(path, "world/camera/xtion/image/graph/edges", "LineStrips2D:colors")[0].tolist()
    )
    assert len(colors) == 3 and len(set(colors.tolist())) == 2


def test_points_from_a_cloud_in_the_camera_frame(tmp_path: Path, observation) -> None:
    """An organised cloud in the optical frame is moved to the base frame like the depth is."""
    from interseg_cli.io.geometry import unproject_depth

    xyz = unproject_depth(observation.depth, observation.camera_info.K)
    obs = replace(observation, cloud=PointCloud(observation.stamp_ns, "xtion_rgb_optical_frame", xyz))
    path = tmp_path / "cloud.rrd"
    with RerunLog(path, points_stride=1, jpeg_quality=None) as log:
        log.log_observation(obs)
    pts = np.asarray(rrd_column(path, "world/points", "Points3D:positions")[0].tolist(), dtype=float)
    assert len(pts) == int(np.isfinite(observation.depth).sum())
    assert pts[:, 2].min() == pytest.approx(0.0, abs=1e-5)


def test_a_view_without_depth_logs_the_cloud(tmp_path: Path, observation) -> None:
    from interseg_cli.io.geometry import transform_points, unproject_depth

    xyz = transform_points(
        observation.base_T_camera, unproject_depth(observation.depth, observation.camera_info.K)
    )
    obs = replace(observation, depth=None, cloud=PointCloud(observation.stamp_ns, "base_link", xyz))
    path = tmp_path / "nodepth.rrd"
    with RerunLog(path, points_stride=2) as log:
        log.log_observation(obs)
    verify_rrd(path)
    assert "world/camera/xtion/image/depth" not in rrd_entity_paths(path)
    pts = np.asarray(rrd_column(path, "world/points", "Points3D:positions")[0].tolist(), dtype=float)
    assert len(pts) == int(np.isfinite(xyz[::2, ::2]).all(axis=2).sum())
    assert set(np.round(pts[:, 2], 4)) == {0.0, 0.1}


def test_minimal_observation_has_no_optional_entities(tmp_path: Path, observation) -> None:
    obs = replace(
        observation, bumblebee=None, bumblebee_info=None, base_T_bumblebee=None, instances=None, contacts=None
    )
    path = tmp_path / "min.rrd"
    with RerunLog(path) as log:
        log.log_observation(obs)
    verify_rrd(path)
    paths = rrd_entity_paths(path)
    assert "world/camera/xtion/image/rgb" in paths
    assert not any("bumblebee" in p or "ground_truth" in p for p in paths)


def test_failure_inside_the_block_leaves_no_file(tmp_path: Path, observation) -> None:
    path = tmp_path / "out" / "fail.rrd"
    with pytest.raises(RuntimeError, match="boom"):
        with RerunLog(path) as log:
            log.log_observation(observation)
            raise RuntimeError("boom")
    assert list(path.parent.iterdir()) == []


def test_user_errors_name_the_problem(tmp_path: Path, observation, scene) -> None:
    with pytest.raises(VizError, match=r"must end in \.rrd"):
        RerunLog(tmp_path / "x.txt")
    with RerunLog(tmp_path / "e.rrd") as log:
        with pytest.raises(VizError, match="unknown primitive 'jump'"):
            log.log_decision(
                0,
                graph_index=0,
                vertex_pos=0,
                vertex_centroid=np.zeros(3),
                primitive="jump",
                direction=None,
                probabilities={},
            )
        with pytest.raises(VizError, match="probability of grasp is 1.5"):
            log.log_decision(
                0,
                graph_index=0,
                vertex_pos=0,
                vertex_centroid=np.zeros(3),
                primitive="grasp",
                direction=None,
                probabilities={"grasp": 1.5},
            )
        with pytest.raises(VizError, match="direction must be a non-zero"):
            log.log_decision(
                0,
                graph_index=0,
                vertex_pos=0,
                vertex_centroid=np.zeros(3),
                primitive="push_left",
                direction=np.zeros(3),
                probabilities={},
            )
        with pytest.raises(VizError, match="level 'LOUD'"):
            log.log_text("x", level="LOUD")
        with pytest.raises(VizError, match="scalar key under 'reward' 'a b'"):
            log.log_scalars("reward", {"a b": 1.0})
        with pytest.raises(VizError, match="is not a number"):
            log.log_scalars("reward", {"r": "high"})  # type: ignore[dict-item]
        with pytest.raises(VizError, match=r"labels must lie in -1\.\."):
            log.log_segmentation("hypotheses", np.full((4, 4), -2))
        with pytest.raises(VizError, match="dynamic_edges\\[1\\]: \\[\\(0, 5\\)\\] are not edges"):
            log.log_scene(scene, dynamic_edges={1: np.array([[0, 5]])})
        with pytest.raises(VizError, match="sizes differ"):
            log.log_observation(replace(observation, depth=observation.depth[:10]))
    with pytest.raises(VizError, match="already closed"):
        log.log_text("late")


def test_a_scene_without_objects_logs_empty_graphs(tmp_path: Path, scene) -> None:
    """All objects gone (grasped into the bin): empty graphs and label images still log."""
    empty = replace(
        scene,
        graphs=[],
        cluster_labels=np.full_like(scene.cluster_labels, -1),
        superpixels=np.full_like(scene.superpixels, -1),
    )
    path = tmp_path / "empty.rrd"
    with RerunLog(path) as log:
        log.set_frame(0, 0)
        log.log_scene(empty)
    verify_rrd(path)
    assert rrd_column(path, "plots/scene/vertices", "Scalars:scalars")[0].tolist() == [0.0]
    assert "world/graph/edges" in rrd_entity_paths(path)


def test_the_viewer_layout_is_stored_unless_disabled(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    with RerunLog(tmp_path / "bp.rrd", recording_id="r1") as log:
        log.log_text("x")
    with RerunLog(tmp_path / "plain.rrd", recording_id="r2", blueprint=False) as log:
        log.log_text("x")
    with_bp, without = RrdReader(tmp_path / "bp.rrd"), RrdReader(tmp_path / "plain.rrd")
    assert [r.recording_id for r in with_bp.recordings()] == ["r1"]
    assert len(with_bp.blueprints()) == 1 and without.blueprints() == []
    verify_rrd(tmp_path / "bp.rrd")
