"""A sequential scanner of ROS1 ``.bag`` files that needs no index: the recovery path.

A recorder that crashes never writes the index at the end of the bag (``index_pos`` stays 0 or
points past the end of the cut file), and rosbags then refuses the file. This scanner walks the
records from the start instead, keeps every message of every chunk that is complete (a chunk cut
in the middle cannot be decompressed) and every connection it saw, and stops at the first record
that is cut short.
"""

from __future__ import annotations

import bz2
import struct
from interseg_cli.io import library_errors
from interseg_cli.io.errors import DecodeError
from dataclasses import dataclass, field
from pathlib import Path

MAGIC = b"#ROSBAG V2.0\n"
OP_MSG, OP_BAG_HEADER, OP_INDEX, OP_CHUNK, OP_CHUNK_INFO, OP_CONNECTION = 2, 3, 4, 5, 6, 7


@dataclass
class Connection1:
    """One ROS1 connection: topic, type (ROS1 form ``pkg/Name``) and its full message definition."""

    conn: int
    topic: str
    msgtype: str
    msgdef: str
    md5sum: str


@dataclass
class ScanResult:
    connections: dict[int, Connection1] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # (time_ns, conn, raw)
    complete: bool = True  # False when the scan stopped at a record cut short
    index_pos: int = 0


def parse_header(buf: bytes | memoryview) -> dict[str, bytes]:
    """ROS1 record header: a sequence of (u32 len, b"name=value") fields."""
    out: dict[str, bytes] = {}
    pos, n = 0, len(buf)
    while pos + 4 <= n:
        (size,) = struct.unpack_from("<I", buf, pos)
        pos += 4
        entry = bytes(buf[pos : pos + size])
        pos += size
        name, _, value = entry.partition(b"=")
        out[name.decode()] = value
    return out


def _records(buf: bytes | memoryview, pos: int, end: int):
    """Yield (header, data, next_pos) of each whole record in buf[pos:end]; stop at a cut one
    by yielding None."""
    while pos < end:
        if pos + 4 > end:
            yield None
            return
        (hlen,) = struct.unpack_from("<I", buf, pos)
        if pos + 4 + hlen + 4 > end:
            yield None
            return
        header = parse_header(buf[pos + 4 : pos + 4 + hlen])
        (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
        start = pos + 8 + hlen
        if start + dlen > end:
            yield None
            return
        yield header, buf[start : start + dlen], start + dlen
        pos = start + dlen


def read_index_pos(path: Path) -> int | None:
    """``index_pos`` of the bag header, or None when the file does not start like a ROS1 bag."""
    with path.open("rb") as fh:
        head = fh.read(4096 + 64)
    if not head.startswith(MAGIC):
        return None
    for rec in _records(head, len(MAGIC), len(head)):
        if rec is None:
            return None
        header = rec[0]
        if header.get("op") == bytes([OP_BAG_HEADER]):
            return struct.unpack("<Q", header["index_pos"])[0]
        return None
    return None


def _decompress(kind: str, data: bytes | memoryview) -> bytes:
    if kind == "none":
        return bytes(data)
    if kind == "bz2":
        return bz2.decompress(data)
    if kind == "lz4":
        import lz4.frame

        return lz4.frame.decompress(bytes(data))
    raise DecodeError(f"unknown chunk compression {kind!r}")


def _connection(header: dict[str, bytes], data: bytes | memoryview) -> Connection1:
    info = parse_header(data)
    return Connection1(
        conn=struct.unpack("<I", header["conn"])[0],
        topic=header.get("topic", info.get("topic", b"")).decode(),
        msgtype=info.get("type", b"").decode(),
        msgdef=info.get("message_definition", b"").decode(),
        md5sum=info.get("md5sum", b"").decode(),
    )


def scan(path: Path) -> ScanResult:
    """Every connection and every message in a whole chunk (or outside chunks) of the bag."""
    buf = path.read_bytes()
    res = ScanResult()
    if not buf.startswith(MAGIC):
        res.complete = False
        return res
    view = memoryview(buf)
    for rec in _records(view, len(MAGIC), len(buf)):
        if rec is None:
            res.complete = False
            break
        header, data, _ = rec
        op = _take(res, header, data)
        if op == OP_BAG_HEADER:
            res.index_pos = struct.unpack("<Q", header["index_pos"])[0]
        elif op == OP_CHUNK:
            try:
                inner = _decompress(header["compression"].decode(), data)
            except (DecodeError, *library_errors.DECOMPRESSION):  # a corrupt chunk: keep what came before it
                res.complete = False
                break
            for irec in _records(inner, 0, len(inner)):
                if irec is None:
                    res.complete = False
                    break
                _take(res, irec[0], irec[1])
    # messages of connections never defined cannot be decoded
    res.messages = [m for m in res.messages if m[1] in res.connections]
    res.messages.sort(key=lambda m: m[0])
    return res


def _take(res: ScanResult, header: dict[str, bytes], data: bytes | memoryview) -> int:
    """Keep a connection or message record (inside or outside a chunk); returns the opcode."""
    op = header.get("op", b"\x00")[0]
    if op == OP_CONNECTION:
        c = _connection(header, data)
        res.connections.setdefault(c.conn, c)
    elif op == OP_MSG:
        sec, nsec = struct.unpack("<II", header["time"])
        res.messages.append((sec * 1_000_000_000 + nsec, struct.unpack("<I", header["conn"])[0], bytes(data)))
    return op
