"""One entry point for every recording format: :func:`open_recording`.

Formats: a ROS1 ``.bag`` (uncompressed, bz2 or lz4 chunks; rosbags), a ROS2 bag directory
(sqlite3 or mcap storage; rosbags), and a bare ``.mcap`` with ROS2 (cdr/ros2msg) or ROS1
(ros1/ros1msg) encodings, read with the ``mcap`` package and decoded with a rosbags typestore
built from the schemas embedded in the file (rosbags itself refuses the ros1 profile).

A truncated ``.mcap`` or ``.bag`` (a recorder that crashed) raises
:class:`~interseg_cli.errors.TruncatedRecordingError` naming how many messages are whole; with
``recover=True`` those are read and one :class:`TruncationWarning` is issued.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from interseg_cli.errors import InterSegError
from interseg_cli.io.errors import DecodeError, RecordingError, TruncatedRecordingError
from interseg_cli.io import bag1, library_errors
from interseg_cli.io.decode import decode
from interseg_cli.io.typestore import ros2_name, ros2_store
from interseg_cli.io.types import Message

FORMATS: tuple[str, ...] = ("ros1", "ros2-sqlite3", "ros2-mcap", "mcap")
MCAP_MAGIC = b"\x89MCAP0\r\n"
RawMessage = tuple[str, str, int, object]  # topic, ROS2 type, log time ns, rosbags message object


class TruncationWarning(UserWarning):
    """A truncated recording is being read in recovery mode: its cut tail is lost."""


class Recording:
    """An opened recording. ``topics``: name -> (ROS2-form type, message count)."""

    def __init__(self, path: Path, format: str, topics: dict[str, tuple[str, int]],
                 start_ns: int, end_ns: int, iterate: Callable[[set[str] | None], Iterator[RawMessage]],
                 truncated: bool = False) -> None:
        self.path = path
        self.format = format
        self.topics = dict(sorted(topics.items()))
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.truncated = truncated
        self._iterate = iterate

    @property
    def duration_s(self) -> float:
        return max(self.end_ns - self.start_ns, 0) / 1e9

    @property
    def message_count(self) -> int:
        return sum(c for _, c in self.topics.values())

    def topics_of_type(self, *msgtypes: str) -> list[str]:
        """Topics whose type (ROS2 form) is one of ``msgtypes``."""
        return [t for t, (ty, _) in self.topics.items() if ty in msgtypes]

    def raw_messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """(topic, type, log time ns, rosbags object) in log-time order, not decoded further.
        A payload that does not deserialise raises DecodeError naming the file and topic."""
        it = self._iterate(set(topics) if topics is not None else None)
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except InterSegError:
                raise
            except (*library_errors.ROSBAGS, *library_errors.MCAP) as err:
                raise DecodeError(f"{self.path}: a message does not deserialise: {err}") from err
            yield item

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[Message]:
        """Decoded messages in log-time order (dataclasses of io/types.py, others raw)."""
        for topic, msgtype, stamp, obj in self.raw_messages(topics):
            yield Message(topic, msgtype, stamp, decode(msgtype, obj, topic))

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def __repr__(self) -> str:
        return f"Recording({str(self.path)!r}, format={self.format!r}, topics={len(self.topics)})"


def open_recording(path: str | Path, *, recover: bool = False) -> Recording:
    """Open a ROS1 .bag, a ROS2 bag directory or a bare .mcap (see the module docstring)."""
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"{p}: no such file or directory")
    if p.is_dir():
        return _open_ros2_dir(p, recover)
    size = p.stat().st_size
    if size == 0:
        raise RecordingError(f"{p}: empty file (0 bytes), not a recording")
    with p.open("rb") as fh:
        head = fh.read(16)
    if head.startswith(bag1.MAGIC[:9]):
        return _open_bag1(p, recover)
    if head.startswith(MCAP_MAGIC):
        return _open_mcap(p, recover)
    if head.startswith(b"SQLite format 3"):
        raise RecordingError(f"{p}: a bare sqlite3 file; open the ROS2 bag directory holding it "
                             "and its metadata.yaml")
    raise RecordingError(f"{p}: not a recording (expected a ROS1 .bag, a .mcap or a ROS2 bag directory)")


def _truncated(path: Path, readable: int, recover: bool) -> None:
    if not recover:
        raise TruncatedRecordingError(
            f"{path} is truncated: the recording was cut short mid-record "
            f"({readable} messages readable); pass --recover to use them", readable=readable)
    warnings.warn(f"{path} is truncated: reading its {readable} complete messages",
                  TruncationWarning, stacklevel=3)


# -- rosbags: ROS1 bags and ROS2 directories ---------------------------------------------------

def _anyreader(p: Path):  # noqa: ANN202
    from rosbags.highlevel import AnyReader

    return AnyReader([p], default_typestore=ros2_store())


def _anyreader_recording(p: Path, fmt: str) -> Recording:
    try:
        with _anyreader(p) as r:
            topics = {name: (ros2_name(info.msgtype or "unknown"), int(info.msgcount))
                      for name, info in r.topics.items()}
            # rosbags' end_time is one past the last message (ROS1 and ROS2 alike)
            start, end = (r.start_time, r.end_time - 1) if r.message_count else (0, 0)
    except library_errors.ROSBAGS as err:
        raise RecordingError(f"{p}: cannot read {fmt} recording: {err}") from err

    def iterate(wanted: set[str] | None) -> Iterator[RawMessage]:
        with _anyreader(p) as r:
            conns = [c for c in r.connections if wanted is None or c.topic in wanted]
            if not conns:
                return
            for conn, stamp, raw in r.messages(connections=conns):
                yield conn.topic, ros2_name(conn.msgtype), stamp, r.deserialize(raw, conn.msgtype)

    return Recording(p, fmt, topics, start, end, iterate)


def _open_ros2_dir(p: Path, recover: bool) -> Recording:
    meta = p / "metadata.yaml"
    if not meta.is_file():
        inside = sorted(x.name for x in p.iterdir() if x.suffix in (".mcap", ".db3"))[:3]
        hint = f" (it holds {', '.join(inside)}: open a .mcap directly)" if inside else ""
        raise RecordingError(f"{p}: directory has no metadata.yaml, not a ROS2 bag{hint}")
    m = re.search(r"storage_identifier:\s*['\"]?(\w+)", meta.read_text(errors="replace"))
    storage = m.group(1) if m else "sqlite3"
    if storage not in ("sqlite3", "mcap"):
        raise RecordingError(f"{meta}: unknown storage_identifier {storage!r} (sqlite3, mcap)")
    files = sorted(p.glob("*.mcap"))
    if storage == "mcap" and len(files) == 1 and not _ends_with_magic(files[0]):
        # a ros2 recorder that crashed: its metadata may be fine but the file has no footer
        rec = _open_mcap(files[0], recover)
        rec.path, rec.format = p, "ros2-mcap"
        return rec
    return _anyreader_recording(p, f"ros2-{storage}")


def _ends_with_magic(path: Path) -> bool:
    with path.open("rb") as fh:
        fh.seek(max(path.stat().st_size - len(MCAP_MAGIC), 0))
        return fh.read() == MCAP_MAGIC


def _open_bag1(p: Path, recover: bool) -> Recording:
    index_pos = bag1.read_index_pos(p)
    if index_pos is None:
        raise RecordingError(f"{p}: not a ROS1 bag (bad header)")
    size = p.stat().st_size
    if 0 < index_pos < size:
        try:
            return _anyreader_recording(p, "ros1")
        except RecordingError:
            scan = bag1.scan(p)
            if scan.complete:
                raise
    else:
        scan = bag1.scan(p)
    _truncated(p, len(scan.messages), recover)
    return _scanned_bag1(p, scan)


def _scanned_bag1(p: Path, scan: bag1.ScanResult) -> Recording:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.EMPTY)
    for c in scan.connections.values():
        ts.register(get_types_from_msg(c.msgdef, ros2_name(c.msgtype)))
    counts: dict[str, tuple[str, int]] = {}
    for c in scan.connections.values():
        counts.setdefault(c.topic, (ros2_name(c.msgtype), 0))
    for _, conn, _ in scan.messages:
        c = scan.connections[conn]
        counts[c.topic] = (counts[c.topic][0], counts[c.topic][1] + 1)
    stamps = [m[0] for m in scan.messages]

    def iterate(wanted: set[str] | None) -> Iterator[RawMessage]:
        for stamp, conn, raw in scan.messages:
            c = scan.connections[conn]
            if wanted is None or c.topic in wanted:
                t = ros2_name(c.msgtype)
                yield c.topic, t, stamp, ts.deserialize_ros1(raw, t)

    return Recording(p, "ros1", counts, min(stamps, default=0), max(stamps, default=0), iterate,
                     truncated=True)


# -- bare .mcap --------------------------------------------------------------------------------

def _open_mcap(p: Path, recover: bool) -> Recording:
    from interseg_cli.io.mcap_source import McapSource

    src = McapSource(p)
    if src.truncated:
        _truncated(p, src.readable, recover)
    return Recording(p, "mcap", src.topics, src.start_ns, src.end_ns, src.iterate,
                     truncated=src.truncated)
