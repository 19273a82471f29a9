"""The warning a truncated recording gives when it is read in recovery mode (its own module: the
commands check for it without importing the reader, whose rosbags import costs ~50 ms)."""

from __future__ import annotations


class TruncationWarning(UserWarning):
    """A truncated recording is being read in recovery mode: its cut tail is lost."""
