"""Recordings cut short (a recorder that crashed): refused by default with the number of whole
messages, read in full with recover=True (one warning)."""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from bag_walker import cut_offsets, whole_messages
from io_fakes import cut, observation
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.io.errors import TruncatedRecordingError
from interseg_cli.io.reader import TruncationWarning, open_recording
from interseg_cli.io.writer import RecordingWriter

FRACTIONS = (0.2, 0.5, 0.77, 0.93)


def _record(path: Path, *, chunk_bytes: int = 30_000, n: int = 16) -> Path:
    rng = np.random.default_rng(21)
    with RecordingWriter(path, compression="lz4" if path.suffix == ".bag" else "zstd") as w:
        if path.suffix == ".bag":
            w._backend._w.chunk_threshold = chunk_bytes  # many small chunks (rosbag's own knob)
        else:
            w._backend._w._Writer__chunk_size = chunk_bytes
        for i in range(n):
            w.write_observation(observation(rng, (i + 1) * 100_000_000, h=48, w=64))
    return path


def _bag_chunks(path: Path) -> list[tuple[int, int]]:
    """(end offset of the chunk record, messages in it) from the intact bag's own index."""
    from rosbags.rosbag1 import Reader

    data = path.read_bytes()
    out = []
    with Reader(path) as r:
        for ci in r.chunk_infos:
            (hlen,) = struct.unpack_from("<I", data, ci.pos)
            (dlen,) = struct.unpack_from("<I", data, ci.pos + 4 + hlen)
            out.append((ci.pos + 8 + hlen + dlen, sum(ci.connection_counts.values())))
    return out


def _mcap_whole_messages(path: Path) -> int:
    """Messages mcap's own stream reader yields before the cut."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    n = 0
    with path.open("rb") as fh:
        try:
            for rec in StreamReader(fh).records:
                n += isinstance(rec, Message)
        except Exception:
            pass
    return n


@pytest.fixture(scope="module")
def intact(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("intact")
    return {ext: _record(d / f"full.{ext}") for ext in ("bag", "mcap")}


@pytest.mark.parametrize("frac", FRACTIONS)
def test_bag_cut_mid_chunk_recovers_every_whole_chunk(
    intact: dict[str, Path], tmp_path: Path, frac: float
) -> None:
    full = intact["bag"]
    chunks = _bag_chunks(full)
    assert len(chunks) > 5
    size = full.stat().st_size
    offset = int(size * frac)
    # move the cut inside a chunk record (not on a boundary) so a chunk really is broken
    ends = [e for e, _ in chunks]
    if offset in ends:
        offset -= 7
    expected = sum(c for e, c in chunks if e <= offset)
    bad = cut(full, tmp_path / "cut.bag", offset)
    with pytest.raises(
        TruncatedRecordingError,
        match=rf"cut\.bag is truncated.*\({expected} messages "
        r"readable\); pass --recover to use them",
    ) as info:
        open_recording(bad)
    assert info.value.readable == expected
    with pytest.warns(TruncationWarning) as caught:
        rec = open_recording(bad, recover=True)
    assert len(caught) == 1
    msgs = list(rec.messages())
    assert len(msgs) == expected == rec.message_count
    stamps = [m.stamp_ns for m in msgs]
    assert stamps == sorted(stamps)
    # the recovered messages are exactly the first ones of the intact file
    whole = list(open_recording(full).messages())[: len(msgs)]
    for a, b in zip(msgs, whole):
        assert (a.topic, a.stamp_ns) == (b.topic, b.stamp_ns)


def test_bag_cut_in_its_index_keeps_every_message(intact: dict[str, Path], tmp_path: Path) -> None:
    full = intact["bag"]
    bad = cut(full, tmp_path / "cut.bag", full.stat().st_size - 10)
    n = open_recording(full).message_count
    with pytest.raises(TruncatedRecordingError, match=rf"\({n} messages readable\)"):
        open_recording(bad)


@pytest.mark.parametrize("frac", FRACTIONS)
def test_mcap_cut_mid_chunk_recovers_every_whole_chunk(
    intact: dict[str, Path], tmp_path: Path, frac: float
) -> None:
    full = intact["mcap"]
    bad = cut(full, tmp_path / "cut.mcap", int(full.stat().st_size * frac))
    expected = _mcap_whole_messages(bad)
    assert 0 < expected < open_recording(full).message_count
    with pytest.raises(TruncatedRecordingError, match=rf"\({expected} messages readable\)") as info:
        open_recording(bad)
    assert info.value.readable == expected
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = open_recording(bad, recover=True)
        msgs = list(rec.messages())
    assert [w.category for w in caught] == [TruncationWarning]
    assert len(msgs) == expected
    whole = list(open_recording(full).messages())[:expected]
    for a, b in zip(msgs, whole):
        assert (a.topic, a.stamp_ns) == (b.topic, b.stamp_ns)
        if a.msgtype == "sensor_msgs/msg/Image":
            np.testing.assert_array_equal(a.data.array, b.data.array)


def test_cli_says_truncated_and_recovers_with_the_flag(intact: dict[str, Path], tmp_path: Path) -> None:
    bad = cut(intact["mcap"], tmp_path / "cut.mcap", intact["mcap"].stat().st_size // 2)
    n = _mcap_whole_messages(bad)
    res = CliRunner().invoke(app, ["inspect", str(bad), "--json"])
    assert res.exit_code == 2
    assert res.stderr.strip() == (
        f"error: {bad} is truncated: the recording was cut short mid-record "
        f"({n} messages readable); pass --recover to use them"
    )
    res = CliRunner().invoke(app, ["inspect", str(bad), "--json", "--recover"])
    assert res.exit_code == 0, res.output
    assert res.stderr.count("warning:") == 1 and "truncated" in res.stderr
    assert f"only its {n} complete messages" in res.stdout


REAL_BAGS = (
    "kinect_pointcloud_track_me.bag",
    "realsense_t265_locoffice.bag",
    "ros1_tf_example.bag",
    "ros1_tf_example_bz2.bag",
    "ros1_tf_example_lz4.bag",
)


@pytest.mark.parametrize("name", REAL_BAGS)
def test_real_bag_cuts_recover_every_message_an_independent_walk_finds(
    real_bags: Path, tmp_path: Path, name: str
) -> None:
    """12 cuts of each real bag: --recover returns exactly the messages an independent record
    walk (tests/io/bag_walker.py) finds wholly inside the cut file, partly written
    uncompressed chunks included, each with the payload of the intact file."""
    full = (real_bags / name).read_bytes()
    offsets = cut_offsets(len(full))
    assert len(offsets) >= 10
    for offset in offsets:
        bad = tmp_path / f"cut_{offset}.bag"
        bad.write_bytes(full[:offset])
        want = whole_messages(full[:offset])
        with pytest.raises(TruncatedRecordingError, match=rf"\({len(want)} messages readable\)"):
            open_recording(bad)
        with pytest.warns(TruncationWarning):
            rec = open_recording(bad, recover=True)
        assert rec.message_count == len(want), offset
        got = [(m.topic, m.stamp_ns) for m in rec.messages()]
        assert sorted(got) == sorted((t, s) for t, s, _ in want), offset
        assert [s for _, s in got] == sorted(s for _, s in got)
        raw = sorted((t, s, bytes(b)) for t, s, b in _raw_payloads(bad))
        assert raw == sorted(want), offset


def _raw_payloads(path: Path) -> list[tuple[str, int, bytes]]:
    from interseg_cli.io import bag1

    scan = bag1.scan(path)
    return [(scan.connections[c].topic, t, b) for t, c, b in bag1.iter_messages(path, scan)]


def test_cut_inside_a_multi_block_lz4_chunk_keeps_its_whole_blocks(tmp_path: Path) -> None:
    """A chunk larger than one lz4 block (1 MiB) cut in its third block: the messages of its
    first two blocks come back."""
    path = tmp_path / "big.bag"
    rng = np.random.default_rng(3)
    with RecordingWriter(path, compression="lz4") as w:
        w._backend._w.chunk_threshold = 8 << 20  # one 8 MiB chunk
        for i in range(40):
            w.write_observation(observation(rng, (i + 1) * 100_000_000, h=120, w=160))
    full = path.read_bytes()
    chunks = _bag_chunks(path)
    bad = tmp_path / "cut.bag"
    bad.write_bytes(full[: chunks[0][0] * 3 // 4])
    want = whole_messages(bad.read_bytes())
    assert 0 < len(want)
    with pytest.warns(TruncationWarning):
        rec = open_recording(bad, recover=True)
    assert rec.message_count == len(want)


def test_ros2_mcap_directory_with_a_cut_file(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from interseg_cli.io.encode import image_msg
    from interseg_cli.io.types import Image
    from interseg_cli.io.typestore import ros2_store

    ts = ros2_store()
    d = tmp_path / "ros2dir"
    rng = np.random.default_rng(0)
    with Writer(d, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/camera/rgb/image_raw", "sensor_msgs/msg/Image", typestore=ts)
        for i in range(40):
            img = Image(i + 1, "cam", "rgb8", rng.integers(0, 256, (120, 160, 3), dtype=np.uint8))
            w.write(conn, i + 1, ts.serialize_cdr(image_msg(ts, img), "sensor_msgs/msg/Image"))
    (f,) = d.glob("*.mcap")
    cut(f, f, int(f.stat().st_size * 0.6))
    with pytest.raises(TruncatedRecordingError, match=r"ros2dir/ros2dir\.mcap is truncated") as info:
        open_recording(d)
    assert 0 < info.value.readable < 40
    with pytest.warns(TruncationWarning):
        rec = open_recording(d, recover=True)
    assert rec.format == "ros2-mcap" and rec.path == d
    assert len(list(rec.messages())) == info.value.readable
