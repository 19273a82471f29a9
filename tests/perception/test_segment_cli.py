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
