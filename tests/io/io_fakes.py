"""Helpers for the io tests: tiny synthetic observations, and format conversions done by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from interseg_cli.io.types import CameraInfo, ObjectContacts, Observation, Transform

H, W = 24, 32
K = np.array([[30.0, 0.0, 15.5], [0.0, 30.0, 11.5], [0.0, 0.0, 1.0]])


def camera_info(stamp: int = 0, frame: str = "xtion_rgb_optical_frame", h: int = H, w: int = W) -> CameraInfo:
    return CameraInfo(
        stamp,
        frame,
        w,
        h,
        "plumb_bob",
        K.copy(),
        np.array([0.1, -0.2, 0.0, 0.0, 0.01]),
        np.eye(3),
        np.hstack([K, np.zeros((3, 1))]),
    )


def observation(
    rng: np.random.Generator, stamp: int, *, h: int = H, w: int = W, frame: str = "xtion_rgb_optical_frame"
) -> Observation:
    """Random rgb, depth in whole millimetres (exactly representable) with holes, gt ids."""
    depth = rng.integers(400, 3000, (h, w)).astype(np.float32) / np.float32(1000.0)
    depth[rng.random((h, w)) < 0.1] = np.nan
    return Observation(
        stamp_ns=stamp,
        rgb=rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
        depth=depth,
        camera_info=camera_info(stamp, frame, h, w),
        base_T_camera=np.eye(4),
        instances=rng.integers(0, 5, (h, w)).astype(np.uint16),
        contacts=ObjectContacts(
            stamp,
            "base_link",
            np.array([1, 2, 3]),
            np.array([[1, 2], [2, 3]]),
            np.array([4]),
            rng.normal(size=(3, 7)),
        ),
    )


def camera_tf(
    stamp: int, x: float = 0.5, static: bool = False, child: str = "xtion_rgb_optical_frame"
) -> Transform:
    """base_link -> camera: translated along x, rotated 90 degrees about z."""
    s = np.sqrt(0.5)
    return Transform(stamp, "base_link", child, np.array([x, 0.0, 1.2]), np.array([0.0, 0.0, s, s]), static)


def cut(src: Path, dst: Path, nbytes: int) -> Path:
    """Copy the first ``nbytes`` of ``src`` to ``dst`` (a recording cut short)."""
    dst.write_bytes(src.read_bytes()[:nbytes])
    return dst


def bag_to_ros1_mcap(bag: Path, out: Path) -> int:
    """Re-pack a ROS1 .bag into a bare .mcap with the ros1 profile (ros1msg schemas from the bag's
    own connection definitions, raw ros1 payloads), as ``mcap convert`` does. Returns the count."""
    from mcap.writer import Writer
    from rosbags.rosbag1 import Reader

    n = 0
    with Reader(bag) as r, out.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="ros1", library="interseg-tests")
        schema, chan = {}, {}
        for c in r.connections:
            t1 = c.msgtype.replace("/msg/", "/")
            if t1 not in schema:
                schema[t1] = w.register_schema(t1, "ros1msg", c.msgdef.data.encode())
            chan[c.id] = w.register_channel(c.topic, "ros1", schema[t1])
        for c, t, raw in r.messages():
            w.add_message(chan[c.id], log_time=t, publish_time=t, data=raw)
            n += 1
        w.finish()
    return n
