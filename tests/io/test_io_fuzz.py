"""Damaged recordings: seeded random cuts and bit flips of real bags, the committed fixtures and
small recordings of our writer. Every case must end in a clean RecordingError naming the file,
or read back exactly what the undamaged file holds (a cut, with --recover: a part of it). Output
that differs is allowed only where the format carries no checksum for the damaged byte:
anywhere in an uncompressed ROS1 bag, outside the chunk data of a compressed one; never in an
MCAP file (chunk CRCs, summary CRC) or a compressed ROS1 chunk (bz2 CRCs, lz4 content checksum).

Fast by default (a few cases per file); ``-m slow`` runs many more.
"""

from __future__ import annotations

import hashlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from io_fakes import observation

from interseg_cli.io.errors import RecordingError, TruncatedRecordingError
from interseg_cli.io.reader import open_recording
from interseg_cli.io.writer import RecordingWriter

REPO = Path(__file__).resolve().parents[2]
REAL = (
    "kinect_pointcloud_track_me.bag",
    "realsense_t265_locoffice.bag",
    "ros1_tf_example.bag",
    "ros1_tf_example_bz2.bag",
    "ros1_tf_example_lz4.bag",
)
FIXTURES = ("sim_3obj_full.mcap", "sim_ros1.bag")
HEAVY = {"ros1_tf_example.bag", "ros1_tf_example_bz2.bag", "ros1_tf_example_lz4.bag"}
"""8,647 messages each (about a second per read): fewer cases in the fast run."""


def _digest(obj: object) -> bytes:
    """Bytes that identify a decoded rosbags message exactly (fields, arrays, strings)."""
    h = hashlib.sha1()

    def walk(o: object) -> None:
        if isinstance(o, np.ndarray):
            h.update(str(o.dtype).encode() + o.tobytes())
        elif isinstance(o, (list, tuple)):
            h.update(b"[%d" % len(o))
            for v in o:
                walk(v)
        elif hasattr(o, "__dataclass_fields__"):
            h.update(type(o).__name__.encode())
            for name in o.__dataclass_fields__:  # type: ignore[attr-defined]
                walk(getattr(o, name))
        else:
            h.update(repr(o).encode())

    walk(obj)
    return h.digest()


def read_all(path: Path, **kw: bool) -> tuple[dict, list[tuple[str, str, int, bytes]]]:
    rec = open_recording(path, **kw)
    msgs = [(t, ty, s, _digest(o)) for t, ty, s, o in rec.raw_messages()]
    return rec.topics, msgs


@dataclass
class Target:
    path: Path
    kind: str  # "mcap", "bag-none", "bag-compressed"
    chunk_data: list[tuple[int, int]]  # (start, end) of compressed chunk data (ROS1)


def _chunk_data_ranges(path: Path) -> list[tuple[int, int]]:
    from rosbags.rosbag1 import Reader

    with Reader(path) as r:
        return [(c.datapos, c.datapos + c.datasize) for c in r.chunks.values()]


def _bag_kind(path: Path) -> str:
    from interseg_cli.io import bag1

    kinds = {c.compression for c in bag1.scan(path).chunks}
    return "bag-none" if kinds <= {"none"} else "bag-compressed"


@pytest.fixture(scope="module")
def targets(tmp_path_factory: pytest.TempPathFactory, real_bags: Path) -> dict[str, Target]:
    d = tmp_path_factory.mktemp("fuzz")
    out: dict[str, Target] = {}
    rng = np.random.default_rng(5)
    for name, comp in (("ours.mcap", None), ("ours_lz4.bag", "lz4"), ("ours_bz2.bag", "bz2")):
        p = d / name
        with RecordingWriter(p, compression=comp) as w:
            if p.suffix == ".bag":
                w._backend._w.chunk_threshold = 40_000
            else:
                w._backend._w._Writer__chunk_size = 40_000
            for i in range(8):
                w.write_observation(observation(rng, (i + 1) * 100_000_000, h=40, w=48))
        out[name] = Target(
            p,
            "mcap" if p.suffix == ".mcap" else "bag-compressed",
            _chunk_data_ranges(p) if p.suffix == ".bag" else [],
        )
    for name in REAL:
        p = real_bags / name
        out[name] = Target(p, _bag_kind(p), _chunk_data_ranges(p))
    for name in FIXTURES:
        p = REPO / "fixtures" / "bags" / name
        if p.exists():
            kind = "mcap" if p.suffix == ".mcap" else _bag_kind(p)
            out[name] = Target(p, kind, _chunk_data_ranges(p) if p.suffix == ".bag" else [])
    return out


def _flip_offsets(size: int, n: int, rng: np.random.Generator) -> list[int]:
    """Half uniform over the file, a quarter in its first and a quarter in its last 5 %
    (headers; summary, index and footer)."""
    k = max(n // 4, 1)
    edge = max(size // 20, 64)
    offs = (
        list(rng.integers(0, size, n - 2 * k))
        + list(rng.integers(0, min(edge, size), k))
        + list(rng.integers(max(size - edge, 0), size, k))
    )
    return [int(o) for o in offs]


def _checksummed(t: Target, offset: int) -> bool:
    if t.kind == "mcap":
        return True
    if t.kind == "bag-compressed":
        return any(a <= offset < b for a, b in t.chunk_data)
    return False


def run_cases(t: Target, tmp: Path, n_flips: int, n_cuts: int, seed: int) -> Counter:
    """Outcomes of ``n_flips`` bit flips and ``n_cuts`` cuts of ``t`` (asserting each)."""
    topics, want = read_all(t.path)
    data = t.path.read_bytes()
    rng = np.random.default_rng(seed)
    outcomes: Counter = Counter()
    bad = tmp / f"bad{t.path.suffix}"
    for off in _flip_offsets(len(data), n_flips, rng):
        buf = bytearray(data)
        buf[off] ^= 1 << int(rng.integers(0, 8))
        bad.write_bytes(bytes(buf))
        try:
            got_topics, got = read_all(bad)
        except TruncatedRecordingError as err:  # a flipped length can make a record look cut
            assert str(bad) in str(err)
            outcomes["flip: reads as truncated"] += 1
            continue
        except RecordingError as err:
            assert str(bad) in str(err) and "\n" not in str(err), err
            outcomes["flip: clean error"] += 1
            continue
        if (got_topics, got) == (topics, want):
            outcomes["flip: identical"] += 1
        else:
            assert not _checksummed(t, off), f"{t.path.name}: flip at {off} changed the output silently"
            outcomes["flip: differs (no checksum there)"] += 1
    for off in sorted(int(x) for x in rng.integers(16, len(data) - 1, n_cuts)):
        bad.write_bytes(data[:off])
        with pytest.raises(RecordingError) as info:
            read_all(bad)
        assert str(bad) in str(info.value)
        if not isinstance(info.value, TruncatedRecordingError):
            outcomes["cut: clean error"] += 1
            continue
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, got = read_all(bad, recover=True)
        assert not (Counter(got) - Counter(want)), f"{t.path.name}: cut at {off} recovered foreign data"
        outcomes["cut: recovered a part"] += 1
    return outcomes


def _counts(name: str, slow: bool) -> tuple[int, int]:
    if slow:
        return (24, 8) if name in HEAVY else (80, 20)
    return (3, 1) if name in HEAVY else (8, 3)


NAMES = ("ours.mcap", "ours_lz4.bag", "ours_bz2.bag") + REAL + FIXTURES


@pytest.mark.parametrize("name", NAMES)
def test_damaged_files_give_clean_errors_or_undamaged_output(
    targets: dict[str, Target], tmp_path: Path, name: str
) -> None:
    if name not in targets:
        pytest.skip(f"{name} is absent (run `make fixtures`)")
    flips, cuts = _counts(name, slow=False)
    out = run_cases(targets[name], tmp_path, flips, cuts, seed=NAMES.index(name))
    print(name, dict(out))
    assert sum(out.values()) == flips + cuts


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_many_damaged_files(targets: dict[str, Target], tmp_path: Path, name: str) -> None:
    if name not in targets:
        pytest.skip(f"{name} is absent (run `make fixtures`)")
    flips, cuts = _counts(name, slow=True)
    out = run_cases(targets[name], tmp_path, flips, cuts, seed=100 + NAMES.index(name))
    print(name, dict(out))
    assert sum(out.values()) == flips + cuts


def test_a_flipped_mcap_chunk_byte_names_the_chunk(targets: dict[str, Target], tmp_path: Path) -> None:
    """A flip inside the compressed data of the first chunk: the error names its offset; with
    --no-verify the CRC is not checked (zstd may still decode it: then the bytes differ)."""
    from mcap.reader import make_reader

    t = targets["ours.mcap"]
    with t.path.open("rb") as fh:
        first = make_reader(fh).get_summary().chunk_indexes[0]  # type: ignore[union-attr]
    data = bytearray(t.path.read_bytes())
    # inside the chunk's records: past opcode, length and the chunk's fixed fields
    data[first.chunk_start_offset + first.chunk_length - 5] ^= 0x10
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(
        RecordingError,
        match=rf"^{bad}: damaged: chunk at offset "
        rf"{first.chunk_start_offset} \(log times ",
    ):
        read_all(bad)


def test_bag_lz4_chunks_carry_content_checksums(targets: dict[str, Target]) -> None:
    import lz4.frame

    t = targets["ours_lz4.bag"]
    data = t.path.read_bytes()
    a, _ = t.chunk_data[0]
    info = lz4.frame.get_frame_info(data[a : a + 32])
    # as roslz4 writes them (compare the real ros1_tf_example_lz4.bag): independent blocks, content
    # checksum, no content size
    assert info["content_checksum"] and not info["block_linked"] and info["content_size"] == 0


def test_flipped_payload_byte_in_an_lz4_chunk_is_named(targets: dict[str, Target], tmp_path: Path) -> None:
    t = targets["ours_lz4.bag"]
    data = bytearray(t.path.read_bytes())
    a, b = t.chunk_data[1]
    data[(a + b) // 2] ^= 0x01
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=rf"^{bad}: damaged: offset \d+: lz4 data does not decode"):
        read_all(bad)


def test_unparsable_definition_in_an_unindexed_bag_is_a_clean_error(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    path = tmp_path / "u.bag"
    with RecordingWriter(path) as w:
        w.write_observation(observation(rng, 100_000_000))
    data = bytearray(path.read_bytes())
    at = data.find(b"uint32 height", data.find(b"message_definition="))
    data[at : at + 6] = b"uint3$"  # a type name no parser accepts
    at = data.find(b"index_pos=") + len(b"index_pos=")
    data[at : at + 8] = bytes(8)  # as a recorder that crashed leaves it: no index
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    with pytest.raises(
        RecordingError,
        match=rf"^{bad}: connection 0 \(/camera/rgb/image_raw\) has a "
        r"message definition of sensor_msgs/Image that does not parse",
    ):
        open_recording(bad, recover=True)


def test_inspect_check_verifies_the_data_section_crc(targets: dict[str, Target], tmp_path: Path) -> None:
    """A flip in a MessageIndex record (covered by no chunk CRC, unused when reading): messages
    read back identical, but `inspect --check` finds the data-section CRC wrong."""
    from mcap.reader import make_reader
    from typer.testing import CliRunner

    from interseg_cli.cli import app

    t = targets["ours.mcap"]
    with t.path.open("rb") as fh:
        ci = make_reader(fh).get_summary().chunk_indexes[0]  # type: ignore[union-attr]
    data = bytearray(t.path.read_bytes())
    first_index = min(ci.message_index_offsets.values())
    data[first_index + 1 + 8 + 2 + 4 + 3] ^= 0x01  # inside its first (log time, offset) entry
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert read_all(bad) == read_all(t.path)
    res = CliRunner().invoke(app, ["inspect", str(bad), "--check", "--json"])
    assert res.exit_code == 2
    assert res.stderr.startswith(f"error: {bad}: damaged: the data section fails its CRC check")
    assert CliRunner().invoke(app, ["inspect", str(bad), "--check", "--no-verify", "--json"]).exit_code == 0
    assert CliRunner().invoke(app, ["inspect", str(t.path), "--check", "--json"]).exit_code == 0
