"""Bare ``.mcap`` files through the ``mcap`` package, decoded with rosbags typestores.

The typestore is built from the schemas embedded in the file (``ros2msg``, ``ros2idl`` or
``ros1msg``), so files made by ROS2 recorders, by mcap-ros1 converters and by our writer all
decode the same way, without depending on the installed ROS distribution's definitions.

Integrity (``verify``, the default): the CRC of every chunk's records is checked as the chunk is
read, and the summary section's CRC when the file is opened; :meth:`McapSource.verify` reads the
whole file once and also checks the data-section CRC of the DataEnd record. A damaged file raises
:class:`~interseg_cli.errors.RecordingError` naming the chunk (its offset and time range).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from rosbags.typesys import (
    Stores,
    get_types_from_idl,
    get_types_from_msg,
    get_typestore,
)

from interseg_cli.io import library_errors
from interseg_cli.io.errors import RecordingError
from interseg_cli.io.typestore import ros2_name, ros2_store

if TYPE_CHECKING:
    from mcap.records import Channel, McapRecord, Message, Schema
    from mcap.stream_reader import CRCValidationError
    from mcap.summary import Summary
    from rosbags.interfaces.typing import Typesdict
    from rosbags.typesys.store import Typestore

MAGIC = b"\x89MCAP0\r\n"
FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, record length, summary_start, summary_offset_start, crc
RawMessage = tuple[str, str, int, object]
Deserializer = Callable[[bytes | memoryview, str], object]
_TYPESTORES: dict[tuple[tuple[str, str, bytes], ...], Typestore] = {}
"""Typestores by schema set: rosbags generates (de)serialiser code per typestore, ~50 ms, so files
with the same schemas (every recording we write) share one."""


class McapSource:
    """Summary of a bare .mcap (topics, counts, time span) and an iterator over its messages.

    A file without its footer (cut short) is scanned record by record: ``truncated`` is then True
    and ``readable`` counts the messages of every whole chunk. ``verify``: check CRCs (see the
    module docstring).
    """

    def __init__(self, path: Path, verify: bool = True) -> None:
        self.path = path
        self.verify_crcs = verify
        self.truncated = False
        self.readable = 0
        self._sorted = True
        with path.open("rb") as fh:
            fh.seek(max(path.stat().st_size - len(MAGIC), 0))
            tail_ok = fh.read() == MAGIC
        summary = self._summary() if tail_ok else None
        self._chunk_indexes = list(summary.chunk_indexes) if summary is not None else []
        if summary is not None and verify:
            self._check_summary_crc()
        if summary is not None and summary.statistics is not None:
            self._schemas, self._channels = dict(summary.schemas), dict(summary.channels)
            st = summary.statistics
            counts = dict(st.channel_message_counts)
            self.start_ns, self.end_ns = int(st.message_start_time), int(st.message_end_time)
        else:  # no summary (or no footer): one linear pass
            self._schemas, self._channels, counts, span = self._scan()
            self.start_ns, self.end_ns = span
            self.truncated = not tail_ok or self._scan_failed
            self.readable = sum(counts.values())
        self.topics: dict[str, tuple[str, int]] = {}
        for cid, ch in self._channels.items():
            sch = self._schemas.get(ch.schema_id)
            name = ros2_name(sch.name) if sch is not None else "unknown"
            prev = self.topics.get(ch.topic, (name, 0))[1]
            self.topics[ch.topic] = (name, prev + int(counts.get(cid, 0)))
        self._ts = self._typestore()

    # -- container ---------------------------------------------------------------------------
    def _summary(self) -> Summary | None:
        from mcap.reader import make_reader

        try:
            with self.path.open("rb") as fh:
                return make_reader(fh).get_summary()
        except library_errors.MCAP as err:
            raise RecordingError(f"{self.path}: not a valid mcap file: {_why(err)}") from err

    def _check_summary_crc(self) -> None:
        """The footer's CRC of the summary section (0 = not written)."""
        import zlib

        size = self.path.stat().st_size
        with self.path.open("rb") as fh:
            fh.seek(size - len(MAGIC) - FOOTER_SIZE)
            footer = fh.read(FOOTER_SIZE)
            if len(footer) != FOOTER_SIZE or footer[0] != 0x02:
                raise RecordingError(f"{self.path}: damaged: no footer record before the end magic")
            summary_start, _, crc = struct.unpack_from("<QQI", footer, 9)
            if crc == 0 or summary_start == 0:
                return
            end = size - len(MAGIC) - 4
            if not 0 < summary_start <= end:
                raise RecordingError(
                    f"{self.path}: damaged: the footer points its summary at "
                    f"offset {summary_start}, outside the file"
                )
            fh.seek(summary_start)
            got = zlib.crc32(fh.read(end - summary_start))
        if got != crc:
            raise RecordingError(
                f"{self.path}: damaged: the summary section (offset {summary_start}"
                f") fails its CRC check (expected {crc:08x}, computed {got:08x}); "
                "--no-verify reads it anyway"
            )

    def _stream(self, validate: bool | None = None) -> Iterator[McapRecord]:
        """Every record of the file in order. Stops quietly where the file ends mid-record
        (``_scan_failed`` True: a cut file); damage raises RecordingError naming the offset."""
        from mcap.exceptions import EndOfFile
        from mcap.stream_reader import CRCValidationError, StreamReader

        self._scan_failed = False
        check = self.verify_crcs if validate is None else validate
        with self.path.open("rb") as fh:
            it = StreamReader(fh, record_size_limit=1 << 32, validate_crcs=check).records
            while True:
                before = fh.tell()
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except EndOfFile:  # the file ends inside a record: cut short
                    self._scan_failed = True
                    return
                except CRCValidationError as err:
                    raise RecordingError(
                        f"{self.path}: damaged: {_crc_place(err, before)} fails its "
                        f"CRC check (expected {err.expected:08x}, computed "
                        f"{err.actual:08x}); --no-verify reads it anyway"
                    ) from err
                except library_errors.MCAP as err:  # bad opcode, bad compression, garbage lengths
                    raise RecordingError(
                        f"{self.path}: damaged: the record after offset {before} does not parse: {_why(err)}"
                    ) from err
                yield rec

    def verify(self) -> None:
        """Read the whole file once checking every CRC it carries (chunks, data section,
        summary); raises RecordingError naming the first damaged place."""
        if not self.truncated:
            self._check_summary_crc()
        for _ in self._stream(validate=True):
            pass

    def _scan(self) -> tuple[dict[int, Schema], dict[int, Channel], dict[int, int], tuple[int, int]]:
        from mcap.records import Channel, Message, Schema

        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] = {}
        lo, hi, last = None, None, -1
        for rec in self._stream():
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                lo = rec.log_time if lo is None else min(lo, rec.log_time)
                hi = rec.log_time if hi is None else max(hi, rec.log_time)
                self._sorted &= rec.log_time >= last
                last = rec.log_time
        return schemas, channels, counts, (lo or 0, hi or 0)

    # -- types -------------------------------------------------------------------------------
    def _typestore(self) -> Typestore:
        key = tuple(sorted((s.name, s.encoding, s.data) for s in self._schemas.values()))
        if key not in _TYPESTORES:
            if len(_TYPESTORES) > 32:
                _TYPESTORES.clear()
            _TYPESTORES[key] = self._build_typestore()
        return _TYPESTORES[key]

    def _build_typestore(self) -> Typestore:
        ts = get_typestore(Stores.EMPTY)
        types: Typesdict = {}
        fallback = False
        for sch in self._schemas.values():
            text = sch.data.decode(errors="replace")
            try:
                if sch.encoding in ("ros2msg", "ros1msg"):
                    types.update(get_types_from_msg(text, ros2_name(sch.name)))
                elif sch.encoding == "ros2idl":
                    types.update(get_types_from_idl(text))
                else:
                    fallback = True
            except library_errors.SCHEMA as err:
                raise RecordingError(
                    f"{self.path}: schema {sch.name!r} ({sch.encoding}) does not parse: {_why(err)}"
                ) from err
        if not self._schemas or fallback:
            base = dict(ros2_store().fielddefs)
            base.update(types)
            types = base
        try:
            ts.register(types)
        except library_errors.SCHEMA as err:  # a schema naming types no schema defines
            raise RecordingError(f"{self.path}: its schemas do not form a type system: {_why(err)}") from err
        return ts

    def _deserializer(self, channel: Channel) -> tuple[str, Deserializer]:
        sch = self._schemas.get(channel.schema_id)
        msgtype = ros2_name(sch.name) if sch is not None else "unknown"
        enc = channel.message_encoding
        if sch is None or sch.encoding not in ("ros2msg", "ros2idl", "ros1msg"):
            return msgtype, lambda raw, t: bytes(raw)  # schema-less or foreign: raw bytes
        if enc == "cdr":
            return msgtype, self._ts.deserialize_cdr
        if enc == "ros1":
            return msgtype, self._ts.deserialize_ros1
        return msgtype, lambda raw, t: bytes(raw)  # other encodings (json, protobuf): raw bytes

    # -- messages ----------------------------------------------------------------------------
    def _indexed_messages(self, wanted: set[str] | None) -> Iterator[tuple[Channel, Message]]:
        """(channel, message record) through the summary's chunk index, in log-time order;
        a chunk that fails its CRC or does not decompress raises RecordingError naming it."""
        from mcap.reader import make_reader

        with self.path.open("rb") as fh:
            it = make_reader(fh, validate_crcs=self.verify_crcs).iter_messages(
                topics=sorted(wanted) if wanted is not None else None, log_time_order=True
            )
            while True:
                try:
                    _, ch, msg = next(it)
                except StopIteration:
                    return
                except library_errors.MCAP as err:  # CRCValidationError, zstd/lz4 errors, EndOfFile
                    raise RecordingError(f"{self.path}: damaged: {self._damaged_chunk(err)}") from err
                yield ch, msg

    def _damaged_chunk(self, err: Exception) -> str:
        """Which chunk of the index ``err`` came from: the first one that fails to read."""
        from mcap.data_stream import ReadDataStream
        from mcap.records import Chunk
        from mcap.stream_reader import CRCValidationError, get_chunk_data_stream

        with self.path.open("rb") as fh:
            for ci in self._chunk_indexes:
                place = (
                    f"chunk at offset {ci.chunk_start_offset} (log times "
                    f"{ci.message_start_time}..{ci.message_end_time})"
                )
                try:
                    fh.seek(ci.chunk_start_offset + 1 + 8)
                    get_chunk_data_stream(Chunk.read(ReadDataStream(fh)), validate_crc=self.verify_crcs)
                except CRCValidationError as bad:
                    return (
                        f"{place} fails its CRC check (expected {bad.expected:08x}, computed "
                        f"{bad.actual:08x}); --no-verify reads it anyway"
                    )
                except library_errors.MCAP as bad:
                    return f"{place} does not decode: {_why(bad)}"
        return f"a chunk does not read: {_why(err)}"

    def iterate(self, wanted: set[str] | None) -> Iterator[RawMessage]:
        """(topic, type, log time, rosbags object) in log-time order."""
        deser = {cid: self._deserializer(ch) for cid, ch in self._channels.items()}
        topic_of = {cid: ch.topic for cid, ch in self._channels.items()}
        if not self.truncated:
            for ch, msg in self._indexed_messages(wanted):
                t, fn = deser[ch.id]
                yield ch.topic, t, msg.log_time, fn(msg.data, t)
            return
        from mcap.records import Message

        records: Iterator[Message] = (
            r
            for r in self._stream()
            if isinstance(r, Message)
            and r.channel_id in deser
            and (wanted is None or topic_of[r.channel_id] in wanted)
        )
        if not self._sorted:
            records = iter(sorted(records, key=lambda r: r.log_time))
        for r in records:
            t, fn = deser[r.channel_id]
            yield topic_of[r.channel_id], t, r.log_time, fn(r.data, t)


def _why(err: Exception) -> str:
    """One line for an exception of the mcap package or a codec (its text, else its type)."""
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def _crc_place(err: CRCValidationError, offset: int) -> str:
    """Where a CRCValidationError of the stream reader points: a chunk (its offset and time
    range) or the data section."""
    from mcap.records import Chunk

    rec = getattr(err, "record", None)
    if isinstance(rec, Chunk):
        return f"chunk at offset {offset} (log times {rec.message_start_time}..{rec.message_end_time})"
    return "the data section"
