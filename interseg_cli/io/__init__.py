"""interseg_cli.io: reading and writing robot recordings.

- :func:`open_recording` (``reader``): ROS1 .bag, ROS2 bag directories, bare .mcap -> decoded
  messages (``types``) in time order; truncated files raise or are recovered.
- :class:`RecordingWriter` (``writer``): ROS2 .mcap (zstd, schemas embedded) or ROS1 .bag.
- :func:`load_episode` (``episode``): synchronised Observations + ActionEvents + TF.
- :class:`TfBuffer` (``tf``), :class:`TopicProfile` / :func:`load_profile` (``profile``),
  :func:`depth_to_metres` (``images``).

Names are imported lazily so ``import interseg_cli.io.types`` stays light (no rosbags/OpenCV).
"""

from __future__ import annotations

from interseg_cli._lazy import lazy_exports

_EXPORTS = {
    "open_recording": "reader",
    "Recording": "reader",
    "TruncationWarning": "reader",
    "RecordingWriter": "writer",
    "depth_to_mm": "writer",
    "load_episode": "episode",
    "TfBuffer": "tf",
    "TfError": "tf",
    "TopicProfile": "profile",
    "load_profile": "profile",
    "ROLES": "profile",
    "SyncConfig": "sync",
    "depth_to_metres": "images",
}

__getattr__, __all__ = lazy_exports("interseg_cli.io", _EXPORTS)
