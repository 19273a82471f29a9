"""Bad input: one InterSegError with a message naming the file/topic and the problem, and through
the CLI one ``error: ...`` line on stderr with exit code 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from io_fakes import observation
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.errors import ConfigError
from interseg_cli.io.encode import header
from interseg_cli.io.episode import load_episode
from interseg_cli.io.errors import DecodeError, MissingTopicError, RecordingError
from interseg_cli.io.profile import load_profile, profile_from_dict
from interseg_cli.io.reader import open_recording
from interseg_cli.io.types import Image
from interseg_cli.io.writer import RecordingWriter


def _cli(*args: str):
    return CliRunner().invoke(app, ["inspect", *args])


def _assert_cli_error(args: list[str], line: str) -> None:
    res = _cli(*args)
    assert res.exit_code == 2, res.output
    assert res.stderr.strip() == f"error: {line}"
    assert "Traceback" not in res.output


@pytest.mark.parametrize("name", ["empty.bag", "empty.mcap"])
def test_empty_file(tmp_path: Path, name: str) -> None:
    p = tmp_path / name
    p.touch()
    with pytest.raises(RecordingError, match=r"empty\.(bag|mcap): empty file \(0 bytes\), not a recording$"):
        open_recording(p)
    _assert_cli_error([str(p)], f"{p}: empty file (0 bytes), not a recording")


def test_directory_without_metadata(tmp_path: Path) -> None:
    d = tmp_path / "rosbag2_dir"
    d.mkdir()
    (d / "rosbag2_dir_0.mcap").write_bytes(b"x")
    msg = f"{d}: directory has no metadata.yaml, not a ROS2 bag (it holds rosbag2_dir_0.mcap: open a .mcap directly)"
    with pytest.raises(RecordingError, match="directory has no metadata.yaml, not a ROS2 bag"):
        open_recording(d)
    _assert_cli_error([str(d)], msg)


def test_path_that_does_not_exist(tmp_path: Path) -> None:
    p = tmp_path / "nope.bag"
    with pytest.raises(RecordingError, match=r"nope\.bag: no such file or directory"):
        open_recording(p)
    _assert_cli_error([str(p)], f"{p}: no such file or directory")


def test_not_a_recording(tmp_path: Path) -> None:
    p = tmp_path / "notes.bag"
    p.write_text("hello")
    _assert_cli_error(
        [str(p)], f"{p}: not a recording (expected a ROS1 .bag, a .mcap or a ROS2 bag directory)"
    )


def test_unknown_image_encoding(tmp_path: Path) -> None:
    p = tmp_path / "enc.mcap"
    with RecordingWriter(p) as w:
        ts = w.typestore
        msg = ts.types["sensor_msgs/msg/Image"](
            header=header(ts, 1, "cam"),
            height=2,
            width=2,
            encoding="weird24",
            is_bigendian=0,
            step=6,
            data=np.zeros(12, np.uint8),
        )
        w.write_message("/camera/rgb/image_raw", "sensor_msgs/msg/Image", 1, msg)
    with pytest.raises(
        DecodeError, match=r"^/camera/rgb/image_raw: unknown image encoding 'weird24' \(supported: rgb8"
    ):
        list(open_recording(p).messages())
    res = _cli(str(p), "--check")
    assert res.exit_code == 2
    assert res.stderr.startswith(
        "error: /camera/rgb/image_raw: unknown image encoding 'weird24' (supported: "
    )
    assert res.stderr.count("\n") == 1
    # without --check, inspect lists it as a problem of the role
    res = _cli(str(p), "--json")
    assert (
        res.exit_code == 0 and "role xtion_rgb: /camera/rgb/image_raw: unknown image encoding" in res.stdout
    )


def test_image_shorter_than_its_step_says(tmp_path: Path) -> None:
    p = tmp_path / "short.mcap"
    with RecordingWriter(p) as w:
        ts = w.typestore
        msg = ts.types["sensor_msgs/msg/Image"](
            header=header(ts, 1, "cam"),
            height=4,
            width=4,
            encoding="mono8",
            is_bigendian=0,
            step=4,
            data=np.zeros(10, np.uint8),
        )
        w.write_message("/img", "sensor_msgs/msg/Image", 1, msg)
    with pytest.raises(
        DecodeError, match=r"^/img: mono8 4x4 needs step >= 4 and 16 bytes, message has step 4 and 10 bytes$"
    ):
        list(open_recording(p).messages())


def test_cloud_whose_fields_do_not_match_its_data_length(tmp_path: Path) -> None:
    p = tmp_path / "cloud.mcap"
    with RecordingWriter(p) as w:
        ts = w.typestore
        pf = [
            ts.types["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1)
            for i, n in enumerate("xyz")
        ]
        msg = ts.types["sensor_msgs/msg/PointCloud2"](
            header=header(ts, 1, "cam"),
            height=1,
            width=10,
            fields=pf,
            is_bigendian=False,
            point_step=12,
            row_step=120,
            data=np.zeros(100, np.uint8),
            is_dense=True,
        )
        w.write_message("/pts", "sensor_msgs/msg/PointCloud2", 1, msg)
    line = (
        "/pts: PointCloud2 fields do not match its data length: 10x1 points of point_step 12, "
        "row_step 120 need 120 bytes, data has 100"
    )
    with pytest.raises(DecodeError, match=f"^{line}$".replace("(", r"\(").replace(")", r"\)")):
        list(open_recording(p).messages())
    _assert_cli_error([str(p), "--check"], line)


def test_missing_role_topic(tmp_path: Path) -> None:
    p = tmp_path / "rgb_only.mcap"
    obs = observation(np.random.default_rng(0), 10)
    with RecordingWriter(p) as w:
        w.write_image("/camera/rgb/image_raw", Image(10, "cam", "rgb8", obs.rgb))
    with pytest.raises(
        MissingTopicError,
        match=r"rgb_only\.mcap: no topic for role 'xtion_depth' of profile "
        r"'xtion_openni2' \(tried /camera/depth_registered/image_raw, ",
    ):
        load_episode(p)
    res = _cli(str(p), "--json")
    assert res.exit_code == 0
    assert "missing role xtion_depth" in res.stdout and "missing role xtion_info" in res.stdout


def test_bad_profiles() -> None:
    with pytest.raises(
        ConfigError, match=r"topic profile 'nosuch': .*nosuch\.toml does not exist \(known: xtion_openni2"
    ):
        load_profile("nosuch")
    with pytest.raises(ConfigError, match=r"unknown role 'roles\.kinect_rgb'"):
        profile_from_dict({"roles": {"kinect_rgb": ["/x"]}})
    with pytest.raises(ConfigError, match=r"key 'roles\.tf' must be a list of topic names"):
        profile_from_dict({"roles": {"tf": [3]}})
    _assert_cli_error(["x.bag", "--profile", "nosuch"], _profile_error("nosuch"))


def _profile_error(name: str) -> str:
    try:
        load_profile(name)
    except ConfigError as err:
        return str(err)
    raise AssertionError("no error")


def test_writer_rejects_arrays_that_do_not_fit_the_encoding(tmp_path: Path) -> None:
    with RecordingWriter(tmp_path / "w.mcap") as w:
        with pytest.raises(RecordingError, match=r"/x \(rgb8\): cannot write array \(2, 2\) uint8 as rgb8"):
            w.write_image("/x", Image(1, "cam", "rgb8", np.zeros((2, 2), np.uint8)))
    with pytest.raises(RecordingError, match=r"can only write \.mcap or \.bag"):
        RecordingWriter(tmp_path / "w.db3")
