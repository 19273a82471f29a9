"""Write recordings: ROS2 ``.mcap`` (zstd chunks, ros2msg schemas embedded, cdr) or ROS1 ``.bag``.

The ``.mcap`` files are what every tool of the ROS world reads (rosbags, mcap's own readers,
Foxglove, ``ros2 bag``), because the full message definitions travel with the data. Writes are
atomic: data goes to a hidden temp file next to the target, renamed onto it by :meth:`close`.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import numpy as np

from interseg_cli.io.errors import RecordingError
from interseg_cli.io import encode
from interseg_cli.io.geometry import unproject_depth
from interseg_cli.io.profile import TopicProfile, load_profile
from interseg_cli.io.typestore import ros1_name, store_for
from interseg_cli.io.types import (
    ActionEvent,
    CameraInfo,
    Image,
    ObjectContacts,
    Observation,
    PointCloud,
    Transform,
)


class _McapBackend:
    """Bare ROS2 .mcap via the mcap package (profile "ros2", so rosbags accepts it)."""

    ros_version = 2

    def __init__(self, path: Path, compression: str, metadata: dict[str, str] | None = None) -> None:
        from mcap.writer import CompressionType, Writer

        self._fh = path.open("wb")
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kind:
            raise RecordingError(f"{path}: unknown mcap compression {compression!r} (zstd, lz4, none)")
        self._w = Writer(self._fh, compression=kind[compression], chunk_size=4 * 1024 * 1024)
        self._w.start(profile="ros2", library="interseg")
        if metadata:
            self._w.add_metadata("interseg", {str(k): str(v) for k, v in metadata.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._ts = store_for(2)

    def write(self, topic: str, msgtype: str, stamp_ns: int, msg: object) -> None:
        if topic not in self._channels:
            if msgtype not in self._schemas:
                text, _ = self._ts.generate_msgdef(msgtype, ros_version=2)
                self._schemas[msgtype] = self._w.register_schema(msgtype, "ros2msg", text.encode())
            self._channels[topic] = self._w.register_channel(topic, "cdr", self._schemas[msgtype])
        data = self._ts.serialize_cdr(msg, msgtype)
        self._w.add_message(self._channels[topic], log_time=stamp_ns, data=bytes(data),
                            publish_time=stamp_ns)

    def close(self) -> None:
        self._w.finish()
        self._fh.close()

    def abort(self) -> None:
        self._fh.close()


class _Bag1Backend:
    """ROS1 .bag via rosbags' rosbag1 Writer, Noetic definitions (optionally bz2/lz4 chunks)."""

    ros_version = 1

    def __init__(self, path: Path, compression: str, metadata: dict[str, str] | None = None) -> None:
        from rosbags.rosbag1 import Writer

        self._w = Writer(path)
        if compression in ("bz2", "lz4"):
            self._w.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
        elif compression not in ("none", "zstd"):  # zstd = "the default", meaningless for ROS1
            raise RecordingError(f"{path}: unknown bag compression {compression!r} (none, bz2, lz4)")
        self._w.open()
        self._conns: dict[str, object] = {}
        self._ts = store_for(1)

    def write(self, topic: str, msgtype: str, stamp_ns: int, msg: object) -> None:
        if topic not in self._conns:
            self._conns[topic] = self._w.add_connection(topic, msgtype, typestore=self._ts)
        self._w.write(self._conns[topic], stamp_ns, self._ts.serialize_ros1(msg, msgtype))  # type: ignore[arg-type]

    def close(self) -> None:
        self._w.close()

    def abort(self) -> None:
        if self._w.bio:
            self._w.bio.close()


class RecordingWriter:
    """Write a recording: ROS2 .mcap (zstd chunks, ros2msg schemas embedded, cdr) for *.mcap,
    ROS1 .bag (rosbags rosbag1 Writer, noetic typestore) for *.bag. Atomic: writes to a temp file,
    renamed onto ``path`` by close() (and removed if the ``with`` block raised).

    ``compression``: "zstd" (default; .mcap), "lz4", or "none"; for .bag "none", "bz2", "lz4".
    ``metadata``: string pairs written as the .mcap's ``interseg`` metadata record (the run's
    pipeline config and its hash); ROS1 bags have no metadata record and do not keep them.
    """

    def __init__(self, path: str | Path, *, profile: TopicProfile | None = None,
                 compression: str = "zstd", metadata: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self.profile = profile or load_profile()
        suffix = self.path.suffix
        if suffix not in (".mcap", ".bag"):
            raise RecordingError(f"{self.path}: can only write .mcap or .bag recordings")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.name}.{uuid.uuid4().hex[:8]}.tmp{suffix}")
        backend = _McapBackend if suffix == ".mcap" else _Bag1Backend
        self._backend: _McapBackend | _Bag1Backend = backend(self._tmp, compression, metadata)
        self._ts = store_for(self._backend.ros_version)
        self._closed = False
        self.count = 0

    # -- low level ---------------------------------------------------------------------------
    def write_message(self, topic: str, msgtype: str, stamp_ns: int, msg: object) -> None:
        """Write a message object of this writer's typestore (``msgtype`` in ROS2 form)."""
        if self._closed:
            raise RecordingError(f"{self.path}: writer is closed")
        self._backend.write(topic, msgtype, int(stamp_ns), msg)
        self.count += 1

    @property
    def typestore(self) -> object:
        """The rosbags typestore whose message classes :meth:`write_message` takes."""
        return self._ts

    # -- typed -------------------------------------------------------------------------------
    def write_image(self, topic: str, image: Image) -> None:
        """sensor_msgs/Image; ``image.encoding`` decides the wire format (see encode.image_wire)."""
        self.write_message(topic, "sensor_msgs/msg/Image", image.stamp_ns,
                           encode.image_msg(self._ts, image, topic))

    def write_compressed_image(self, topic: str, image: Image, format: str = "png") -> None:
        """sensor_msgs/CompressedImage: ``format`` png, jpeg, or compressedDepth (16UC1/32FC1)."""
        self.write_message(topic, "sensor_msgs/msg/CompressedImage", image.stamp_ns,
                           encode.compressed_image_msg(self._ts, image, format, topic))

    def write_camera_info(self, topic: str, info: CameraInfo) -> None:
        self.write_message(topic, "sensor_msgs/msg/CameraInfo", info.stamp_ns,
                           encode.camera_info_msg(self._ts, info))

    def write_cloud(self, topic: str, cloud: PointCloud) -> None:
        """sensor_msgs/PointCloud2, organised when ``cloud.xyz`` is (H, W, 3); rgb packed float."""
        self.write_message(topic, "sensor_msgs/msg/PointCloud2", cloud.stamp_ns,
                           encode.cloud_msg(self._ts, cloud, topic))

    def write_tf(self, transforms: Sequence[Transform], *, static: bool = False) -> None:
        """tf2_msgs/TFMessage on the profile's /tf (or /tf_static), logged at its latest stamp."""
        if not transforms:
            return
        topic = self.profile.topic("tf_static" if static else "tf")
        self.write_message(topic, "tf2_msgs/msg/TFMessage", max(t.stamp_ns for t in transforms),
                           encode.tf_msg(self._ts, transforms))

    def write_action(self, event: ActionEvent) -> None:
        self.write_message(self.profile.topic("actions"), "interseg_msgs/msg/ActionEvent",
                           event.stamp_ns, encode.action_msg(self._ts, event))

    def write_contacts(self, contacts: ObjectContacts) -> None:
        self.write_message(self.profile.topic("gt_contacts"), "interseg_msgs/msg/ObjectContacts",
                           contacts.stamp_ns, encode.contacts_msg(self._ts, contacts))

    def write_observation(self, obs: Observation, *, cloud: bool = False, bumblebee: bool = True) -> None:
        """Every stream of ``obs`` on the profile's topics, stamped ``obs.stamp_ns``: rgb (rgb8),
        depth (16UC1 mm, NaN/<=0 -> 0), camera_info, optional PointCloud2 (from depth, camera
        frame), bumblebee image+info, gt instances (mono16), contacts. TF is not written here:
        call :meth:`write_tf` with the transforms of the robot at that stamp."""
        p, t = self.profile, obs.stamp_ns
        frame = obs.camera_info.frame_id
        self.write_image(p.topic("xtion_rgb"), Image(t, frame, "rgb8", np.asarray(obs.rgb, np.uint8)))
        self.write_image(p.topic("xtion_depth"), Image(t, frame, "16UC1", depth_to_mm(obs.depth)))
        info = obs.camera_info
        self.write_camera_info(p.topic("xtion_info"), CameraInfo(
            t, frame, info.width, info.height, info.distortion_model, info.K, info.D, info.R, info.P))
        if cloud:
            # from the mm-quantised depth, so the cloud agrees exactly with the depth image written
            z = depth_to_mm(obs.depth).astype(np.float32) / 1000.0
            z[z == 0] = np.nan
            pts = obs.cloud.xyz if obs.cloud is not None else unproject_depth(z, info.K)
            rgb = obs.cloud.rgb if obs.cloud is not None else np.asarray(obs.rgb, np.uint8)
            self.write_cloud(p.topic("xtion_cloud"), PointCloud(t, frame, pts, rgb))
        if bumblebee and obs.bumblebee is not None:
            bb = obs.bumblebee
            self.write_image(p.topic("bumblebee_image"), Image(t, bb.frame_id, bb.encoding, bb.array))
            if obs.bumblebee_info is not None:
                bi = obs.bumblebee_info
                self.write_camera_info(p.topic("bumblebee_info"), CameraInfo(
                    t, bi.frame_id, bi.width, bi.height, bi.distortion_model, bi.K, bi.D, bi.R, bi.P))
        if obs.instances is not None:
            self.write_image(p.topic("gt_instances"),
                             Image(t, frame, "mono16", np.asarray(obs.instances, np.uint16)))
        if obs.contacts is not None:
            c = obs.contacts
            self.write_contacts(ObjectContacts(t, c.frame_id, c.object_ids, c.pairs, c.removed, c.poses))

    # -- lifecycle ---------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the file and rename it onto ``path``."""
        if self._closed:
            return
        self._closed = True
        try:
            self._backend.close()
            os.replace(self._tmp, self.path)
        finally:
            self._tmp.unlink(missing_ok=True)

    def abort(self) -> None:
        """Drop everything written so far (the target path is left untouched)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._backend.abort()
        finally:
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def depth_to_mm(depth: np.ndarray) -> np.ndarray:
    """(H, W) float metres (NaN = none) -> (H, W) uint16 millimetres, 0 = no reading."""
    d = np.asarray(depth, np.float64)
    mm = np.where(np.isfinite(d) & (d > 0), np.round(d * 1000.0), 0.0)
    return np.clip(mm, 0, 65535).astype(np.uint16)


__all__ = ["RecordingWriter", "depth_to_mm", "ros1_name"]
