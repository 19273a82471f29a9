"""The exception types the container libraries raise on bad bytes, so the io layer converts
exactly those (and nothing else, e.g. not a KeyboardInterrupt or a bug of ours surfacing as
NameError) into :class:`~interseg_cli.errors.RecordingError` naming the file."""

from __future__ import annotations

import struct
from functools import cache

DATA_ERRORS: tuple[type[Exception], ...] = (
    ValueError, KeyError, IndexError, TypeError, AssertionError, struct.error, EOFError, OSError,
    RuntimeError, OverflowError, MemoryError,
)
"""What parsing garbage raises in the libraries and codecs (struct, numpy, bz2 OSError, lz4
RuntimeError, UnicodeDecodeError, rosbags' assertions on index entries...)."""


@cache
def rosbags_errors() -> tuple[type[Exception], ...]:
    """rosbags' own error types plus :data:`DATA_ERRORS`."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Rosbag1Error
    from rosbags.rosbag2 import ReaderError as Rosbag2Error
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    return (AnyReaderError, Rosbag1Error, Rosbag2Error, SerdeError, TypesysError, *DATA_ERRORS)


@cache
def mcap_errors() -> tuple[type[Exception], ...]:
    """The mcap package's error types, zstandard's, plus :data:`DATA_ERRORS` (lz4 raises
    RuntimeError, a CRC mismatch is a ValueError)."""
    import zstandard
    from mcap.exceptions import McapError

    return (McapError, zstandard.ZstdError, *DATA_ERRORS)
