"""`interseg segment` on a real RGB-D folder and its user errors."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from interseg_cli.cli import app

runner = CliRunner()


def test_segment_json_on_real_folder(real_rgbd):
    res = runner.invoke(app, ["segment", str(real_rgbd / "scene_02"), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert set(out) >= {"plane", "clusters", "superpixels", "edges", "objects", "timings_ms"}
    assert len(out["plane"]["normal"]) == 3 and out["plane"]["offset"] > 0
    assert out["clusters"] >= 1 and out["superpixels"] >= out["clusters"]
    assert out["objects"] >= out["clusters"]
    assert {"plane", "clusters", "superpixels", "graph", "total"} <= set(out["timings_ms"])
    assert len(out["graphs"]) == out["clusters"]


def test_segment_text_output(real_rgbd):
    res = runner.invoke(app, ["segment", str(real_rgbd / "scene_05")])
    assert res.exit_code == 0, res.output
    assert "plane: normal" in res.stdout and "clusters:" in res.stdout


def test_segment_user_errors(tmp_path, real_rgbd):
    res = runner.invoke(app, ["segment", str(tmp_path / "nope.mcap")])
    assert res.exit_code == 2 and "error: " in res.stderr and "nope.mcap" in res.stderr
    res = runner.invoke(app, ["segment", str(real_rgbd / "scene_00"), "--frame", "3"])
    assert res.exit_code == 2 and "--frame 3" in res.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[perception]\nvoxel_size = -1.0\n")
    res = runner.invoke(app, ["segment", str(real_rgbd / "scene_00"), "--config", str(bad)])
    assert res.exit_code == 2 and "perception.voxel_size" in res.stderr
    res = runner.invoke(app, ["segment", str(real_rgbd / "scene_00"), "--rrd", str(tmp_path / "x.txt")])
    assert res.exit_code == 2 and ".rrd" in res.stderr


def test_segment_writes_overlay_and_16bit_masks_that_match_the_json(real_rgbd, tmp_path):
    import cv2
    import numpy as np

    png, masks = tmp_path / "o.png", tmp_path / "m"
    res = runner.invoke(
        app, ["segment", str(real_rgbd / "scene_05"), "--json", "--png", str(png), "--masks", str(masks)]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    assert img.shape[1] == 640 and img.shape[0] >= 480
    objects = cv2.imread(str(masks / "scene_05_0000_objects.png"), cv2.IMREAD_UNCHANGED)
    clusters = cv2.imread(str(masks / "scene_05_0000_clusters.png"), cv2.IMREAD_UNCHANGED)
    assert objects.dtype == np.uint16 and objects.shape == (480, 640) and clusters.dtype == np.uint16
    assert int(objects.max()) == out["objects"] and int(clusters.max()) == out["clusters"]
    for o in out["object_list"]:
        assert int((objects == o["id"]).sum()) == o["pixels"]
        x0, y0, x1, y1 = o["bbox_px"]
        ys, xs = np.nonzero(objects == o["id"])
        assert (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) == (x0, y0, x1, y1)
        assert len(o["centroid"]) == 3 and all(
            a <= b for a, b in zip(o["bbox_3d"]["min"], o["bbox_3d"]["max"])
        )
    # every object pixel lies in a cluster, and in the cluster the JSON names
    assert ((objects > 0) <= (clusters > 0)).all()
    for o in out["object_list"]:
        assert set(np.unique(clusters[objects == o["id"]])) == {o["cluster"] + 1}
    assert sorted(out["outputs"]) == ["masks", "png"]


def test_segment_globs_folders_and_several_overlays(real_rgbd, tmp_path):
    res = runner.invoke(
        app,
        [
            "segment",
            str(real_rgbd / "scene_0[01]"),
            str(real_rgbd / "scene_05"),
            "--json",
            "--png",
            str(tmp_path / "ov.png"),
        ],
    )
    assert res.exit_code == 0, res.output
    lines = [json.loads(x) for x in res.stdout.strip().splitlines()]
    assert [x["source"].rsplit("/", 1)[-1] for x in lines] == ["scene_00", "scene_01", "scene_05"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "ov_scene_00_0000.png",
        "ov_scene_01_0000.png",
        "ov_scene_05_0000.png",
    ]
    # a folder of frame folders is every frame in it
    res = runner.invoke(app, ["segment", str(real_rgbd), "--json"])
    assert res.exit_code == 0 and len(res.stdout.strip().splitlines()) == 5


def test_segment_new_user_errors(real_rgbd, tmp_path):
    res = runner.invoke(app, ["segment", str(tmp_path / "scene_*")])
    assert res.exit_code == 2 and "scene_*: no such file or folder" in res.stderr
    res = runner.invoke(app, ["segment", str(real_rgbd / "scene_00"), "--png", str(tmp_path / "x.jpg")])
    assert res.exit_code == 2 and "--png" in res.stderr and ".png" in res.stderr
    (tmp_path / "file").write_text("x")
    res = runner.invoke(app, ["segment", str(real_rgbd / "scene_00"), "--masks", str(tmp_path / "file")])
    assert res.exit_code == 2 and "--masks" in res.stderr and "is not a directory" in res.stderr
    assert not list(tmp_path.glob("*.png"))
