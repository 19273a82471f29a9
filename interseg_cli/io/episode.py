"""A recording grouped into an :class:`~.types.Episode`: synchronised RGB-D observations, the
ActionEvents, the ground truth and the TF buffer.

Observations are anchored on the rgb stream; depth (or, without a depth image, an organised
PointCloud2's z) is matched by nearest stamp within a tolerance, then the optional streams (cloud,
bumblebee, ground-truth instances, contacts) the same way. ``base_T_camera`` comes from TF at the
observation stamp; a recording without TF gets the identity and its base frame is the camera's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar, cast

import numpy as np

from interseg_cli.io.errors import MissingTopicError, RecordingError
from interseg_cli.io.geometry import intrinsics_problem
from interseg_cli.io.images import depth_to_metres
from interseg_cli.io.profile import ROLES, TopicProfile, load_profile
from interseg_cli.io.reader import Recording, open_recording
from interseg_cli.io.sync import SyncConfig, intrinsics_from_organised_cloud, match_nearest
from interseg_cli.io.tf import TfBuffer, TfError, normalize_frame
from interseg_cli.io.types import (
    ActionEvent,
    CameraInfo,
    Episode,
    Image,
    ObjectContacts,
    Observation,
    PointCloud,
    Transform,
)

_T = TypeVar("_T")

STREAM_ROLES = tuple(r for r in ROLES if r not in ("tf", "tf_static", "actions"))
"""The roles whose messages are matched to the observations by stamp (every role but TF and
the ActionEvents)."""


@dataclass
class _Streams:
    """Decoded messages per role, each list in time order, with the stamps used to sync."""

    items: dict[str, list[object]] = field(default_factory=dict)
    stamps: dict[str, list[int]] = field(default_factory=dict)
    transforms: list[Transform] = field(default_factory=list)
    actions: list[ActionEvent] = field(default_factory=list)

    def add(self, role: str, obj: object, stamp: int) -> None:
        self.items.setdefault(role, []).append(obj)
        self.stamps.setdefault(role, []).append(stamp)

    def get(self, role: str, kind: type[_T]) -> list[_T]:
        """The messages of ``role``, which the profile's role decides are of type ``kind``."""
        return cast("list[_T]", self.items.get(role, []))

    def stamp_array(self, role: str) -> np.ndarray:
        return np.asarray(self.stamps.get(role, []), np.int64)


def require_roles(rec: Recording, roles: dict[str, str | None], profile: TopicProfile) -> None:
    """Raise MissingTopicError naming the role and the topics tried when rgb or depth are absent."""

    def missing(role: str) -> MissingTopicError:
        tried = ", ".join(profile.candidates.get(role, ())) or "none"
        return MissingTopicError(
            f"{rec.path}: no topic for role {role!r} of profile {profile.name!r} (tried {tried})"
        )

    if roles["xtion_depth"] is None and roles["xtion_cloud"] is None:
        raise missing("xtion_depth")
    if roles["xtion_rgb"] is None and roles["xtion_cloud"] is None:
        raise missing("xtion_rgb")


def _read_streams(rec: Recording, roles: dict[str, str | None], stamp_kind: str) -> _Streams:
    by_topic: dict[str, list[str]] = {}
    for role in STREAM_ROLES + ("tf", "tf_static", "actions"):
        topic = roles.get(role)
        if topic:
            by_topic.setdefault(topic, []).append(role)
    s = _Streams()
    for msg in rec.messages(by_topic):
        for role in by_topic[msg.topic]:
            if role in ("tf", "tf_static"):
                s.transforms.extend(msg.data)
            elif role == "actions":
                s.actions.append(msg.data)
            else:
                head = getattr(msg.data, "stamp_ns", 0)
                s.add(role, msg.data, head if stamp_kind == "header" and head else msg.stamp_ns)
    return s


def _info_at(infos: list[CameraInfo], stamps: np.ndarray, t: int) -> CameraInfo | None:
    if not infos:
        return None
    i = int(np.searchsorted(stamps, t, side="right")) - 1
    return infos[max(i, 0)]


def _pose(tf: TfBuffer, base: str, frame: str, t: int, path: Path) -> np.ndarray:
    """base_T_frame at ``t``; a failed lookup is re-raised naming the recording."""
    try:
        return tf.lookup(base, frame, t)
    except TfError as err:
        raise TfError(f"{path}: {err}") from err


def load_episode(
    path: str | Path,
    *,
    profile: TopicProfile | None = None,
    recover: bool = False,
    tolerance_ns: int | None = None,
    sync: SyncConfig | None = None,
    verify: bool = True,
) -> Episode:
    """Read ``path`` into an Episode (see the module docstring). ``tolerance_ns`` overrides
    ``sync.tolerance_ms``; ``recover``/``verify`` as for :func:`open_recording`. Raises
    MissingTopicError when no RGB-D stream can be formed."""
    sync = sync or SyncConfig()
    tol = sync.tolerance_ns if tolerance_ns is None else int(tolerance_ns)
    prof = profile or load_profile()
    rec = open_recording(path, recover=recover, verify=verify)
    roles = prof.resolve(rec)
    require_roles(rec, roles, prof)
    s = _read_streams(rec, roles, sync.stamp)
    tf = TfBuffer(s.transforms, tolerance_ns=sync.tf_tolerance_ns)

    clouds: list[PointCloud] = s.get("xtion_cloud", PointCloud)
    from_cloud = not s.get("xtion_depth", Image)
    if from_cloud:
        if not clouds:
            raise MissingTopicError(
                f"{rec.path}: no depth image and no point cloud messages (roles xtion_depth, xtion_cloud)"
            )
        if not clouds[0].organized:
            raise MissingTopicError(
                f"{rec.path}: no depth image (role xtion_depth) and the cloud on "
                f"{roles['xtion_cloud']} is unorganised ({clouds[0].xyz.shape[0]} points, height 1), "
                "so it cannot give RGB-D observations"
            )
    anchor_role = "xtion_rgb" if s.get("xtion_rgb", Image) else "xtion_cloud"
    anchor = s.stamp_array(anchor_role)
    depth_role = "xtion_cloud" if from_cloud else "xtion_depth"
    depth_idx = (
        np.arange(anchor.size)
        if anchor_role == depth_role
        else match_nearest(anchor, s.stamp_array(depth_role), tol)
    )
    opt = {
        r: match_nearest(anchor, s.stamp_array(r), tol, exclusive=False)
        for r in ("xtion_cloud", "bumblebee_image", "gt_instances", "gt_contacts")
    }
    infos, info_st = s.get("xtion_info", CameraInfo), s.stamp_array("xtion_info")
    bb_infos, bb_st = s.get("bumblebee_info", CameraInfo), s.stamp_array("bumblebee_info")
    base = prof.base_frame
    bb_rectified = is_rectified_topic(roles.get("bumblebee_image") or "")

    observations: list[Observation] = []
    for k, t in enumerate(anchor.tolist()):
        j = int(depth_idx[k])
        if j < 0:
            continue
        cloud = clouds[int(opt["xtion_cloud"][k])] if opt["xtion_cloud"][k] >= 0 else None
        if from_cloud:
            cloud = clouds[j]
            depth = cloud.xyz[..., 2].astype(np.float32)
            depth[~(np.isfinite(depth) & (depth > 0))] = np.nan
        else:
            depth = depth_to_metres(s.get("xtion_depth", Image)[j])
        rgb_img: Image | None = s.get("xtion_rgb", Image)[k] if anchor_role == "xtion_rgb" else None
        rgb = _rgb_of(rgb_img, cloud, depth.shape, rec.path)
        if rgb.shape[:2] != depth.shape:
            raise RecordingError(
                f"{rec.path}: rgb {rgb.shape[1]}x{rgb.shape[0]} and depth "
                f"{depth.shape[1]}x{depth.shape[0]} differ: depth is not registered "
                "to the colour camera"
            )
        info = _info_at(infos, info_st, t) or _info_from_cloud(cloud, t, rec.path)
        problem = intrinsics_problem(info.K)
        if problem is not None:
            raise RecordingError(f"{rec.path}: camera intrinsics at t={t} ns: {problem}")
        cam_frame = info.frame_id or (rgb_img.frame_id if rgb_img else "")
        if len(tf) == 0:
            base_T_cam, base_frame = np.eye(4), cam_frame
        else:
            base_T_cam, base_frame = _pose(tf, base, cam_frame, t, rec.path), base
        bb = (
            s.get("bumblebee_image", Image)[int(opt["bumblebee_image"][k])]
            if opt["bumblebee_image"][k] >= 0
            else None
        )
        bb_info = _info_at(bb_infos, bb_st, t) if bb is not None else None
        base_T_bb = None
        if bb is not None and len(tf) and tf.has_frame(bb.frame_id) and tf.has_frame(base):
            base_T_bb = _pose(tf, base, bb.frame_id, t, rec.path)
        inst = (
            s.get("gt_instances", Image)[int(opt["gt_instances"][k])].array
            if opt["gt_instances"][k] >= 0
            else None
        )
        cont = (
            s.get("gt_contacts", ObjectContacts)[int(opt["gt_contacts"][k])]
            if opt["gt_contacts"][k] >= 0
            else None
        )
        observations.append(
            Observation(
                stamp_ns=t,
                rgb=rgb,
                depth=depth,
                camera_info=info,
                base_T_camera=base_T_cam,
                base_frame=base_frame,
                cloud=cloud,
                bumblebee=bb,
                bumblebee_info=bb_info,
                base_T_bumblebee=base_T_bb,
                bumblebee_rectified=bb_rectified,
                instances=inst,
                contacts=cont,
                index=len(observations),
            )
        )
    contacts = s.get("gt_contacts", ObjectContacts)
    actions = sorted(s.actions, key=lambda a: a.stamp_ns)
    return Episode(path=str(path), observations=observations, actions=actions, tf=tf, contacts=list(contacts))


def is_rectified_topic(topic: str) -> bool:
    """A ROS image_proc topic name of a rectified image (``image_rect``, ``image_rect_color``);
    ``image_raw`` / ``image_color`` and others are raw (distorted) images."""
    return topic.rstrip("/").rsplit("/", 1)[-1].startswith("image_rect")


def _rgb_of(img: Image | None, cloud: PointCloud | None, shape: tuple[int, ...], path: Path) -> np.ndarray:
    if img is not None:
        a = img.array
        if a.ndim == 2:  # a mono camera: grey replicated, so colour features still compute
            a = np.repeat(
                (a >> 8).astype(np.uint8)[..., None] if a.dtype == np.uint16 else a[..., None], 3, axis=2
            )
        return a
    if cloud is not None and cloud.rgb is not None and cloud.organized:
        return cloud.rgb
    raise MissingTopicError(
        f"{path}: no colour: no rgb image (role xtion_rgb) and the cloud has no rgb field"
    )


def _info_from_cloud(cloud: PointCloud | None, t: int, path: Path) -> CameraInfo:
    """Camera intrinsics fitted to an organised cloud, for recordings with no CameraInfo."""
    K = intrinsics_from_organised_cloud(cloud.xyz) if cloud is not None and cloud.organized else None
    if K is None:
        raise MissingTopicError(
            f"{path}: no camera_info (role xtion_info) and no organised cloud to estimate the intrinsics from"
        )
    h, w = cloud.xyz.shape[:2]  # type: ignore[union-attr]
    P = np.hstack([K, np.zeros((3, 1))])
    return CameraInfo(t, cloud.frame_id, w, h, "plumb_bob", K, np.zeros(5), np.eye(3), P)  # type: ignore[union-attr]


__all__ = ["load_episode", "require_roles", "normalize_frame"]
