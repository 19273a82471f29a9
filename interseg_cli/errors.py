"""The root error of the package and the configuration error every layer may raise.

Each layer owns its errors in ``<layer>/errors.py`` (``io.errors.RecordingError``,
``perception.errors.PerceptionError`` ...), all subclasses of :class:`InterSegError`. Only the CLI
turns them into ``error: ...`` on stderr and exit code 2; library code raises them with a message
that names the file/topic/key and what is wrong, converting the errors of the libraries it calls
(rosbags, mcap, open3d, MuJoCo) at its edge.
"""


class InterSegError(Exception):
    """Root of every user-facing error raised by interseg."""


class ConfigError(InterSegError):
    """A pipeline TOML / option value is invalid (the message names the key)."""


class OutputError(InterSegError):
    """An output path cannot be written, or would overwrite one of the command's inputs (base
    layer: raised by :mod:`interseg_cli.outputs` and :mod:`interseg_cli.atomic`)."""
