"""What the writer puts in a recording besides the messages, checked with readers nobody here
wrote (rosbags, mcap's own reader): chunk compression of .bag files, ROS 2 QoS per MCAP channel,
non-decreasing log times, temp files of killed runs."""

from __future__ import annotations

import itertools
import os
import time
from pathlib import Path

import numpy as np
import pytest
from io_fakes import camera_tf, observation
from typer.testing import CliRunner

from interseg_cli.io.reader import open_recording
from interseg_cli.io.types import ActionEvent
from interseg_cli.io.writer import RecordingWriter, stale_temp_files, temp_path

MS = 1_000_000


def _event(stamp: int, end: int, step: int = 0) -> ActionEvent:
    return ActionEvent(
        stamp,
        end,
        "base_link",
        "push_left",
        np.array([0.1, 0.2, 0.3]),
        0.05,
        "expert",
        0,
        step,
        np.array([0.2, 0.2, 0.2, 0.2, 0.2]),
        1,
        True,
        2,
        "",
    )


def _episode(w: RecordingWriter, n_actions: int = 3) -> None:
    """Observations every 100 ms; each action is written after the frames of its motion, as a
    robot publishes it when the primitive ends."""
    rng = np.random.default_rng(0)
    t = 100 * MS
    w.write_tf([camera_tf(t, static=True)], static=True)
    for k in range(n_actions):
        w.write_observation(observation(rng, t))
        start = t
        for _ in range(3):  # frames during the motion
            t += 100 * MS
            w.write_tf([camera_tf(t)])
            w.write_observation(observation(rng, t))
        w.write_action(_event(start, t, k))
        t += 100 * MS


@pytest.mark.parametrize(
    "compression,codec", [(None, "none"), ("none", "none"), ("bz2", "bz2"), ("lz4", "lz4")]
)
def test_bag_compression_default_none_like_rosbag_record(
    tmp_path: Path, compression: str | None, codec: str
) -> None:
    from rosbags.rosbag1 import Reader

    path = tmp_path / "x.bag"
    with RecordingWriter(path, compression=compression) as w:
        _episode(w, 1)
    data = path.read_bytes()
    with Reader(path) as r:
        heads = {data[c.datapos : c.datapos + 4] for c in r.chunks.values()}
        n = sum(1 for _ in r.messages())
    magic = {"none": None, "bz2": b"BZh9", "lz4": b"\x04\x22\x4d\x18"}[codec]
    if magic is None:
        assert not heads & {b"BZh9", b"\x04\x22\x4d\x18"}
    else:
        assert heads == {magic}
    assert n == open_recording(path).message_count > 0


def test_drive_robot_compression_flag_is_checked(tmp_path: Path) -> None:
    from interseg_cli.cli import app

    res = CliRunner().invoke(
        app, ["drive-robot", "--compression", "zstd", "--record", str(tmp_path / "x.bag")]
    )
    assert res.exit_code == 2
    assert "error: --compression 'zstd' is not one of none, bz2, lz4" in res.stderr
    res = CliRunner().invoke(
        app, ["drive-robot", "--compression", "lz4", "--record", str(tmp_path / "x.mcap")]
    )
    assert res.exit_code == 2 and "--compression applies to a .bag --record" in res.stderr


def test_mcap_channels_carry_ros2_qos_tf_static_transient_local(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from rosbags.interfaces import QosDurability, QosReliability
    from rosbags.rosbag2.metadata import parse_qos

    path = tmp_path / "q.mcap"
    with RecordingWriter(path) as w:
        _episode(w, 1)
    with path.open("rb") as fh:
        channels = make_reader(fh).get_summary().channels.values()  # type: ignore[union-attr]
    qos = {c.topic: parse_qos(c.metadata["offered_qos_profiles"]) for c in channels}
    assert set(qos) >= {"/tf", "/tf_static", "/camera/rgb/image_raw", "/interseg/action"}
    for topic, (profile,) in qos.items():
        assert profile.reliability == QosReliability.RELIABLE
        want = QosDurability.TRANSIENT_LOCAL if topic == "/tf_static" else QosDurability.VOLATILE
        assert profile.durability == want, topic


def test_tf_static_is_a_latched_connection_in_a_bag(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Reader

    path = tmp_path / "q.bag"
    with RecordingWriter(path) as w:
        _episode(w, 1)
    with Reader(path) as r:
        latching = {c.topic: c.ext.latching for c in r.connections}
    assert latching["/tf_static"] == 1 and latching["/tf"] == 0


@pytest.mark.parametrize("ext", ["mcap", "bag"])
def test_log_times_never_decrease_and_stamps_stay_in_the_header(tmp_path: Path, ext: str) -> None:
    path = tmp_path / f"o.{ext}"
    with RecordingWriter(path) as w:
        w._backend._w.__dict__.update(  # small chunks, so several hold the episode
            {"chunk_threshold": 20_000} if ext == "bag" else {"_Writer__chunk_size": 20_000}
        )
        _episode(w)
    rec = open_recording(path)
    log = [(m.topic, m.stamp_ns, m.data) for m in rec.messages()]
    stamps = [s for _, s, _ in log]
    assert stamps == sorted(stamps)
    actions = [(s, d) for t, s, d in log if t == "/interseg/action"]
    assert [a.stamp_ns for _, a in actions] == [100 * MS, 500 * MS, 900 * MS]
    # logged when the action ended (with the last frame of its motion), stamped at its start
    assert [s for s, _ in actions] == [a.end_stamp_ns for _, a in actions]
    if ext == "mcap":
        from mcap.reader import make_reader

        with path.open("rb") as fh:
            idx = sorted(
                make_reader(fh).get_summary().chunk_indexes,  # type: ignore[union-attr]
                key=lambda c: c.chunk_start_offset,
            )
        assert len(idx) > 2
        for a, b in itertools.pairwise(idx):
            assert a.message_end_time <= b.message_start_time
    else:
        from rosbags.rosbag1 import Reader

        with Reader(path) as r:
            infos = sorted(r.chunk_infos, key=lambda c: c.pos)
        assert len(infos) > 2
        for a, b in itertools.pairwise(infos):  # rosbags' end_time is one past the last message
            assert a.end_time - 1 <= b.start_time


def test_temp_files_of_killed_runs_are_removed_by_the_next_writer(tmp_path: Path) -> None:
    target = tmp_path / "x.mcap"
    old = temp_path(target)
    old.write_bytes(b"partial")
    os.utime(old, (time.time() - 3600, time.time() - 3600))
    foreign = tmp_path / ".x.mcap.notours.tmp.mcap"  # not the writer's pattern: kept
    foreign.write_bytes(b"?")
    other = temp_path(tmp_path / "y.mcap")  # another target's: kept
    other.write_bytes(b"?")
    os.utime(other, (time.time() - 3600, time.time() - 3600))
    assert stale_temp_files(target, time.time()) == [old]
    with RecordingWriter(target) as w:
        live = w._tmp
        assert not old.exists() and live.exists()
        # a temp file newer than this process (another writer's, still running) is not touched
        assert stale_temp_files(target, os.path.getmtime(live) - 1) == []
        _episode(w, 1)
    assert target.exists() and foreign.exists() and other.exists() and not live.exists()


def test_summary_json_holds_null_for_nan(tmp_path: Path) -> None:
    import json

    from interseg_cli.eval.report import write_summary

    path = write_summary(
        tmp_path, {"a": float("nan"), "b": [1.0, float("inf")], "c": np.float32("nan")}, {"seed": 0}
    )
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"settings": {"seed": 0}, "a": None, "b": [1.0, None], "c": None}
