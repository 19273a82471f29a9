"""Write recordings: ROS2 ``.mcap`` (zstd chunks, ros2msg schemas embedded, cdr) or ROS1 ``.bag``.

The ``.mcap`` files are what every tool of the ROS world reads (rosbags, mcap's own readers,
Foxglove, ``ros2 bag``), because the full message definitions travel with the data; each channel
carries the ``offered_qos_profiles`` metadata ``ros2 bag record`` writes (``/tf_static``
transient local, so a replay latches it). Writes are atomic: data goes to a hidden temp file next
to the target, renamed onto it by :meth:`RecordingWriter.close`.

Log time: a message's log time is its stamp, or the log time of the message written before it
when that is later (a message reaches the file after newer ones, as an ActionEvent does: it is
stamped at the start of its action and written when the action ends). Log times thus never
decrease, as a recorder's receive times do, and chunks cover disjoint time ranges; the stamp
itself stays in the message header (and in the MCAP ``publish_time``).
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import numpy as np

from interseg_cli.io import encode
from interseg_cli.io.errors import RecordingError
from interseg_cli.io.geometry import unproject_depth
from interseg_cli.io.profile import TopicProfile, load_profile
from interseg_cli.io.types import (
    ActionEvent,
    CameraInfo,
    Image,
    ObjectContacts,
    Observation,
    PointCloud,
    Transform,
)
from interseg_cli.io.typestore import ros1_name, store_for

PROCESS_START = time.time()
"""Temp files older than this were left by earlier runs (this module was not loaded yet)."""
TEMP_INFIX = ".tmp"
"""Temp files are ``.<name>.<8 hex>.tmp<suffix>`` next to the target (see :func:`temp_path`)."""

INFINITE = {"sec": 2147483647, "nsec": 4294967295}  # rmw's "infinite" duration as Humble records it


def offered_qos_yaml(latched: bool) -> str:
    """The ``offered_qos_profiles`` YAML ``ros2 bag record`` (Humble) stores per topic: one
    reliable publisher, transient local for a latched topic (``/tf_static``), else volatile."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    from rosbags.rosbag2.metadata import dump_qos_v8

    forever = QosTime(INFINITE["sec"], INFINITE["nsec"])
    qos = Qos(
        QosHistory.UNKNOWN,
        0,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        forever,
        forever,
        QosLiveliness.AUTOMATIC,
        forever,
        False,
    )
    return dump_qos_v8([qos])


class _McapBackend:
    """Bare ROS2 .mcap via the mcap package (profile "ros2", so rosbags accepts it)."""

    ros_version = 2

    def __init__(
        self,
        path: Path,
        compression: str,
        latched: frozenset[str] = frozenset(),
        metadata: dict[str, str] | None = None,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self._fh = path.open("wb")
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kind:
            raise RecordingError(f"{path}: unknown mcap compression {compression!r} (zstd, lz4, none)")
        self._w = Writer(
            self._fh, compression=kind[compression], chunk_size=4 * 1024 * 1024, enable_data_crcs=True
        )  # the DataEnd CRC inspect --check verifies
        self._w.start(profile="ros2", library="interseg")
        if metadata:
            self._w.add_metadata("interseg", {str(k): str(v) for k, v in metadata.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._latched = latched
        self._ts = store_for(2)

    def write(self, topic: str, msgtype: str, log_ns: int, stamp_ns: int, msg: object) -> None:
        if topic not in self._channels:
            if msgtype not in self._schemas:
                text, _ = self._ts.generate_msgdef(msgtype, ros_version=2)
                self._schemas[msgtype] = self._w.register_schema(msgtype, "ros2msg", text.encode())
            meta = {"offered_qos_profiles": offered_qos_yaml(topic in self._latched)}
            self._channels[topic] = self._w.register_channel(
                topic, "cdr", self._schemas[msgtype], metadata=meta
            )
        data = self._ts.serialize_cdr(msg, msgtype)
        self._w.add_message(self._channels[topic], log_time=log_ns, data=bytes(data), publish_time=stamp_ns)

    def close(self) -> None:
        self._w.finish()  # type: ignore[no-untyped-call]  # mcap declares Writer.finish without annotations
        self._fh.close()

    def abort(self) -> None:
        self._fh.close()


def lz4_frame(data: bytes) -> bytes:
    """An lz4 frame as ``rosbag record --lz4`` (roslz4) writes it: independent blocks of at most
    1 MiB, a content checksum (damaged bytes fail to decode instead of decoding silently), no
    content size field (roslz4 rejects frames carrying one)."""
    import lz4.frame

    return bytes(
        lz4.frame.compress(
            data,
            block_size=lz4.frame.BLOCKSIZE_MAX1MB,
            block_linked=False,
            content_checksum=True,
            store_size=False,
            compression_level=0,
        )
    )


class _Bag1Backend:
    """ROS1 .bag via rosbags' rosbag1 Writer, Noetic definitions (optionally bz2/lz4 chunks)."""

    ros_version = 1

    def __init__(
        self,
        path: Path,
        compression: str,
        latched: frozenset[str] = frozenset(),
        metadata: dict[str, str] | None = None,
    ) -> None:
        from rosbags.rosbag1 import Writer

        self._w = Writer(path)
        if compression in ("bz2", "lz4"):
            self._w.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
            if compression == "lz4":
                self._w.compressor = lz4_frame
        elif compression != "none":
            raise RecordingError(f"{path}: unknown bag compression {compression!r} (none, bz2, lz4)")
        self._w.open()
        self._conns: dict[str, object] = {}
        self._latched = latched
        self._ts = store_for(1)

    def write(self, topic: str, msgtype: str, log_ns: int, stamp_ns: int, msg: object) -> None:
        if topic not in self._conns:
            self._conns[topic] = self._w.add_connection(
                topic, msgtype, typestore=self._ts, latching=int(topic in self._latched)
            )
        self._w.write(self._conns[topic], log_ns, self._ts.serialize_ros1(msg, msgtype))  # type: ignore[arg-type]

    def close(self) -> None:
        self._w.close()

    def abort(self) -> None:
        if self._w.bio:
            self._w.bio.close()


class RecordingWriter:
    """Write a recording: ROS2 .mcap (zstd chunks, ros2msg schemas embedded, cdr) for *.mcap,
    ROS1 .bag (rosbags rosbag1 Writer, noetic typestore) for *.bag. Atomic: writes to a temp file,
    renamed onto ``path`` by close() (and removed if the ``with`` block raised).

    ``compression``: for .mcap "zstd" (default), "lz4" or "none"; for .bag "none" (default, like
    ``rosbag record``), "bz2" or "lz4". Log times never decrease (see the module docstring).
    ``metadata``: string pairs written as the .mcap's ``interseg`` metadata record (the run's
    pipeline config and its hash); ROS1 bags have no metadata record and do not keep them.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        profile: TopicProfile | None = None,
        compression: str | None = None,
        metadata: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.profile = profile or load_profile()
        suffix = self.path.suffix
        if suffix not in (".mcap", ".bag"):
            raise RecordingError(f"{self.path}: can only write .mcap or .bag recordings")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for stale in stale_temp_files(self.path, PROCESS_START):  # of runs that were killed
            stale.unlink(missing_ok=True)
        self._tmp = temp_path(self.path)
        backend = _McapBackend if suffix == ".mcap" else _Bag1Backend
        kind = compression or ("zstd" if suffix == ".mcap" else "none")
        latched = frozenset(self.profile.candidates.get("tf_static", ()))
        self._backend: _McapBackend | _Bag1Backend = backend(self._tmp, kind, latched, metadata)
        self._ts = store_for(self._backend.ros_version)
        self._closed = False
        self._clock = 0  # log time of the latest message written
        self.count = 0

    # -- low level ---------------------------------------------------------------------------
    def write_message(self, topic: str, msgtype: str, stamp_ns: int, msg: object) -> None:
        """Write a message object of this writer's typestore (``msgtype`` in ROS2 form)."""
        if self._closed:
            raise RecordingError(f"{self.path}: writer is closed")
        self._clock = max(self._clock, int(stamp_ns))
        self._backend.write(topic, msgtype, self._clock, int(stamp_ns), msg)
        self.count += 1

    @property
    def typestore(self) -> object:
        """The rosbags typestore whose message classes :meth:`write_message` takes."""
        return self._ts

    # -- typed -------------------------------------------------------------------------------
    def write_image(self, topic: str, image: Image) -> None:
        """sensor_msgs/Image; ``image.encoding`` decides the wire format (see encode.image_wire)."""
        self.write_message(
            topic, "sensor_msgs/msg/Image", image.stamp_ns, encode.image_msg(self._ts, image, topic)
        )

    def write_compressed_image(self, topic: str, image: Image, format: str = "png") -> None:
        """sensor_msgs/CompressedImage: ``format`` png, jpeg, or compressedDepth (16UC1/32FC1)."""
        self.write_message(
            topic,
            "sensor_msgs/msg/CompressedImage",
            image.stamp_ns,
            encode.compressed_image_msg(self._ts, image, format, topic),
        )

    def write_camera_info(self, topic: str, info: CameraInfo) -> None:
        self.write_message(
            topic, "sensor_msgs/msg/CameraInfo", info.stamp_ns, encode.camera_info_msg(self._ts, info)
        )

    def write_cloud(self, topic: str, cloud: PointCloud) -> None:
        """sensor_msgs/PointCloud2, organised when ``cloud.xyz`` is (H, W, 3); rgb packed float."""
        self.write_message(
            topic, "sensor_msgs/msg/PointCloud2", cloud.stamp_ns, encode.cloud_msg(self._ts, cloud, topic)
        )

    def write_tf(self, transforms: Sequence[Transform], *, static: bool = False) -> None:
        """tf2_msgs/TFMessage on the profile's /tf (or /tf_static), logged at its latest stamp."""
        if not transforms:
            return
        topic = self.profile.topic("tf_static" if static else "tf")
        self.write_message(
            topic,
            "tf2_msgs/msg/TFMessage",
            max(t.stamp_ns for t in transforms),
            encode.tf_msg(self._ts, transforms),
        )

    def write_action(self, event: ActionEvent) -> None:
        self.write_message(
            self.profile.topic("actions"),
            "interseg_msgs/msg/ActionEvent",
            event.stamp_ns,
            encode.action_msg(self._ts, event),
        )

    def write_contacts(self, contacts: ObjectContacts) -> None:
        self.write_message(
            self.profile.topic("gt_contacts"),
            "interseg_msgs/msg/ObjectContacts",
            contacts.stamp_ns,
            encode.contacts_msg(self._ts, contacts),
        )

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
        self.write_camera_info(
            p.topic("xtion_info"),
            CameraInfo(
                t, frame, info.width, info.height, info.distortion_model, info.K, info.D, info.R, info.P
            ),
        )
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
                self.write_camera_info(
                    p.topic("bumblebee_info"),
                    CameraInfo(
                        t, bi.frame_id, bi.width, bi.height, bi.distortion_model, bi.K, bi.D, bi.R, bi.P
                    ),
                )
        if obs.instances is not None:
            self.write_image(
                p.topic("gt_instances"), Image(t, frame, "mono16", np.asarray(obs.instances, np.uint16))
            )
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

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def temp_path(target: Path) -> Path:
    """The hidden temp file a writer of ``target`` writes to: ``.<name>.<8 hex>.tmp<suffix>``."""
    return target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}{TEMP_INFIX}{target.suffix}")


def stale_temp_files(target: Path, older_than: float) -> list[Path]:
    """Temp files of writers of ``target`` (see :func:`temp_path`) last modified before
    ``older_than`` (a time.time() value): left behind by runs that were killed."""
    import re

    pattern = re.compile(
        rf"\.{re.escape(target.name)}\.[0-9a-f]{{8}}{re.escape(TEMP_INFIX)}"
        rf"{re.escape(target.suffix)}"
    )
    if not target.parent.is_dir():
        return []
    out = []
    for p in target.parent.iterdir():
        if pattern.fullmatch(p.name) and p.is_file() and p.stat().st_mtime < older_than:
            out.append(p)
    return sorted(out)


def depth_to_mm(depth: np.ndarray) -> np.ndarray:
    """(H, W) float metres (NaN = none) -> (H, W) uint16 millimetres, 0 = no reading."""
    d = np.asarray(depth, np.float64)
    ok = d > 0  # False for NaN and -inf
    ok &= d < np.inf
    mm = d * 1000.0
    np.round(mm, out=mm)
    np.copyto(mm, 0.0, where=~ok)
    np.minimum(mm, 65535.0, out=mm)  # mm >= 0 here
    return mm.astype(np.uint16)


__all__ = [
    "RecordingWriter",
    "depth_to_mm",
    "lz4_frame",
    "offered_qos_yaml",
    "ros1_name",
    "stale_temp_files",
    "temp_path",
]
