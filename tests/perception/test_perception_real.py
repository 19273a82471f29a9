"""Static perception on the real RGB-D frames of ../shared/real-rgbd (no ground truth)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from interseg_cli.io.errors import RecordingError
from interseg_cli.perception.graph import object_hypotheses
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.realrgbd import load_rgbd_folder


def eye_counts(readme: str) -> dict[str, int]:
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"\|\s*(scene_\d+)\s*\|\s*(\d+)\s*\|", readme)}


def test_every_real_frame_finds_the_table_and_sane_clusters(real_rgbd):
    counts = eye_counts((real_rgbd / "README.md").read_text())
    assert counts, "README lists no eye counts"
    for name, eye in sorted(counts.items()):
        obs = load_rgbd_folder(real_rgbd / name)
        assert obs.rgb.shape == (480, 640, 3) and obs.depth.dtype == np.float32
        scene = perceive(obs)
        n = scene.plane.normal
        # no TF: the base is the camera frame; the table normal points to the camera (-z side)
        assert np.isclose(np.linalg.norm(n), 1.0) and n[2] < -0.5, name
        assert scene.plane.offset > 0.2, name  # camera well above the table
        # a big share of valid pixels lie on the table plane
        d = np.abs(scene.plane.signed_distance(scene.points[scene.valid]))
        assert (d < 0.015).mean() > 0.2, name
        k = len(scene.graphs)
        # touching objects merge into one cluster, so fewer clusters than objects is fine
        assert 1 <= k <= eye + 1, f"{name}: {k} clusters for {eye} objects"
        assert all(len(g.vertices) >= 1 for g in scene.graphs)
        # no cluster outside the table: each one's points stand on the table region
        assert scene.table is not None
        for c in (g.cluster for g in scene.graphs):
            p = scene.points[(scene.cluster_labels == c) & scene.valid]
            assert scene.table.contains(p).mean() > 0.9, f"{name}: cluster {c} off the table"


# hypotheses counted by eye (README); scenes where every object stands apart from the others
# must match within one; scenes with touching pairs (02, 03) merge or split a few
APART = ("scene_00", "scene_01", "scene_05")


def test_object_hypotheses_match_the_eye_counts(real_rgbd):
    counts = eye_counts((real_rgbd / "README.md").read_text())
    for name in APART:
        scene = perceive(load_rgbd_folder(real_rgbd / name))
        n = int(object_hypotheses(scene).max(initial=0))
        assert abs(n - counts[name]) <= 1, f"{name}: {n} hypotheses, {counts[name]} by eye"
    for name in sorted(set(counts) - set(APART)):
        n = int(object_hypotheses(perceive(load_rgbd_folder(real_rgbd / name))).max(initial=0))
        assert counts[name] - 3 <= n <= counts[name] + 4, f"{name}: {n} hypotheses, {counts[name]} by eye"


def test_loader_errors_name_the_file(tmp_path, real_rgbd):
    with pytest.raises(RecordingError, match="missing rgb.png"):
        load_rgbd_folder(tmp_path)
    src = real_rgbd / "scene_00"
    for n in ("rgb.png", "depth.png"):
        (tmp_path / n).write_bytes((src / n).read_bytes())
    (tmp_path / "camera.json").write_text('{"fx": 1}')
    with pytest.raises(RecordingError, match="camera.json.*fy"):
        load_rgbd_folder(tmp_path)
    (tmp_path / "camera.json").write_text("{not json")
    with pytest.raises(RecordingError, match="not valid JSON"):
        load_rgbd_folder(tmp_path)
    (tmp_path / "camera.json").write_text((src / "camera.json").read_text())
    (tmp_path / "depth.png").write_bytes(b"garbage")
    with pytest.raises(RecordingError, match="depth.png"):
        load_rgbd_folder(tmp_path)


def test_numpy_geometry_matches_open3d_on_real_frames(real_rgbd):
    """The default numpy RANSAC + voxel DBSCAN against open3d's segment_plane + cluster_dbscan
    (the reference): the same table plane and the same clusters on every real frame."""
    pytest.importorskip("open3d")
    from dataclasses import replace

    from interseg_cli.perception.config import PerceptionConfig

    counts = eye_counts((real_rgbd / "README.md").read_text())
    for name in sorted(counts):
        obs = load_rgbd_folder(real_rgbd / name)
        ours = perceive(obs, PerceptionConfig())
        ref = perceive(obs, replace(PerceptionConfig(), geometry_backend="open3d"))
        angle = np.degrees(np.arccos(np.clip(abs(ours.plane.normal @ ref.plane.normal), -1, 1)))
        # open3d's RANSAC draws differ from ours (and between its threads): planes agree within
        # a degree or two and the RANSAC inlier band
        assert angle < 2.0 and abs(ours.plane.offset - ref.plane.offset) < 0.012, (name, angle)
        assert len(ours.graphs) == len(ref.graphs), name
        a, b = ours.cluster_labels >= 0, ref.cluster_labels >= 0
        assert (a & b).sum() / max((a | b).sum(), 1) > 0.93, name  # clustered pixels agree
