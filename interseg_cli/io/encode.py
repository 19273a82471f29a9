"""Our dataclasses -> rosbags message objects (the writer's half of the codec).

Everything here builds messages of a given typestore (ROS1 Noetic or ROS2 Humble + our types), so
the same code serves ``.bag`` and ``.mcap`` writing. Decoded forms are those of :mod:`.types`:
colour images arrive as (H, W, 3) uint8 RGB whatever the wire encoding.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import cv2
import numpy as np
from rosbags.typesys.store import Typestore

from interseg_cli.io.errors import RecordingError
from interseg_cli.io.types import (
    PRIMITIVES,
    ActionEvent,
    CameraInfo,
    Image,
    ObjectContacts,
    PointCloud,
    Transform,
)
from interseg_cli.io.typestore import ns_to_sec_nsec

FLOAT32 = 7  # sensor_msgs/PointField datatype
COLOUR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8")
BAYER_PATTERNS = {"bayer_rggb8": "RGGB", "bayer_bggr8": "BGGR", "bayer_gbrg8": "GBRG", "bayer_grbg8": "GRBG"}


def _new(ts: Typestore, typename: str, /, **kw: object) -> object:
    # the generated message classes take their fields as keyword arguments
    make: Callable[..., object] = ts.types[typename]
    return make(**kw)


def time_msg(ts: Typestore, ns: int) -> object:
    sec, nsec = ns_to_sec_nsec(ns)
    return _new(ts, "builtin_interfaces/msg/Time", sec=sec, nanosec=nsec)


def header(ts: Typestore, stamp_ns: int, frame_id: str) -> object:
    """std_msgs/Header (ROS1's has a ``seq``, left 0: nothing reads it)."""
    kw: dict[str, object] = {"stamp": time_msg(ts, stamp_ns), "frame_id": frame_id}
    if "seq" in ts.types["std_msgs/msg/Header"].__dataclass_fields__:  # type: ignore[attr-defined]
        kw["seq"] = 0
    return _new(ts, "std_msgs/msg/Header", **kw)


def mosaic(rgb: np.ndarray, pattern: str) -> np.ndarray:
    """(H, W) uint8 Bayer mosaic of an (H, W, 3) RGB image; ``pattern`` like "RGGB" (row-major 2x2)."""
    out = np.empty(rgb.shape[:2], np.uint8)
    chan = {"R": 0, "G": 1, "B": 2}
    for k, c in enumerate(pattern):
        dy, dx = divmod(k, 2)
        out[dy::2, dx::2] = rgb[dy::2, dx::2, chan[c]]
    return out


def image_wire(image: Image, topic: str = "") -> tuple[int, int, int, np.ndarray]:
    """(height, width, step, data (N,) uint8) of ``image`` on the wire, little-endian.

    ``image.encoding`` decides the format; ``image.array`` must be in its decoded form.
    rgba8/bgra8 are written with opaque alpha (255): the decoded form carries no alpha.
    """
    a = np.asarray(image.array)
    enc = image.encoding
    where = f"{topic or 'image'} ({enc})"

    def need(shape_ok: bool, dtype: type) -> None:
        if not shape_ok or a.dtype != dtype:
            raise RecordingError(f"{where}: cannot write array {a.shape} {a.dtype} as {enc}")

    if enc in COLOUR_ENCODINGS:
        need(a.ndim == 3 and a.shape[2] == 3, np.uint8)
        px = a[..., ::-1] if enc.startswith("bgr") else a
        if enc.endswith("a8"):
            px = np.concatenate([px, np.full(a.shape[:2] + (1,), 255, np.uint8)], axis=2)
    elif enc in BAYER_PATTERNS:
        need(a.ndim == 3 and a.shape[2] == 3, np.uint8)
        px = mosaic(a, BAYER_PATTERNS[enc])
    elif enc in ("mono8", "8UC1"):
        need(a.ndim == 2, np.uint8)
        px = a
    elif enc in ("mono16", "16UC1"):
        need(a.ndim == 2, np.uint16)
        px = a.astype("<u2", copy=False)
    elif enc == "32FC1":
        need(a.ndim == 2, np.float32)
        px = a.astype("<f4", copy=False)
    else:
        raise RecordingError(f"{where}: cannot write image encoding {enc!r}")
    px = np.ascontiguousarray(px)
    h, w = a.shape[:2]
    return h, w, px.nbytes // max(h, 1), px.reshape(-1).view(np.uint8)


def image_msg(ts: Typestore, image: Image, topic: str = "") -> object:
    h, w, step, data = image_wire(image, topic)
    return _new(
        ts,
        "sensor_msgs/msg/Image",
        header=header(ts, image.stamp_ns, image.frame_id),
        height=h,
        width=w,
        encoding=image.encoding,
        is_bigendian=0,
        step=step,
        data=data,
    )


def compressed_image_msg(ts: Typestore, image: Image, fmt: str = "png", topic: str = "") -> object:
    """sensor_msgs/CompressedImage as image_transport writes it: png/jpeg of colour or mono, or
    ``compressedDepth`` (12-byte config header + 16-bit png) for 16UC1 / 32FC1 depth."""
    a = np.asarray(image.array)
    enc = image.encoding
    if fmt == "compressedDepth":
        if enc in ("16UC1", "mono16"):
            body, params, kind = a.astype(np.uint16), (0.0, 0.0), 1  # PNG of raw millimetres
        elif enc == "32FC1":
            # inverse-depth quantisation of compressed_depth_image_transport with its defaults
            # (depth_quantization 100, depth_max 10 m): inv = A / depth + B.
            qa = 100.0 * (100.0 + 1.0)
            qb = 1.0 - qa / 10.0
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = np.where(np.isfinite(a) & (a > 0), qa / a + qb, 0.0)
            body, params, kind = np.clip(np.round(inv), 0, 65535).astype(np.uint16), (qa, qb), 0
        else:
            raise RecordingError(f"{topic or 'image'}: compressedDepth needs 16UC1 or 32FC1, got {enc!r}")
        ok, png = cv2.imencode(".png", body)
        head = np.array([kind], "<i4").tobytes() + np.array(params, "<f4").tobytes()
        data = np.frombuffer(head + png.tobytes(), np.uint8)
        fmt_str = f"{enc}; compressedDepth png"
    elif fmt in ("png", "jpeg"):
        if enc in COLOUR_ENCODINGS or enc in BAYER_PATTERNS:
            if a.ndim != 3 or a.dtype != np.uint8:
                raise RecordingError(f"{topic or 'image'}: cannot compress {a.shape} {a.dtype} as {enc}")
            body, wire_enc = np.ascontiguousarray(a[..., ::-1]), "bgr8"
        elif enc in ("mono8", "8UC1", "mono16", "16UC1"):
            body, wire_enc = a, enc
        else:
            raise RecordingError(f"{topic or 'image'}: cannot compress encoding {enc!r} as {fmt}")
        write_params = [cv2.IMWRITE_JPEG_QUALITY, 95] if fmt == "jpeg" else [cv2.IMWRITE_PNG_COMPRESSION, 3]
        ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", body, write_params)
        data = buf.reshape(-1)
        fmt_str = f"{enc}; {fmt} compressed {wire_enc}"
    else:
        raise RecordingError(
            f"{topic or 'image'}: unknown compressed format {fmt!r} (png, jpeg, compressedDepth)"
        )
    if not ok:
        raise RecordingError(f"{topic or 'image'}: OpenCV could not encode the image as {fmt}")
    return _new(
        ts,
        "sensor_msgs/msg/CompressedImage",
        header=header(ts, image.stamp_ns, image.frame_id),
        format=fmt_str,
        data=np.ascontiguousarray(data, dtype=np.uint8),
    )


def camera_info_msg(ts: Typestore, info: CameraInfo) -> object:
    fields = ts.types["sensor_msgs/msg/CameraInfo"].__dataclass_fields__  # type: ignore[attr-defined]
    upper = "K" in fields  # ROS1 spells the matrices D/K/R/P
    mats = {
        "d": np.asarray(info.D, np.float64).reshape(-1),
        "k": np.asarray(info.K, np.float64).reshape(9),
        "r": np.asarray(info.R, np.float64).reshape(9),
        "p": np.asarray(info.P, np.float64).reshape(12),
    }
    roi = _new(
        ts, "sensor_msgs/msg/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return _new(
        ts,
        "sensor_msgs/msg/CameraInfo",
        header=header(ts, info.stamp_ns, info.frame_id),
        height=info.height,
        width=info.width,
        distortion_model=info.distortion_model,
        binning_x=0,
        binning_y=0,
        roi=roi,
        **{(k.upper() if upper else k): v for k, v in mats.items()},
    )


def pack_rgb(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 -> (...,) float32 holding 0x00RRGGBB bit-for-bit (PCL's packed rgb)."""
    rgb = rgb.astype(np.uint32)
    return ((rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]).astype("<u4").view("<f4")


def cloud_msg(ts: Typestore, cloud: PointCloud, topic: str = "") -> object:
    """PointCloud2 with x, y, z float32 (+ packed float rgb), point_step 16, little-endian."""
    xyz = np.asarray(cloud.xyz, np.float32)
    if xyz.shape[-1] != 3 or xyz.ndim not in (2, 3):
        raise RecordingError(f"{topic or 'cloud'}: xyz must be (N, 3) or (H, W, 3), got {xyz.shape}")
    h, w = (xyz.shape[0], xyz.shape[1]) if xyz.ndim == 3 else (1, xyz.shape[0])
    rec = np.zeros(
        h * w,
        dtype=np.dtype(
            {
                "names": ["x", "y", "z", "rgb"],
                "formats": ["<f4"] * 4,
                "offsets": [0, 4, 8, 12],
                "itemsize": 16,
            }
        ),
    )
    flat = xyz.reshape(-1, 3)
    rec["x"], rec["y"], rec["z"] = flat[:, 0], flat[:, 1], flat[:, 2]
    names = ["x", "y", "z"]
    if cloud.rgb is not None:
        rgb = np.asarray(cloud.rgb)
        if rgb.shape != xyz.shape:
            raise RecordingError(f"{topic or 'cloud'}: rgb shape {rgb.shape} differs from xyz {xyz.shape}")
        rec["rgb"] = pack_rgb(rgb.reshape(-1, 3))
        names.append("rgb")
    fields = [
        _new(ts, "sensor_msgs/msg/PointField", name=n, offset=4 * i, datatype=FLOAT32, count=1)
        for i, n in enumerate(names)
    ]
    return _new(
        ts,
        "sensor_msgs/msg/PointCloud2",
        header=header(ts, cloud.stamp_ns, cloud.frame_id),
        height=h,
        width=w,
        fields=fields,
        is_bigendian=False,
        point_step=16,
        row_step=16 * w,
        data=rec.view(np.uint8).reshape(-1),
        is_dense=bool(np.isfinite(flat).all()),
    )


def tf_msg(ts: Typestore, transforms: Sequence[Transform]) -> object:
    out = []
    for t in transforms:
        tr = np.asarray(t.translation, np.float64)
        q = np.asarray(t.rotation_xyzw, np.float64)
        out.append(
            _new(
                ts,
                "geometry_msgs/msg/TransformStamped",
                header=header(ts, t.stamp_ns, t.parent),
                child_frame_id=t.child,
                transform=_new(
                    ts,
                    "geometry_msgs/msg/Transform",
                    translation=_new(ts, "geometry_msgs/msg/Vector3", x=tr[0], y=tr[1], z=tr[2]),
                    rotation=_new(ts, "geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3]),
                ),
            )
        )
    return _new(ts, "tf2_msgs/msg/TFMessage", transforms=out)


def action_msg(ts: Typestore, ev: ActionEvent) -> object:
    tgt = np.asarray(ev.target, np.float64).reshape(3)
    probs = np.asarray(ev.probabilities, np.float64).reshape(-1)
    return _new(
        ts,
        "interseg_msgs/msg/ActionEvent",
        header=header(ts, ev.stamp_ns, ev.frame_id),
        end_stamp=time_msg(ts, ev.end_stamp_ns),
        primitive=ev.primitive,
        target=_new(ts, "geometry_msgs/msg/Point", x=tgt[0], y=tgt[1], z=tgt[2]),
        push_distance=float(ev.push_distance),
        policy=ev.policy,
        episode=int(ev.episode),
        step=int(ev.step),
        primitives=list(PRIMITIVES) if probs.size else [],
        probabilities=probs,
        label=int(ev.label),
        success=bool(ev.success),
        target_object=int(ev.target_object),
        message=ev.message,
    )


def contacts_msg(ts: Typestore, c: ObjectContacts) -> object:
    poses = np.asarray(c.poses, np.float64).reshape(-1, 7)
    pose_msgs = [
        _new(
            ts,
            "geometry_msgs/msg/Pose",
            position=_new(ts, "geometry_msgs/msg/Point", x=p[0], y=p[1], z=p[2]),
            orientation=_new(ts, "geometry_msgs/msg/Quaternion", x=p[3], y=p[4], z=p[5], w=p[6]),
        )
        for p in poses
    ]
    return _new(
        ts,
        "interseg_msgs/msg/ObjectContacts",
        header=header(ts, c.stamp_ns, c.frame_id),
        object_ids=np.asarray(c.object_ids, np.uint32).reshape(-1),
        pairs=np.asarray(c.pairs, np.uint32).reshape(-1),
        removed=np.asarray(c.removed, np.uint32).reshape(-1),
        poses=pose_msgs,
    )
