"""Bare ``.mcap`` files through the ``mcap`` package, decoded with rosbags typestores.

The typestore is built from the schemas embedded in the file (``ros2msg``, ``ros2idl`` or
``ros1msg``), so files made by ROS2 recorders, by mcap-ros1 converters and by our writer all
decode the same way, without depending on the installed ROS distribution's definitions.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from interseg_cli.io import library_errors
from interseg_cli.io.errors import RecordingError
from interseg_cli.io.typestore import ros2_name, ros2_store

MAGIC = b"\x89MCAP0\r\n"
RawMessage = tuple[str, str, int, object]
_TYPESTORES: dict[tuple, Any] = {}
"""Typestores by schema set: rosbags generates (de)serialiser code per typestore, ~50 ms, so files
with the same schemas (every recording we write) share one."""


class McapSource:
    """Summary of a bare .mcap (topics, counts, time span) and an iterator over its messages.

    A file without its footer (cut short) is scanned record by record: ``truncated`` is then True
    and ``readable`` counts the messages of every whole chunk.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.truncated = False
        self.readable = 0
        self._sorted = True
        with path.open("rb") as fh:
            fh.seek(max(path.stat().st_size - len(MAGIC), 0))
            tail_ok = fh.read() == MAGIC
        summary = self._summary() if tail_ok else None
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
    def _summary(self) -> Any:
        from mcap.reader import make_reader

        try:
            with self.path.open("rb") as fh:
                return make_reader(fh).get_summary()
        except library_errors.MCAP as err:
            raise RecordingError(f"{self.path}: not a valid mcap file: {err}") from err

    def _stream(self) -> Iterator[Any]:
        """Every record of the file in order; sets ``_scan_failed`` when it stops early."""
        from mcap.stream_reader import StreamReader

        self._scan_failed = False
        with self.path.open("rb") as fh:
            it = StreamReader(fh, record_size_limit=1 << 32).records
            while True:
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except library_errors.MCAP:  # cut record / cut chunk / bad compression: stop here
                    self._scan_failed = True
                    return
                yield rec

    def _scan(self) -> tuple[dict, dict, dict, tuple[int, int]]:
        from mcap.records import Channel, Message, Schema

        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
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
    def _typestore(self) -> Any:
        key = tuple(sorted((s.name, s.encoding, s.data) for s in self._schemas.values()))
        if key not in _TYPESTORES:
            if len(_TYPESTORES) > 32:
                _TYPESTORES.clear()
            _TYPESTORES[key] = self._build_typestore()
        return _TYPESTORES[key]

    def _build_typestore(self) -> Any:
        ts = get_typestore(Stores.EMPTY)
        types: dict[str, Any] = {}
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
                raise RecordingError(f"{self.path}: schema {sch.name!r} ({sch.encoding}) does not "
                                     f"parse: {err}") from err
        if not self._schemas or fallback:
            base = dict(ros2_store().fielddefs)
            base.update(types)
            types = base
        ts.register(types)
        return ts

    def _deserializer(self, channel: Any) -> tuple[str, Any]:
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
    def iterate(self, wanted: set[str] | None) -> Iterator[RawMessage]:
        """(topic, type, log time, rosbags object) in log-time order."""
        deser = {cid: self._deserializer(ch) for cid, ch in self._channels.items()}
        topic_of = {cid: ch.topic for cid, ch in self._channels.items()}
        if not self.truncated:
            from mcap.reader import make_reader

            with self.path.open("rb") as fh:
                for _, ch, msg in make_reader(fh).iter_messages(
                        topics=sorted(wanted) if wanted is not None else None, log_time_order=True):
                    t, fn = deser[ch.id]
                    yield ch.topic, t, msg.log_time, fn(msg.data, t)
            return
        from mcap.records import Message

        records = (r for r in self._stream() if isinstance(r, Message) and r.channel_id in deser
                   and (wanted is None or topic_of[r.channel_id] in wanted))
        if not self._sorted:
            records = iter(sorted(records, key=lambda r: r.log_time))
        for r in records:
            t, fn = deser[r.channel_id]
            yield topic_of[r.channel_id], t, r.log_time, fn(r.data, t)
