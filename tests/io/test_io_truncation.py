"""Recordings cut short (a recorder that crashed): refused by default with the number of whole
messages, read in full with recover=True (one warning)."""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from io_fakes import cut, observation
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.errors import TruncatedRecordingError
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
def test_bag_cut_mid_chunk_recovers_every_whole_chunk(intact: dict[str, Path], tmp_path: Path,
                                                      frac: float) -> None:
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
    with pytest.raises(TruncatedRecordingError, match=rf"cut\.bag is truncated.*\({expected} messages "
                       r"readable\); pass --recover to use them") as info:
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
def test_mcap_cut_mid_chunk_recovers_every_whole_chunk(intact: dict[str, Path], tmp_path: Path,
                                                       frac: float) -> None:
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
    assert res.stderr.strip() == (f"error: {bad} is truncated: the recording was cut short mid-record "
                                  f"({n} messages readable); pass --recover to use them")
    res = CliRunner().invoke(app, ["inspect", str(bad), "--json", "--recover"])
    assert res.exit_code == 0, res.output
    assert res.stderr.count("warning:") == 1 and "truncated" in res.stderr
    assert f"only its {n} complete messages" in res.stdout
