"""Errors of the io layer: a recording cannot be opened, read or decoded (the message names the file)."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class RecordingError(InterSegError):
    """A recording cannot be opened or decoded (the message names the file)."""


class TruncatedRecordingError(RecordingError):
    """A recording was cut short; ``readable`` complete messages can be recovered."""

    def __init__(self, message: str, readable: int = 0) -> None:
        super().__init__(message)
        self.readable = readable


class DecodeError(RecordingError):
    """One message could not be decoded (unknown encoding, bad field layout...)."""


class MissingTopicError(RecordingError):
    """A role of the topic profile has no topic in the recording."""
