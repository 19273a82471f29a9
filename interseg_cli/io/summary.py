"""What ``interseg inspect`` reports about a recording: topics, roles, and the problems that would
stop the pipeline (missing roles, wrong types, streams that cannot be synchronised)."""

from __future__ import annotations

from typing import Any

import numpy as np

from interseg_cli.io.profile import TopicProfile
from interseg_cli.io.reader import Recording
from interseg_cli.io.sync import SyncConfig, match_nearest
from interseg_cli.io.typestore import stamp_to_ns

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
ROLE_TYPES: dict[str, tuple[str, ...]] = {
    "xtion_rgb": IMAGE_TYPES,
    "xtion_depth": IMAGE_TYPES,
    "xtion_cloud": ("sensor_msgs/msg/PointCloud2",),
    "xtion_info": ("sensor_msgs/msg/CameraInfo",),
    "bumblebee_image": IMAGE_TYPES,
    "bumblebee_info": ("sensor_msgs/msg/CameraInfo",),
    "tf": ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"),
    "tf_static": ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"),
    "actions": ("interseg_msgs/msg/ActionEvent",),
    "gt_instances": ("sensor_msgs/msg/Image",),
    "gt_contacts": ("interseg_msgs/msg/ObjectContacts",),
}
"""The message types a role's topic may carry."""

NEEDED_BY = {
    "xtion_rgb": "every RGB-D stage",
    "xtion_info": "perception (camera intrinsics)",
    "actions": "extract-features and replay-online",
}


def header_stamps(rec: Recording, topic: str, stamp: str = "header") -> np.ndarray:
    """(N,) int64 header stamps of ``topic`` (log time where the header stamp is zero)."""
    out = []
    for _, _, log_ns, obj in rec.raw_messages([topic]):
        head = getattr(obj, "header", None)
        t = stamp_to_ns(head.stamp) if head is not None and stamp == "header" else 0
        out.append(t or log_ns)
    return np.asarray(out, np.int64)


def _first_cloud_height(rec: Recording, topic: str) -> tuple[int, int]:
    for _, _, _, obj in rec.raw_messages([topic]):
        return int(obj.height), int(obj.width)  # type: ignore[attr-defined]
    return 0, 0


def find_problems(
    rec: Recording, roles: dict[str, str | None], profile: TopicProfile, sync: SyncConfig
) -> list[str]:
    """Human-readable problems, one line each; empty when an episode can be loaded."""
    problems: list[str] = []
    if rec.truncated:
        problems.append(
            f"recording is truncated: only its {rec.message_count} complete messages are readable"
        )
    for role, topic in roles.items():
        if topic is not None and rec.topics[topic][0] not in ROLE_TYPES[role]:
            problems.append(
                f"role {role}: topic {topic} has type {rec.topics[topic][0]}, expected "
                f"{' or '.join(ROLE_TYPES[role])}"
            )
    problems.extend(decode_problems(rec, roles))
    depth, cloud = roles["xtion_depth"], roles["xtion_cloud"]
    if depth is None:
        if cloud is None:
            problems.append(_missing("xtion_depth", profile, "every RGB-D stage"))
        else:
            h, w = _first_cloud_height(rec, cloud)
            if h <= 1:
                problems.append(
                    f"no depth image (role xtion_depth) and the cloud on {cloud} is "
                    f"unorganised ({w} points): no RGB-D observations can be formed"
                )
    for role, why in NEEDED_BY.items():
        if roles[role] is None and not (role != "actions" and cloud and depth is None):
            problems.append(_missing(role, profile, why))
    anchor = roles["xtion_rgb"]
    if anchor is None:
        return problems
    t_anchor = header_stamps(rec, anchor, sync.stamp)
    tol_ms = sync.tolerance_ms
    pairs = [("xtion_depth", True), ("bumblebee_image", False), ("gt_instances", False)]
    for role, exclusive in pairs:
        topic = roles[role]
        if topic is None or not t_anchor.size:
            continue
        t_other = header_stamps(rec, topic, sync.stamp)
        idx = match_nearest(t_anchor, t_other, sync.tolerance_ns, exclusive=exclusive)
        unmatched = int((idx < 0).sum())
        if unmatched == t_anchor.size:
            gap = _closest_gap_ms(t_anchor, t_other)
            problems.append(
                f"{anchor} and {topic} ({role}) cannot be synchronised: no pair of "
                f"stamps within {tol_ms:g} ms (closest {gap})"
            )
        elif unmatched and exclusive:  # optional streams may run slower (key frames only)
            problems.append(
                f"{unmatched} of {t_anchor.size} frames of {anchor} have no {role} "
                f"message within {tol_ms:g} ms"
            )
    return problems


def decode_problems(rec: Recording, roles: dict[str, str | None]) -> list[str]:
    """Decode the first message of every role topic; each failure is one problem line."""
    from interseg_cli.io.errors import DecodeError

    out = []
    for role, topic in roles.items():
        if topic is None or rec.topics[topic][0] not in ROLE_TYPES[role]:
            continue
        try:
            next(iter(rec.messages([topic])), None)
        except DecodeError as err:
            out.append(f"role {role}: {err}")
    return out


def _closest_gap_ms(a: np.ndarray, b: np.ndarray) -> str:
    if not a.size or not b.size:
        return "no messages"
    srt = np.sort(b)
    pos = np.clip(np.searchsorted(srt, a), 1, srt.size) if srt.size > 1 else np.zeros(a.size, int)
    d = np.minimum(
        np.abs(srt[np.clip(pos, 0, srt.size - 1)] - a), np.abs(srt[np.clip(pos - 1, 0, srt.size - 1)] - a)
    )
    return f"{d.min() / 1e6:.1f} ms"


def _missing(role: str, profile: TopicProfile, why: str) -> str:
    tried = ", ".join(profile.candidates.get(role, ())) or "no candidates"
    return f"missing role {role} (needed by {why}): none of {tried}"


def summarize(rec: Recording, profile: TopicProfile, sync: SyncConfig | None = None) -> dict[str, Any]:
    """The ``inspect --json`` object: format, duration_s, topics, roles, problems."""
    sync = sync or SyncConfig()
    roles = profile.resolve(rec)
    return {
        "format": rec.format,
        "duration_s": round(rec.duration_s, 9),
        "topics": [{"name": n, "type": t, "count": c} for n, (t, c) in rec.topics.items()],
        "roles": roles,
        "problems": find_problems(rec, roles, profile, sync),
    }
