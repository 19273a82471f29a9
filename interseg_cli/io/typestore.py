"""rosbags typestores with our own message types registered, shared by the reader and the writer.

Our types (``interseg_msgs/msg/ActionEvent``, ``interseg_msgs/msg/ObjectContacts``) are defined by
the ``.msg`` files shipped in :mod:`interseg_cli.msg`, so a recording made by one version of the
package carries the definitions it was written with (schemas are embedded on write).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

if TYPE_CHECKING:
    from rosbags.interfaces.typing import Typesdict

MSG_DIR = Path(__file__).resolve().parent.parent / "msg"
OUR_PACKAGE = "interseg_msgs"


def our_types() -> Typesdict:
    """Field definitions of every ``interseg_cli/msg/*.msg`` as ``interseg_msgs/msg/<Name>``."""
    types: Typesdict = {}
    for path in sorted(MSG_DIR.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"{OUR_PACKAGE}/msg/{path.stem}"))
    return types


@lru_cache(maxsize=None)
def ros2_store() -> Typestore:
    """ROS2 Humble standard types + ours (used to write ``.mcap`` and as a fallback for reading)."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    ts.register(our_types())
    return ts


@lru_cache(maxsize=None)
def ros1_store() -> Typestore:
    """ROS1 Noetic standard types + ours (used to write ``.bag``)."""
    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(our_types())
    # Noetic's store lacks the TF messages; both spellings share one definition.
    tf_def = "geometry_msgs/TransformStamped[] transforms\n"
    for name in ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"):
        if name not in ts.types:
            ts.register(get_types_from_msg(tf_def, name))
    return ts


def store_for(ros_version: int) -> Typestore:
    return ros1_store() if ros_version == 1 else ros2_store()


def ros2_name(msgtype: str) -> str:
    """ROS2 form ``pkg/msg/Name`` of a type name given as ``pkg/Name`` or ``pkg/msg/Name``."""
    parts = msgtype.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return msgtype.strip()


def ros1_name(msgtype: str) -> str:
    """ROS1 form ``pkg/Name`` of a type name."""
    parts = ros2_name(msgtype).split("/")
    return f"{parts[0]}/{parts[-1]}"


def stamp_to_ns(stamp: object) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time`` (ROS1 times are normalised to it)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)  # type: ignore[attr-defined]


def ns_to_sec_nsec(ns: int) -> tuple[int, int]:
    return int(ns) // 1_000_000_000, int(ns) % 1_000_000_000
