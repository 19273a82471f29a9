"""``interseg inspect``: JSON contract, human tables, synchronisation problems."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from io_fakes import camera_tf, observation
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.io.types import ActionEvent, Image
from interseg_cli.io.writer import RecordingWriter, depth_to_mm

MS = 1_000_000


def _episode(path: Path, n: int = 3, depth_offset_ms: int = 0) -> None:
    rng = np.random.default_rng(2)
    with RecordingWriter(path) as w:
        for i in range(n):
            o = observation(rng, (i + 1) * 100 * MS)
            w.write_tf([camera_tf(o.stamp_ns)])
            if depth_offset_ms:
                w.write_image("/camera/rgb/image_raw", Image(o.stamp_ns, "cam", "rgb8", o.rgb))
                w.write_image(
                    "/camera/depth_registered/image_raw",
                    Image(o.stamp_ns + depth_offset_ms * MS, "cam", "16UC1", depth_to_mm(o.depth)),
                )
                w.write_camera_info("/camera/rgb/camera_info", o.camera_info)
            else:
                w.write_observation(o)
        w.write_action(
            ActionEvent(150 * MS, 180 * MS, "base_link", "grasp", np.zeros(3), 0.0, "expert", 0, 0)
        )


def test_json_contract_on_our_own_recording(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    _episode(path)
    res = CliRunner().invoke(app, ["inspect", str(path), "--json"])
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout)
    assert list(rep) == ["format", "duration_s", "topics", "roles", "problems"]
    assert rep["format"] == "mcap" and rep["duration_s"] == 0.2
    topics = {t["name"]: (t["type"], t["count"]) for t in rep["topics"]}
    assert topics["/camera/rgb/image_raw"] == ("sensor_msgs/msg/Image", 3)
    assert topics["/interseg/action"] == ("interseg_msgs/msg/ActionEvent", 1)
    assert topics["/sim/ground_truth/contacts"] == ("interseg_msgs/msg/ObjectContacts", 3)
    assert rep["roles"]["xtion_depth"] == "/camera/depth_registered/image_raw"
    assert rep["roles"]["xtion_cloud"] is None and rep["roles"]["bumblebee_image"] is None
    assert rep["problems"] == []


def test_unsynchronisable_streams_are_a_problem(tmp_path: Path) -> None:
    path = tmp_path / "late.bag"
    _episode(path, depth_offset_ms=45)
    res = CliRunner().invoke(app, ["inspect", str(path), "--json"])
    rep = json.loads(res.stdout)
    assert rep["format"] == "ros1"
    assert rep["problems"] == [
        "/camera/rgb/image_raw and /camera/depth_registered/image_raw (xtion_depth) cannot be "
        "synchronised: no pair of stamps within 20 ms (closest 45.0 ms)"
    ]
    cfg = tmp_path / "loose.toml"
    cfg.write_text("[sync]\ntolerance_ms = 50\n")
    res = CliRunner().invoke(app, ["inspect", str(path), "--json", "--config", str(cfg)])
    assert json.loads(res.stdout)["problems"] == []


def test_human_form_lists_topics_roles_and_problems(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    _episode(path)
    res = CliRunner().invoke(app, ["inspect", str(path)], env={"COLUMNS": "160"})
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert "format mcap" in out and "duration 0.200 s" in out
    for text in (
        "/camera/rgb/image_raw",
        "sensor_msgs/msg/CameraInfo",
        "xtion_info",
        "interseg_msgs/msg/ActionEvent",
        "no problems found",
    ):
        assert text in out
