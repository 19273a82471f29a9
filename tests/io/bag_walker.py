"""An independent ROS1 record walker for the recovery tests (written from the rosbag v2.0 format
spec, sharing no code with interseg_cli.io.bag1): which messages lie wholly inside a cut file."""

from __future__ import annotations

import bz2
import struct


def _fields(header: bytes) -> dict[str, bytes]:
    out, i = {}, 0
    while i < len(header):
        (n,) = struct.unpack_from("<I", header, i)
        key, _, value = header[i + 4 : i + 4 + n].partition(b"=")
        out[key.decode()] = value
        i += 4 + n
    return out


def _records(buf: bytes):
    i = 0
    while i + 4 <= len(buf):
        (hl,) = struct.unpack_from("<I", buf, i)
        if i + 8 + hl > len(buf):
            return
        h = _fields(buf[i + 4 : i + 4 + hl])
        (dl,) = struct.unpack_from("<I", buf, i + 4 + hl)
        body = buf[i + 8 + hl : i + 8 + hl + dl]
        yield h, body, len(body) == dl
        i += 8 + hl + dl


def _inflate(kind: bytes, data: bytes, whole: bool) -> bytes:
    """A chunk's records; of a cut chunk, the prefix the codec's streaming decoder yields."""
    import lz4.frame

    if kind == b"none":
        return data
    if kind == b"bz2":
        return bz2.decompress(data) if whole else bz2.BZ2Decompressor().decompress(data)
    return lz4.frame.decompress(data) if whole else lz4.frame.LZ4FrameDecompressor().decompress(data)


def whole_messages(data: bytes) -> list[tuple[str, int, bytes]]:
    """(topic, stamp ns, payload) of every message record wholly inside ``data`` (a bag's bytes,
    maybe cut), inside chunks or not, whose connection record is also inside; file order."""
    conns: dict[int, str] = {}
    found: list[tuple[int, int, bytes]] = []

    def take(h: dict[str, bytes], body: bytes) -> None:
        op = h["op"][0]
        if op == 7:
            conns.setdefault(struct.unpack("<I", h["conn"])[0], h["topic"].decode())
        elif op == 2:
            sec, nsec = struct.unpack("<II", h["time"])
            found.append((struct.unpack("<I", h["conn"])[0], sec * 10**9 + nsec, body))

    for h, body, complete in _records(data[13:]):
        if h["op"][0] == 5:
            for ih, ibody, icomplete in _records(_inflate(h["compression"], body, complete)):
                if icomplete:
                    take(ih, ibody)
        elif complete:
            take(h, body)
    return [(conns[c], t, b) for c, t, b in found if c in conns]


def cut_offsets(size: int, n: int = 12, seed: int = 0) -> list[int]:
    """``n`` distinct cut offsets spread over the file past its 4 KiB bag header record, half
    evenly spaced and half drawn from a seeded generator."""
    import numpy as np

    lo = 4200
    even = np.linspace(lo, size - 1, n // 2 + 2)[1:-1].astype(int)
    drawn = np.random.default_rng(seed).integers(lo, size - 1, n - even.size)
    return sorted({int(x) for x in np.concatenate([even, drawn])})
