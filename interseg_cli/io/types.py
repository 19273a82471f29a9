"""Plain, numpy-backed messages decoded from recordings, and the Observation/Episode views.

These are the only types the rest of the package sees from a recording: no ROS message objects
leak out of ``interseg_cli.io``. Stamps are integer nanoseconds since the epoch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from interseg_cli.io.tf import TfBuffer

PRIMITIVES: tuple[str, ...] = ("grasp", "push_forward", "pull_backward", "push_left", "push_right")
"""The five movement primitives of the paper, in the order used for weight vectors."""


@dataclass(frozen=True)
class Image:
    """A decoded image (what the reader yields and what the writer takes).

    ``array`` by encoding: colour (rgb8, bgr8, rgba8, bgra8, 8UC3, 8UC4, bayer_*8, yuv422) ->
    (H, W, 3) uint8 **RGB** (bgr is swapped, bayer debayered; alpha is dropped on reading, and
    written as 255); mono8 / 8UC1 -> (H, W) uint8; mono16 / 16UC1 -> (H, W) uint16 as stored
    (millimetres for depth, 0 = no reading); 32FC1 -> (H, W) float32 (metres for depth).
    Use :func:`interseg_cli.io.images.depth_to_metres` for (H, W) float32 metres with NaN.
    Arrays are native-endian, writable copies. ``encoding`` is the recorded raw encoding; for a
    CompressedImage it is the decoded equivalent (rgb8, mono8, mono16, or 16UC1 / 32FC1 for
    compressedDepth).
    """

    stamp_ns: int  # header stamp
    frame_id: str
    encoding: str
    array: np.ndarray


@dataclass(frozen=True)
class CameraInfo:
    """Pinhole calibration. ``K``: (3, 3), ``D``: (n,), ``R``: (3, 3), ``P``: (3, 4), float64."""

    stamp_ns: int
    frame_id: str
    width: int
    height: int
    distortion_model: str
    K: np.ndarray
    D: np.ndarray
    R: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class PointCloud:
    """A decoded PointCloud2. ``xyz``: (H, W, 3) float32 when organised (height > 1) else (N, 3);
    NaN where the sensor had no reading. ``rgb``: same leading shape with 3 uint8, or None."""

    stamp_ns: int
    frame_id: str
    xyz: np.ndarray
    rgb: np.ndarray | None = None

    @property
    def organized(self) -> bool:
        return self.xyz.ndim == 3


@dataclass(frozen=True)
class Transform:
    """``parent_T_child`` rigid transform: translation (3,) metres, rotation quaternion (x, y, z, w)."""

    stamp_ns: int
    parent: str
    child: str
    translation: np.ndarray
    rotation_xyzw: np.ndarray
    static: bool = False

    def matrix(self) -> np.ndarray:
        """(4, 4) float64 homogeneous matrix mapping child coordinates to parent coordinates."""
        from interseg_cli.io.geometry import quat_to_matrix

        T = np.eye(4)
        T[:3, :3] = quat_to_matrix(self.rotation_xyzw)
        T[:3, 3] = self.translation
        return T


@dataclass(frozen=True)
class ActionEvent:
    """One executed movement primitive (``interseg_msgs/msg/ActionEvent``).

    ``target`` is the target point in ``frame_id`` (the robot base frame), metres.
    ``probabilities`` are the policy's action probabilities in :data:`PRIMITIVES` order (empty if none).
    ``label``: -1 unknown, 0 bad, 1 good. ``success``: the primitive could be executed.
    """

    stamp_ns: int
    end_stamp_ns: int
    frame_id: str
    primitive: str
    target: np.ndarray
    push_distance: float
    policy: str
    episode: int
    step: int
    probabilities: np.ndarray = field(default_factory=lambda: np.zeros(0))
    label: int = -1
    success: bool = True
    target_object: int = 0  # ground-truth object id (sim only, 0 = unknown)
    message: str = ""


@dataclass(frozen=True)
class ObjectContacts:
    """Ground-truth touching object pairs (``interseg_msgs/msg/ObjectContacts``): ids are the
    instance ids of the ground-truth instance image; ``pairs`` (K, 2) int, a < b; ``removed``
    ids taken out of the scene (grasped into the bin); ``poses`` (N, 7) xyz + quaternion xyzw of
    ``object_ids`` in the base frame."""

    stamp_ns: int
    frame_id: str
    object_ids: np.ndarray
    pairs: np.ndarray
    removed: np.ndarray
    poses: np.ndarray


@dataclass(frozen=True)
class Message:
    """One decoded message of a recording, in time order."""

    topic: str
    msgtype: str  # ROS2 form, e.g. "sensor_msgs/msg/Image"
    stamp_ns: int  # log time
    data: Any  # one of the dataclasses above, or the raw rosbags object for other types


@dataclass
class Observation:
    """One synchronised RGB-D view (plus optional streams) as perception consumes it.

    ``rgb``: (H, W, 3) uint8. ``depth``: (H, W) float32 metres, NaN = no reading.
    ``base_T_camera``: (4, 4) pose of the Xtion optical frame in the base frame (identity when the
    recording has no TF: then the "base" is the camera frame). ``bumblebee_rectified``: the
    Bumblebee image was published rectified (ROS ``image_rect*`` topics; its pixels follow the
    CameraInfo's P) rather than raw (``image_raw``/``image_color``: K and D).
    """

    stamp_ns: int
    rgb: np.ndarray
    depth: np.ndarray
    camera_info: CameraInfo
    base_T_camera: np.ndarray
    base_frame: str = "base_link"
    cloud: PointCloud | None = None
    bumblebee: Image | None = None
    bumblebee_info: CameraInfo | None = None
    base_T_bumblebee: np.ndarray | None = None
    bumblebee_rectified: bool = True  # the Bumblebee image is rectified (follows P), else raw (K, D)
    instances: np.ndarray | None = None  # (H, W) uint16 ground-truth ids, 0 = none
    contacts: ObjectContacts | None = None
    index: int = 0


@dataclass
class Episode:
    """A recording grouped into synchronised observations and the actions between them."""

    path: str
    observations: list[Observation]
    actions: list[ActionEvent]
    tf: TfBuffer | None = None
    contacts: list[ObjectContacts] = field(default_factory=list)

    def observation_before(self, action: ActionEvent) -> Observation | None:
        """Latest observation stamped at or before the action's start."""
        best = None
        for obs in self.observations:
            if obs.stamp_ns <= action.stamp_ns:
                best = obs
        return best

    def observation_after(self, action: ActionEvent) -> Observation | None:
        """Earliest observation stamped at or after the action's end."""
        for obs in self.observations:
            if obs.stamp_ns >= action.end_stamp_ns:
                return obs
        return None

    def frames_during(self, action: ActionEvent) -> list[Observation]:
        """Observations strictly within the action (for optical-flow tracking), in time order."""
        return [o for o in self.observations if action.stamp_ns < o.stamp_ns < action.end_stamp_ns]
