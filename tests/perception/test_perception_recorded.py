"""Perception, tracking and matching on the recorded simulator episodes in fixtures/bags."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.eval.metrics import edge_accuracy
from interseg_cli.eval.retention import retention
from interseg_cli.perception.matching import match, update_scene
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.tracking import track

episode_mod = pytest.importorskip("interseg_cli.io.episode")
TABLE_Z = 0.72  # sim [sim] table_center z


@pytest.fixture(scope="module")
def motion(fixture_bags):
    path = fixture_bags / "sim_6obj_motion.mcap"
    if not path.exists():
        pytest.skip(f"{path} is absent; run `make fixtures`")
    return episode_mod.load_episode(path)


def test_recorded_plane_is_the_table(motion):
    scene = perceive(motion.observations[0])
    assert np.degrees(np.arccos(scene.plane.normal[2])) < 2.0
    assert abs(-scene.plane.offset - TABLE_Z) < 0.01


def test_tracking_keeps_the_pushed_object_matched(motion):
    kept = total = 0
    for action in motion.actions:
        before, after = motion.observation_before(action), motion.observation_after(action)
        frames = motion.frames_during(action)
        assert before is not None and after is not None and frames
        s0, s1 = perceive(before), perceive(after)
        pred = track(s0, [f.rgb for f in frames], depths=[f.depth for f in frames])
        m = match(pred, s1)
        case = retention(s0, before.instances, s1, after.instances, pred, m, action.target_object)
        total += case.total
        kept += case.kept
        # one-to-one matches are almost always between the same object
        assert case.right_share >= 0.8
        acc = edge_accuracy(s0, before.instances, dynamic=m.dynamic)
        assert acc["edges"] > 0 and 0.0 <= acc["accuracy"] <= 1.0
        updated = update_scene(s0, m, s1)
        assert sum(len(g.vertices) for g in updated.graphs) == sum(len(g.vertices) for g in s1.graphs)
    assert total >= 3
    # measured 8/8 (7/8 before the neighbour-consensus pass: a shaded face of a toppled,
    # pulled object changed appearance and landed 12 cm from its own flow's prediction)
    assert kept / total >= 0.9


def test_segment_cli_on_recordings(fixture_bags, tmp_path):
    runner = CliRunner()
    for name in ("sim_6obj_motion.mcap", "sim_ros1.bag"):
        path = fixture_bags / name
        if not path.exists():
            continue
        res = runner.invoke(app, ["segment", str(path), "--frame", "1", "--json"])
        assert res.exit_code == 0, res.output
        out = json.loads(res.stdout)
        assert out["frame"] == 1 and out["clusters"] >= 1
        assert abs(-out["plane"]["offset"] - TABLE_Z) < 0.01
    res = runner.invoke(app, ["segment", str(fixture_bags / "sim_6obj_motion.mcap"), "--frame", "999"])
    assert res.exit_code == 2 and "--frame 999" in res.stderr


def test_segment_writes_rrd(fixture_bags, tmp_path):
    pytest.importorskip("rerun")
    pytest.importorskip("interseg_cli.viz.rerun_log")
    from interseg_cli.viz import rrd_entity_paths

    out = tmp_path / "seg.rrd"
    res = CliRunner().invoke(app, ["segment", str(fixture_bags / "sim_6obj_motion.mcap"), "--rrd", str(out)])
    assert res.exit_code == 0, res.output
    paths = rrd_entity_paths(out)
    assert {"world/plane", "world/clusters"} <= paths
    assert any(p.endswith("superpixels") for p in paths)
