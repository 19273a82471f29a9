"""Decode sensor_msgs/Image and sensor_msgs/CompressedImage into :class:`~.types.Image`.

Decoded forms (what every consumer sees, and what the writer takes):
colour (rgb8, bgr8, rgba8, bgra8, 8UC3 = bgr8, 8UC4 = bgra8, bayer_*8, yuv422) -> (H, W, 3) uint8
RGB, alpha dropped; mono8 / 8UC1 -> (H, W) uint8; mono16 / 16UC1 -> (H, W) uint16 as stored (mm for
depth); 32FC1 -> (H, W) float32. ``step`` row padding and ``is_bigendian`` are honoured. Arrays are
fresh, writable, native-endian copies: they never alias the recording's buffers.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from interseg_cli.io.errors import DecodeError
from interseg_cli.io.types import Image
from interseg_cli.io.typestore import stamp_to_ns

# encoding -> (channels, numpy base dtype)
_LAYOUT: dict[str, tuple[int, str]] = {
    "rgb8": (3, "u1"),
    "bgr8": (3, "u1"),
    "rgba8": (4, "u1"),
    "bgra8": (4, "u1"),
    "8UC3": (3, "u1"),
    "8UC4": (4, "u1"),
    "mono8": (1, "u1"),
    "8UC1": (1, "u1"),
    "mono16": (1, "u2"),
    "16UC1": (1, "u2"),
    "32FC1": (1, "f4"),
    "bayer_rggb8": (1, "u1"),
    "bayer_bggr8": (1, "u1"),
    "bayer_gbrg8": (1, "u1"),
    "bayer_grbg8": (1, "u1"),
    "yuv422": (2, "u1"),
    "uyvy": (2, "u1"),
    "yuv422_yuy2": (2, "u1"),
    "yuyv": (2, "u1"),
}
_BAYER = {
    "bayer_rggb8": cv2.COLOR_BayerRGGB2RGB,
    "bayer_bggr8": cv2.COLOR_BayerBGGR2RGB,
    "bayer_gbrg8": cv2.COLOR_BayerGBRG2RGB,
    "bayer_grbg8": cv2.COLOR_BayerGRBG2RGB,
}
_YUV = {
    "yuv422": cv2.COLOR_YUV2RGB_UYVY,
    "uyvy": cv2.COLOR_YUV2RGB_UYVY,
    "yuv422_yuy2": cv2.COLOR_YUV2RGB_YUY2,
    "yuyv": cv2.COLOR_YUV2RGB_YUY2,
}
SUPPORTED_ENCODINGS: tuple[str, ...] = tuple(_LAYOUT)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def decode_pixels(
    encoding: str,
    height: int,
    width: int,
    step: int,
    bigendian: bool,
    data: np.ndarray | bytes,
    where: str = "image",
) -> np.ndarray:
    """Raw ``sensor_msgs/Image`` fields -> the decoded array (see the module docstring)."""
    if encoding not in _LAYOUT:
        raise DecodeError(
            f"{where}: unknown image encoding {encoding!r} (supported: {', '.join(SUPPORTED_ENCODINGS)})"
        )
    chans, base = _LAYOUT[encoding]
    dtype = np.dtype(base).newbyteorder(">" if bigendian else "<")
    row = width * chans * dtype.itemsize
    buf = np.frombuffer(data, np.uint8) if not isinstance(data, np.ndarray) else data.reshape(-1)
    if step < row or buf.size < step * (height - 1) + row:
        raise DecodeError(
            f"{where}: {encoding} {width}x{height} needs step >= {row} and "
            f"{step * height} bytes, message has step {step} and {buf.size} bytes"
        )
    if height == 0 or width == 0:
        return np.zeros((height, width, 3) if chans >= 3 else (height, width), dtype.newbyteorder("="))
    if step == row:
        rows = buf[: height * row].reshape(height, row)
    elif buf.size >= step * height:
        rows = buf[: step * height].reshape(height, step)[:, :row]
    else:  # the last row's padding was left out: legal enough to accept
        rows = np.lib.stride_tricks.as_strided(buf, (height, row), (step, 1))
    px = rows.view(dtype).reshape((height, width, chans) if chans > 1 else (height, width))
    if encoding in _BAYER:
        return cv2.cvtColor(np.ascontiguousarray(px), _BAYER[encoding])
    if encoding in _YUV:
        return cv2.cvtColor(np.ascontiguousarray(px), _YUV[encoding])
    if encoding in ("bgr8", "8UC3", "bgra8", "8UC4"):
        px = px[..., 2::-1]
    elif chans == 4:
        px = px[..., :3]
    out = np.empty(px.shape, dtype.newbyteorder("="))
    out[...] = px  # one pass: copy, drop padding/alpha, swap channels and byte order
    return out


def decode_image(msg: Any, where: str = "image") -> Image:
    """A rosbags ``sensor_msgs/Image`` object -> :class:`Image` (array in decoded form)."""
    m = msg  # duck-typed: header, height, width, encoding, is_bigendian, step, data
    arr = decode_pixels(
        m.encoding,
        int(m.height),
        int(m.width),
        int(m.step),
        bool(m.is_bigendian),
        m.data,
        where,
    )
    return Image(stamp_to_ns(m.header.stamp), m.header.frame_id, m.encoding, arr)


def decode_compressed(msg: Any, where: str = "image") -> Image:
    """A ``sensor_msgs/CompressedImage`` (jpeg, png, or compressedDepth with its 12-byte header)
    -> :class:`Image` whose ``encoding`` is the decoded raw equivalent: rgb8 (colour), mono8,
    mono16, or for compressedDepth the original 16UC1 / 32FC1 (float metres, NaN = none)."""
    fmt = str(msg.format)
    data = np.asarray(msg.data, np.uint8).reshape(-1)
    stamp, frame = stamp_to_ns(msg.header.stamp), msg.header.frame_id
    if "compresseddepth" in fmt.lower():
        return Image(stamp, frame, *_decode_compressed_depth(fmt, data, where))
    img: np.ndarray | None = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise DecodeError(f"{where}: CompressedImage ({fmt!r}) is not a decodable jpeg/png")
    if img.ndim == 2:
        return Image(stamp, frame, "mono16" if img.dtype == np.uint16 else "mono8", img)
    if img.dtype != np.uint8:
        img = (img >> 8).astype(np.uint8)
    code = cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return Image(stamp, frame, "rgb8", cv2.cvtColor(img, code))


def _decode_compressed_depth(fmt: str, data: np.ndarray, where: str) -> tuple[str, np.ndarray]:
    enc = fmt.split(";")[0].strip() or "16UC1"
    raw = data.tobytes()
    start = raw.find(PNG_MAGIC, 0, 64)
    if start < 0:
        raise DecodeError(f"{where}: compressedDepth ({fmt!r}) holds no png (rvl is not supported)")
    params = np.frombuffer(raw[4:12], "<f4") if start >= 12 else np.zeros(2, np.float32)
    img = cv2.imdecode(np.frombuffer(raw, np.uint8, offset=start), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2:
        raise DecodeError(f"{where}: compressedDepth ({fmt!r}) png does not decode to one channel")
    if enc == "32FC1":
        qa, qb = float(params[0]), float(params[1])
        inv = img.astype(np.float32)
        with np.errstate(divide="ignore"):
            depth = np.where(img > 0, qa / (inv - qb), np.nan).astype(np.float32)
        return "32FC1", depth
    if enc not in ("16UC1", "mono16"):
        raise DecodeError(f"{where}: compressedDepth of unknown encoding {enc!r} (16UC1, 32FC1)")
    return "16UC1", img.astype(np.uint16, copy=False)


def depth_to_metres(image: Image) -> np.ndarray:
    """(H, W) float32 metres, NaN = no reading, from a 16UC1/mono16 (mm, 0 = none) or 32FC1 (m)
    depth image; non-positive and non-finite readings become NaN."""
    a = image.array
    if image.encoding in ("16UC1", "mono16") and a.dtype == np.uint16:
        out = a.astype(np.float32) / np.float32(1000.0)  # correctly rounded: mm/1000 exactly as float32
        out[a == 0] = np.nan
        return out
    if image.encoding == "32FC1" and a.dtype == np.float32:
        out = a.astype(np.float32, copy=True)
        out[~(np.isfinite(out) & (out > 0))] = np.nan
        return out
    raise DecodeError(
        f"{image.frame_id or 'depth'}: image with encoding {image.encoding!r} "
        f"({a.dtype}) is not a depth image (16UC1 mm or 32FC1 m)"
    )
