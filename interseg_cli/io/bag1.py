"""A streaming walker of ROS1 ``.bag`` files that needs no index: the recovery path.

A recorder that crashes never writes the index at the end of the bag (``index_pos`` stays 0 or
points past the end of the cut file), and rosbags then refuses the file. :func:`scan` walks the
records from the start instead, as ``rosbag reindex`` does, and builds its own index: every
connection, and the place of every message that lies wholly inside the file. That includes the
messages inside a chunk the cut went through: an uncompressed chunk is walked record by record up
to the cut, a bz2 or lz4 chunk is decoded as far as its codec allows (whole bz2 blocks, whole lz4
blocks) and walked up to there. :func:`iter_messages` then reads them back in log-time order,
one chunk in memory at a time (a file is never read whole).

:func:`find_damage` walks the chunks of a bag that does have an index and names the first one
whose bytes do not decode (bz2 block CRCs, lz4 header and content checksums).
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from interseg_cli.io import library_errors
from interseg_cli.io.errors import RecordingError

MAGIC = b"#ROSBAG V2.0\n"
OP_MSG, OP_BAG_HEADER, OP_INDEX, OP_CHUNK, OP_CHUNK_INFO, OP_CONNECTION = 2, 3, 4, 5, 6, 7
MAX_HEADER = 1 << 20
"""A record header longer than this is damage, not data (real headers are a few hundred bytes)."""
OUTSIDE = -1
"""Chunk id of a message stored outside any chunk (ROS1 bag format 1.2 style)."""


class BagDamage(RecordingError):
    """The bytes of a bag do not form the records they claim to (the message names the offset;
    the reader adds the file)."""


@dataclass
class Connection1:
    """One ROS1 connection: topic, type (ROS1 form ``pkg/Name``) and its full message definition."""

    conn: int
    topic: str
    msgtype: str
    msgdef: str
    md5sum: str


@dataclass
class Chunk1:
    """Where one chunk's data lies in the file, and how much of it the file holds."""

    pos: int  # offset of the chunk record
    data_pos: int  # offset of its (compressed) data
    size: int  # data length the record declares
    stored: int  # data bytes present in the file (< size when the cut went through it)
    compression: str

    @property
    def whole(self) -> bool:
        return self.stored == self.size


@dataclass
class ScanResult:
    """Connections, chunks, and one row per readable message (arrays of equal length)."""

    connections: dict[int, Connection1] = field(default_factory=dict)
    chunks: list[Chunk1] = field(default_factory=list)
    times: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    conns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    chunk_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    offsets: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    lengths: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    complete: bool = True  # False when the walk stopped at a record cut short or damaged
    cut: bool = False  # the walk stopped because the file ends inside a record (a cut file)
    stopped: str = ""  # where and why the walk stopped ("" when complete)
    index_pos: int = 0

    def stop(self, why: str, *, cut: bool) -> None:
        self.complete, self.cut, self.stopped = False, cut, why

    @property
    def message_count(self) -> int:
        return int(self.times.size)


def parse_header(buf: bytes | memoryview) -> dict[str, bytes]:
    """ROS1 record header: a sequence of (u32 len, b"name=value") fields."""
    out: dict[str, bytes] = {}
    pos, n = 0, len(buf)
    while pos + 4 <= n:
        (size,) = struct.unpack_from("<I", buf, pos)
        pos += 4
        if pos + size > n:
            raise BagDamage(f"header field of {size} bytes overruns its {n}-byte header")
        entry = bytes(buf[pos : pos + size])
        pos += size
        name, sep, value = entry.partition(b"=")
        if not sep:
            raise BagDamage("header field without '='")
        out[name.decode(errors="replace")] = value
    return out


def _op(header: dict[str, bytes]) -> int:
    op = header.get("op", b"")
    if len(op) != 1:
        raise BagDamage("record header has no op field")
    return op[0]


def _u32(header: dict[str, bytes], name: str) -> int:
    value = header.get(name, b"")
    if len(value) != 4:
        raise BagDamage(f"record header field {name!r} is not 4 bytes")
    return int(struct.unpack("<I", value)[0])


def _time(header: dict[str, bytes]) -> int:
    value = header.get("time", b"")
    if len(value) != 8:
        raise BagDamage("message header field 'time' is not 8 bytes")
    sec, nsec = struct.unpack("<II", value)
    return sec * 1_000_000_000 + nsec


def read_index_pos(path: Path) -> int | None:
    """``index_pos`` of the bag header, or None when the file does not start like a ROS1 bag."""
    with path.open("rb") as fh:
        head = fh.read(4096 + 64)
    if not head.startswith(MAGIC):
        return None
    try:
        rec = next(_walk_buffer(head, len(MAGIC), len(head)), None)
        if rec is None or _op(rec[0]) != OP_BAG_HEADER:
            return None
        value = rec[0].get("index_pos", b"")
        return int(struct.unpack("<Q", value)[0]) if len(value) == 8 else None
    except BagDamage:
        return None


def _walk_buffer(buf: bytes | memoryview, pos: int, end: int) -> Iterator[tuple[dict[str, bytes], int, int]]:
    """(header, data offset, data length) of each whole record in ``buf[pos:end]``; stops
    silently at a record the end of the buffer cuts short."""
    while pos + 4 <= end:
        (hlen,) = struct.unpack_from("<I", buf, pos)
        if hlen > MAX_HEADER:
            raise BagDamage(f"record header of {hlen} bytes")
        if pos + 4 + hlen + 4 > end:
            return
        header = parse_header(buf[pos + 4 : pos + 4 + hlen])
        (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
        start = pos + 8 + hlen
        if start + dlen > end:
            return
        yield header, start, dlen
        pos = start + dlen


def decompress(kind: str, data: bytes, whole: bool) -> bytes:
    """The chunk data ``data`` decoded; of a chunk cut short (``whole`` False), the prefix its
    codec can decode (whole bz2 / lz4 blocks). Damaged bytes raise BagDamage."""
    try:
        if kind == "none":
            return data
        if kind == "bz2":
            return bz2.decompress(data) if whole else bz2.BZ2Decompressor().decompress(data)
        if kind == "lz4":
            import lz4.frame

            if whole:
                return bytes(lz4.frame.decompress(data))
            return bytes(lz4.frame.LZ4FrameDecompressor().decompress(data))
    except library_errors.DECOMPRESSION as err:
        raise BagDamage(f"{kind} data does not decode ({err})") from err
    raise BagDamage(f"unknown chunk compression {kind!r}")


def _connection(header: dict[str, bytes], data: bytes | memoryview) -> Connection1:
    info = parse_header(data)
    return Connection1(
        conn=_u32(header, "conn"),
        topic=header.get("topic", info.get("topic", b"")).decode(errors="replace"),
        msgtype=info.get("type", b"").decode(errors="replace"),
        msgdef=info.get("message_definition", b"").decode(errors="replace"),
        md5sum=info.get("md5sum", b"").decode(errors="replace"),
    )


class _Index:
    """Accumulates message rows during a scan (plain lists, turned into arrays at the end)."""

    def __init__(self) -> None:
        self.rows: list[tuple[int, int, int, int, int]] = []  # time, conn, chunk id, offset, length


def scan(path: Path) -> ScanResult:
    """Every connection and the place of every message wholly inside the bag (see the module
    docstring); reads one record (at most one chunk) at a time."""
    res = ScanResult()
    index = _Index()
    size = path.stat().st_size
    with path.open("rb") as fh:
        if fh.read(len(MAGIC)) != MAGIC:
            res.stop("not a ROS1 bag (bad magic)", cut=False)
            return _finish(res, index)
        pos = len(MAGIC)
        while pos < size:
            try:
                pos = _scan_record(fh, pos, size, res, index)
            except BagDamage as err:
                res.stop(f"offset {pos}: {err}", cut=False)
                break
            if not res.complete:
                break
    return _finish(res, index)


def _scan_record(fh: BinaryIO, pos: int, size: int, res: ScanResult, index: _Index) -> int:
    """Take the record at ``pos``; returns the offset of the next one (sets ``res.complete``
    False at a record the end of the file cuts short)."""
    fh.seek(pos)
    raw = fh.read(4)
    if len(raw) < 4:
        res.stop(f"offset {pos}: record cut short", cut=True)
        return size
    (hlen,) = struct.unpack("<I", raw)
    if hlen > MAX_HEADER:
        raise BagDamage(f"record header of {hlen} bytes")
    head = fh.read(hlen + 4)
    if len(head) < hlen + 4:
        res.stop(f"offset {pos}: record header cut short", cut=True)
        return size
    header = parse_header(head[:hlen])
    (dlen,) = struct.unpack_from("<I", head, hlen)
    data_pos = pos + 8 + hlen
    stored = min(dlen, size - data_pos)
    op = _op(header)
    if op == OP_CHUNK:
        chunk = Chunk1(
            pos, data_pos, dlen, stored, header.get("compression", b"none").decode(errors="replace")
        )
        cid = len(res.chunks)
        res.chunks.append(chunk)
        inner = decompress(chunk.compression, fh.read(stored), chunk.whole)
        declared = header.get("size", b"")
        full_size = struct.unpack("<I", declared)[0] if len(declared) == 4 else None
        walked_to = 0
        for ih, ipos, ilen in _walk_buffer(inner, 0, len(inner)):
            _take(res, index, ih, inner[ipos : ipos + ilen], cid, ipos, ilen)
            walked_to = ipos + ilen
        if not chunk.whole:
            res.stop(
                f"offset {pos}: chunk cut short ({stored} of {dlen} bytes in the file, "
                f"{len(inner)} bytes decodable)",
                cut=True,
            )
        elif walked_to != len(inner) or (full_size is not None and full_size != len(inner)):
            raise BagDamage(f"chunk at offset {pos}: its records do not fill its {len(inner)} bytes")
        return data_pos + dlen
    if stored < dlen:
        res.stop(f"offset {pos}: record cut short", cut=True)
        return size
    if op in (OP_MSG, OP_CONNECTION, OP_BAG_HEADER):
        data = fh.read(dlen)
        _take(res, index, header, data, OUTSIDE, data_pos, dlen)
        if op == OP_BAG_HEADER:
            value = header.get("index_pos", b"")
            res.index_pos = int(struct.unpack("<Q", value)[0]) if len(value) == 8 else 0
    elif op not in (OP_INDEX, OP_CHUNK_INFO):
        raise BagDamage(f"unknown record op {op}")
    return data_pos + dlen


def _take(
    res: ScanResult,
    index: _Index,
    header: dict[str, bytes],
    data: bytes | memoryview,
    chunk_id: int,
    offset: int,
    length: int,
) -> None:
    """Keep a connection or the place of a message (inside or outside a chunk)."""
    op = _op(header)
    if op == OP_CONNECTION:
        c = _connection(header, data)
        res.connections.setdefault(c.conn, c)
    elif op == OP_MSG:
        index.rows.append((_time(header), _u32(header, "conn"), chunk_id, offset, length))
    elif op not in (OP_BAG_HEADER, OP_INDEX, OP_CHUNK_INFO):
        raise BagDamage(f"unknown record op {op} inside a chunk")


def _finish(res: ScanResult, index: _Index) -> ScanResult:
    """Rows of messages whose connection is known, sorted by log time (then file order)."""
    rows = np.asarray(index.rows, np.int64).reshape(-1, 5)
    rows = rows[np.isin(rows[:, 1], np.fromiter(res.connections, np.int64))]
    rows = rows[np.argsort(rows[:, 0], kind="stable")]
    res.times, res.conns, res.chunk_ids, res.offsets, res.lengths = (rows[:, i].copy() for i in range(5))
    return res


def iter_messages(
    path: Path, res: ScanResult, wanted: set[int] | None = None
) -> Iterator[tuple[int, int, bytes]]:
    """(log time ns, connection id, raw payload) of the scanned messages in log-time order;
    ``wanted``: connection ids to read (None: all). Holds one decoded chunk at a time."""
    keep = np.ones(res.times.size, bool) if wanted is None else np.isin(res.conns, list(wanted))
    current, inner = -2, b""
    with path.open("rb") as fh:
        for i in np.flatnonzero(keep):
            cid, off, n = int(res.chunk_ids[i]), int(res.offsets[i]), int(res.lengths[i])
            if cid == OUTSIDE:
                fh.seek(off)
                raw = fh.read(n)
            else:
                if cid != current:
                    c = res.chunks[cid]
                    fh.seek(c.data_pos)
                    inner, current = decompress(c.compression, fh.read(c.stored), c.whole), cid
                raw = inner[off : off + n]
            yield int(res.times[i]), int(res.conns[i]), raw


def find_damage(path: Path) -> str | None:
    """Where the first record (or chunk) of ``path`` whose data does not decode or whose records
    do not parse lies, as "offset N: why"; None when every record walks cleanly up to the end
    of the file or to a cut (a cut is truncation, not damage)."""
    res = scan(path)
    if res.complete or res.cut:
        return None
    return res.stopped
