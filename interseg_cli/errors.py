"""One root error for the whole package, one subclass per layer.

Only the CLI turns these into ``error: ...`` on stderr and exit code 2; library code raises them
with a message that names the file/topic/key and what is wrong.
"""


class InterSegError(Exception):
    """Root of every user-facing error raised by interseg."""


class ConfigError(InterSegError):
    """A pipeline TOML / option value is invalid (the message names the key)."""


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


class SimError(InterSegError):
    """The simulator could not build or render a scene."""


class PerceptionError(InterSegError):
    """Perception could not process an observation (e.g. no valid depth)."""


class FeatureError(InterSegError):
    """A feature artifact (layout, codebook, table) is missing or inconsistent."""


class LearningError(InterSegError):
    """Labels / training data / weight files are missing or inconsistent."""


class RobotError(InterSegError):
    """A robot (simulated or real) failed to observe or execute."""


class OutputError(InterSegError):
    """An output path cannot be written, or would overwrite one of the command's inputs."""
