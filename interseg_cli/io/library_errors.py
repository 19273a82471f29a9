"""The exceptions the reading libraries raise on bad input, named so io converts exactly those
(into :mod:`interseg_cli.io.errors`, with the file and what failed) at its edge."""

from __future__ import annotations

import struct

from mcap.exceptions import McapError
from rosbags.highlevel import AnyReaderError
from rosbags.rosbag1 import ReaderError as Rosbag1ReaderError
from rosbags.rosbag2 import ReaderError as Rosbag2ReaderError
from rosbags.serde import SerdeError
from rosbags.typesys import TypesysError
from zstandard import ZstdError

# What parsing cut or corrupt bytes raises in pure-Python readers (and in rosbags' generated
# deserialisers): short reads, bad offsets, bad text, unexpected values.
BAD_BYTES: tuple[type[Exception], ...] = (
    struct.error,
    EOFError,
    OSError,
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    OverflowError,
)
# bz2 (OSError, ValueError), lz4.frame (RuntimeError), zstandard (ZstdError) on a corrupt chunk
DECOMPRESSION: tuple[type[Exception], ...] = (OSError, ValueError, EOFError, RuntimeError, ZstdError)
# rosbags decompresses ROS1 chunks itself (bz2/lz4 errors pass through) and asserts that an index
# entry's time matches its message record (a damaged index fails that assertion)
ROSBAGS: tuple[type[Exception], ...] = (
    AnyReaderError,
    Rosbag1ReaderError,
    Rosbag2ReaderError,
    SerdeError,
    TypesysError,
    AssertionError,
    *BAD_BYTES,
    *DECOMPRESSION,
)
MCAP: tuple[type[Exception], ...] = (McapError, *BAD_BYTES, *DECOMPRESSION)
SCHEMA: tuple[type[Exception], ...] = (TypesysError, *BAD_BYTES)
