"""rosbags message objects -> the plain dataclasses of :mod:`.types` (the reader's codec).

Works for ROS1 and ROS2 objects alike (rosbags normalises times; CameraInfo spells its matrices
``D/K/R/P`` in ROS1 and ``d/k/r/p`` in ROS2; TF is ``tf/tfMessage`` or ``tf2_msgs/TFMessage``).
Types with no decoder here are passed through as the raw rosbags object.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from interseg_cli.io.errors import DecodeError
from interseg_cli.io.images import decode_compressed, decode_image
from interseg_cli.io.types import (
    PRIMITIVES,
    ActionEvent,
    CameraInfo,
    ObjectContacts,
    PointCloud,
    Transform,
)
from interseg_cli.io.typestore import stamp_to_ns

# sensor_msgs/PointField datatypes -> numpy base types
_FIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def decode_cloud(msg: Any, where: str = "cloud") -> PointCloud:
    """PointCloud2 -> PointCloud: any field order, point_step/row_step padding, either byte order,
    x/y/z of any float type, colour from a packed ``rgb``/``rgba`` (float32 or uint32 bits) field or
    separate ``r``, ``g``, ``b`` fields. Organised (height > 1) clouds keep their (H, W) grid."""
    m = msg
    h, w = int(m.height), int(m.width)
    ps, rs = int(m.point_step), int(m.row_step)
    data = np.asarray(m.data, np.uint8).reshape(-1)
    order: Literal[">", "<"] = ">" if m.is_bigendian else "<"
    fields = {f.name: f for f in m.fields}
    names, formats, offsets = [], [], []
    for f in m.fields:
        if f.datatype not in _FIELD_TYPES:
            raise DecodeError(f"{where}: PointCloud2 field {f.name!r} has unknown datatype {f.datatype}")
        base = np.dtype(_FIELD_TYPES[f.datatype]).newbyteorder(order)
        count = max(int(f.count), 1)
        if f.offset + base.itemsize * count > ps:
            raise DecodeError(
                f"{where}: PointCloud2 field {f.name!r} (offset {f.offset}) does not fit in point_step {ps}"
            )
        if f.name in names:
            continue
        names.append(f.name)
        formats.append(base if count == 1 else (base, (count,)))
        offsets.append(int(f.offset))
    if data.size != rs * h or ps * w > rs:
        raise DecodeError(
            f"{where}: PointCloud2 fields do not match its data length: {w}x{h} points "
            f"of point_step {ps}, row_step {rs} need {rs * h} bytes, data has {data.size}"
        )
    for axis in "xyz":
        if axis not in fields:
            raise DecodeError(f"{where}: PointCloud2 has no {axis!r} field (fields: {', '.join(names)})")
    dt = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": ps})
    rows = data.reshape(h, rs)[:, : ps * w] if h else data[:0].reshape(0, 0)
    rec = np.ascontiguousarray(rows).view(dt).reshape(h * w) if h and w else np.zeros(0, dt)
    xyz = np.stack([rec[a].astype(np.float32) for a in "xyz"], axis=-1)
    rgb = None
    packed = "rgb" if "rgb" in fields else "rgba" if "rgba" in fields else None
    if packed is not None:
        bits = np.ascontiguousarray(rec[packed])
        if bits.dtype.itemsize != 4:
            raise DecodeError(
                f"{where}: PointCloud2 field {packed!r} is {bits.dtype.itemsize} bytes, "
                "expected a 4-byte packed colour"
            )
        u = bits.view(np.dtype("u4").newbyteorder(order)).astype(np.uint32)  # the bits, not the value
        rgb = np.stack([(u >> 16) & 255, (u >> 8) & 255, u & 255], axis=-1).astype(np.uint8)
    elif all(c in fields for c in "rgb"):
        rgb = np.stack([rec[c] for c in "rgb"], axis=-1).astype(np.uint8)
    if h > 1:
        xyz = xyz.reshape(h, w, 3)
        rgb = rgb.reshape(h, w, 3) if rgb is not None else None
    return PointCloud(stamp_to_ns(m.header.stamp), m.header.frame_id, xyz, rgb)


def decode_camera_info(msg: Any, where: str = "camera_info") -> CameraInfo:
    """CameraInfo (either spelling) -> CameraInfo with K (3, 3), D (n,), R (3, 3), P (3, 4)."""

    def get(name: str, size: int | None) -> np.ndarray:
        v = getattr(msg, name, None)
        if v is None:
            v = getattr(msg, name.lower())
        a = np.asarray(v, np.float64).reshape(-1)
        if size is not None and a.size != size:
            raise DecodeError(f"{where}: CameraInfo {name} has {a.size} values, expected {size}")
        return a

    m = msg
    return CameraInfo(
        stamp_to_ns(m.header.stamp),
        m.header.frame_id,
        int(m.width),
        int(m.height),
        str(m.distortion_model),
        get("K", 9).reshape(3, 3),
        get("D", None),
        get("R", 9).reshape(3, 3),
        get("P", 12).reshape(3, 4),
    )


def decode_tf(msg: Any, static: bool = False) -> list[Transform]:
    """tf/tfMessage or tf2_msgs/TFMessage -> one Transform (parent_T_child) per entry."""
    out = []
    for t in msg.transforms:
        tr, q = t.transform.translation, t.transform.rotation
        out.append(
            Transform(
                stamp_to_ns(t.header.stamp),
                t.header.frame_id,
                t.child_frame_id,
                np.array([tr.x, tr.y, tr.z], np.float64),
                np.array([q.x, q.y, q.z, q.w], np.float64),
                static,
            )
        )
    return out


def decode_action(msg: Any) -> ActionEvent:
    """interseg_msgs/msg/ActionEvent -> ActionEvent, probabilities reordered to PRIMITIVES."""
    m = msg
    probs = np.asarray(m.probabilities, np.float64).reshape(-1)
    names = list(m.primitives)
    if probs.size and names and names != list(PRIMITIVES):
        by_name = dict(zip(names, probs))
        probs = np.array([by_name.get(p, 0.0) for p in PRIMITIVES])
    t = m.target
    return ActionEvent(
        stamp_to_ns(m.header.stamp),
        stamp_to_ns(m.end_stamp),
        m.header.frame_id,
        str(m.primitive),
        np.array([t.x, t.y, t.z]),
        float(m.push_distance),
        str(m.policy),
        int(m.episode),
        int(m.step),
        probs,
        int(m.label),
        bool(m.success),
        int(m.target_object),
        str(m.message),
    )


def decode_contacts(msg: Any) -> ObjectContacts:
    m = msg
    poses = np.array(
        [
            [
                p.position.x,
                p.position.y,
                p.position.z,
                p.orientation.x,
                p.orientation.y,
                p.orientation.z,
                p.orientation.w,
            ]
            for p in m.poses
        ],
        np.float64,
    ).reshape(-1, 7)
    return ObjectContacts(
        stamp_to_ns(m.header.stamp),
        m.header.frame_id,
        np.asarray(m.object_ids, np.int64),
        np.asarray(m.pairs, np.int64).reshape(-1, 2),
        np.asarray(m.removed, np.int64),
        poses,
    )


DECODERS: dict[str, Callable[[object, str], object]] = {
    "sensor_msgs/msg/Image": decode_image,
    "sensor_msgs/msg/CompressedImage": decode_compressed,
    "sensor_msgs/msg/PointCloud2": decode_cloud,
    "sensor_msgs/msg/CameraInfo": decode_camera_info,
    "tf2_msgs/msg/TFMessage": lambda m, topic: decode_tf(m, static=topic.endswith("tf_static")),
    "tf/msg/tfMessage": lambda m, topic: decode_tf(m, static=topic.endswith("tf_static")),
    "interseg_msgs/msg/ActionEvent": lambda m, topic: decode_action(m),
    "interseg_msgs/msg/ObjectContacts": lambda m, topic: decode_contacts(m),
}
"""ROS2-form type name -> decoder(msg, topic). Other types are passed through raw."""


def decode(msgtype: str, msg: object, topic: str) -> object:
    """Decode one message of ``msgtype`` (ROS2 form) received on ``topic``."""
    fn = DECODERS.get(msgtype)
    if fn is None:
        return msg
    try:
        return fn(msg, topic)
    except DecodeError:
        raise
    except (AttributeError, ValueError, TypeError) as err:
        raise DecodeError(
            f"{topic}: cannot decode {msgtype}: {str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__}"
        ) from err
