"""Recordings nobody on this team wrote (../shared/real-bags, see its README)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from io_fakes import bag_to_ros1_mcap
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.io.reader import open_recording
from interseg_cli.io.tf import TfBuffer

TF_BAGS = ("ros1_tf_example.bag", "ros1_tf_example_bz2.bag", "ros1_tf_example_lz4.bag")

# topic: (type in ROS2 form, count), from real-bags/README.md
README = {
    "kinect_pointcloud_track_me.bag": {
        "/point_cloud_tracker/result/points": ("sensor_msgs/msg/PointCloud2", 1)
    },
    "realsense_t265_locoffice.bag": {
        "/camera/fisheye1/image_raw": ("sensor_msgs/msg/Image", 3),
        "/camera/fisheye2/image_raw": ("sensor_msgs/msg/Image", 3),
        "/camera/accel/sample": ("sensor_msgs/msg/Imu", 6),
        "/camera/gyro/sample": ("sensor_msgs/msg/Imu", 19),
        "/camera/odom/sample": ("nav_msgs/msg/Odometry", 19),
    },
    **{
        name: {
            "/tf": ("tf/msg/tfMessage", 2688),
            "/tf_static": ("tf2_msgs/msg/TFMessage", 1),
            "/rosout": ("rosgraph_msgs/msg/Log", 10),
            "/turtle1/pose": ("turtlesim/msg/Pose", 1344),
            "/turtle1/cmd_vel": ("geometry_msgs/msg/Twist", 357),
            "/turtle1/color_sensor": ("turtlesim/msg/Color", 1351),
            "/turtle2/cmd_vel": ("geometry_msgs/msg/Twist", 208),
            "/turtle2/color_sensor": ("turtlesim/msg/Color", 1344),
        }
        for name in TF_BAGS
    },
}


@pytest.mark.parametrize("name", sorted(README))
def test_inspect_json_reports_the_readme_types_and_counts(real_bags: Path, name: str) -> None:
    res = CliRunner().invoke(app, ["inspect", str(real_bags / name), "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    assert report["format"] == "ros1"
    assert set(report) == {"format", "duration_s", "topics", "roles", "problems"}
    topics = {t["name"]: (t["type"], t["count"]) for t in report["topics"]}
    for topic, expected in README[name].items():
        assert topics[topic] == expected
    assert report["problems"], "none of these bags is an RGB-D episode, inspect must say why"


def test_every_real_bag_opens_and_decodes(real_bags: Path) -> None:
    for path in sorted(real_bags.glob("*.bag")):
        rec = open_recording(path)
        n = sum(1 for _ in rec.messages())
        assert n == rec.message_count > 0


def test_kinect_cloud_has_391_finite_points_in_the_camera_frame(real_bags: Path) -> None:
    (m,) = list(open_recording(real_bags / "kinect_pointcloud_track_me.bag").messages())
    c = m.data
    assert c.frame_id == "/camera_rgb_optical_frame" and not c.organized
    assert c.xyz.shape == (391, 3) and c.xyz.dtype == np.float32
    assert np.isfinite(c.xyz).all(axis=1).sum() == 391
    # an object ~0.6 m in front of the optical frame (z forward)
    assert 0.4 < np.median(c.xyz[:, 2]) < 1.0 and np.abs(c.xyz[:, :2]).max() < 0.5


def test_t265_fisheye_images_are_848x800_mono8(real_bags: Path) -> None:
    rec = open_recording(real_bags / "realsense_t265_locoffice.bag")
    imgs = [m.data for m in rec.messages(["/camera/fisheye1/image_raw", "/camera/fisheye2/image_raw"])]
    assert len(imgs) == 6
    for img in imgs:
        assert img.encoding == "mono8" and img.array.shape == (800, 848) and img.array.dtype == np.uint8
        assert img.array.std() > 5  # a real picture, not a blank buffer


def _tf_answers(path: Path) -> list[np.ndarray]:
    rec = open_recording(path)
    buf = TfBuffer([t for m in rec.messages(["/tf", "/tf_static"]) for t in m.data])
    stamps = np.linspace(rec.start_ns + 1e9, rec.end_ns - 1e9, 7).astype(np.int64)
    return [
        buf.lookup(a, b, int(t))
        for t in stamps
        for a, b in (("world", "carrot"), ("turtle2", "turtle1"), ("turtle1", "world"))
    ]


def test_three_tf_bags_plain_bz2_lz4_give_identical_answers(real_bags: Path) -> None:
    plain, bz2, lz4 = (_tf_answers(real_bags / n) for n in TF_BAGS)
    assert len(plain) == 21
    for a, b, c in zip(plain, bz2, lz4):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    # carrot is 1 m ahead of turtle1 (the static transform), so world->carrot differs from world->turtle1
    assert not np.allclose(plain[0], np.eye(4))


def test_ros1_mcap_repacked_from_a_real_bag_decodes_like_the_bag(real_bags: Path, tmp_path: Path) -> None:
    bag = real_bags / "realsense_t265_locoffice.bag"
    out = tmp_path / "t265_ros1.mcap"
    n = bag_to_ros1_mcap(bag, out)
    rec = open_recording(out)
    assert rec.format == "mcap" and rec.message_count == n
    assert rec.topics == open_recording(bag).topics
    a = [m.data.array for m in open_recording(bag).messages(["/camera/fisheye1/image_raw"])]
    b = [m.data.array for m in rec.messages(["/camera/fisheye1/image_raw"])]
    assert len(a) == len(b) == 3
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    # mcap's own ROS1 decoder agrees
    from mcap.reader import make_reader
    from mcap_ros1.decoder import DecoderFactory

    with out.open("rb") as fh:
        dec = [
            m
            for _, c, _, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/camera/fisheye1/image_raw"]
            )
        ]
    for x, m in zip(b, dec):
        np.testing.assert_array_equal(
            x, np.frombuffer(m.data, np.uint8).reshape(m.height, m.step)[:, : m.width]
        )
