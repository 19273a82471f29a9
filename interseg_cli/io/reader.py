"""One entry point for every recording format: :func:`open_recording`.

Formats: a ROS1 ``.bag`` (uncompressed, bz2 or lz4 chunks; rosbags), a ROS2 bag directory
(sqlite3 or mcap storage; rosbags), and a bare ``.mcap`` with ROS2 (cdr/ros2msg) or ROS1
(ros1/ros1msg) encodings, read with the ``mcap`` package and decoded with a rosbags typestore
built from the schemas embedded in the file (rosbags itself refuses the ros1 profile).

A truncated ``.mcap`` or ``.bag`` (a recorder that crashed) raises
:class:`~interseg_cli.errors.TruncatedRecordingError` naming how many messages are whole; with
``recover=True`` those are read and one :class:`TruncationWarning` is issued. ROS1 bags are walked
record by record then (:mod:`.bag1`), so the messages of a partly written chunk are kept too.

Integrity: ``verify=True`` (the default) checks the CRCs of every MCAP chunk read and of the
summary; bz2 block CRCs and lz4 content checksums of ROS1 chunks are always checked by their
codecs. :meth:`Recording.verify` reads every byte once and checks everything the container carries.
Damaged bytes raise :class:`~interseg_cli.errors.RecordingError` naming the file and the chunk or
offset.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from interseg_cli.errors import InterSegError
from interseg_cli.io import bag1, library_errors
from interseg_cli.io.decode import decode
from interseg_cli.io.errors import DecodeError, RecordingError, TruncatedRecordingError
from interseg_cli.io.truncation import TruncationWarning
from interseg_cli.io.types import Message
from interseg_cli.io.typestore import ros2_name, ros2_store

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader

FORMATS: tuple[str, ...] = ("ros1", "ros2-sqlite3", "ros2-mcap", "mcap")
MCAP_MAGIC = b"\x89MCAP0\r\n"
RawMessage = tuple[str, str, int, object]  # topic, ROS2 type, log time ns, rosbags message object


def one_line(err: BaseException) -> str:
    """The first line of an exception's text (rosbags quotes whole message definitions)."""
    lines = [ln for ln in str(err).strip().splitlines() if ln.strip()]
    if not lines:
        return type(err).__name__
    return lines[0] + (" ..." if len(lines) > 1 else "")


class Recording:
    """An opened recording. ``topics``: name -> (ROS2-form type, message count)."""

    def __init__(
        self,
        path: Path,
        format: str,
        topics: dict[str, tuple[str, int]],
        start_ns: int,
        end_ns: int,
        iterate: Callable[[set[str] | None], Iterator[RawMessage]],
        truncated: bool = False,
        verify: Callable[[], None] | None = None,
    ) -> None:
        self.path = path
        self.format = format
        self.topics = dict(sorted(topics.items()))
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.truncated = truncated
        self._iterate = iterate
        self._verify = verify

    def verify(self) -> None:
        """Read the whole container once and check every checksum it carries (MCAP chunk,
        data-section and summary CRCs; bz2/lz4 checks and record structure of ROS1 chunks).
        Raises RecordingError naming the first damaged place; a no-op for sqlite3 bags."""
        if self._verify is not None:
            self._verify()

    @property
    def duration_s(self) -> float:
        return max(self.end_ns - self.start_ns, 0) / 1e9

    @property
    def message_count(self) -> int:
        return sum(c for _, c in self.topics.values())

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
            except (*library_errors.ROSBAGS, *library_errors.MCAP) as err:  # SerdeError, struct.error...
                raise DecodeError(f"{self.path}: a message does not deserialise: {one_line(err)}") from err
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


def open_recording(path: str | Path, *, recover: bool = False, verify: bool = True) -> Recording:
    """Open a ROS1 .bag, a ROS2 bag directory or a bare .mcap (see the module docstring).
    ``recover``: read what is whole of a truncated file; ``verify``: check MCAP CRCs."""
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"{p}: no such file or directory")
    if p.is_dir():
        return _open_ros2_dir(p, recover, verify)
    size = p.stat().st_size
    if size == 0:
        raise RecordingError(f"{p}: empty file (0 bytes), not a recording")
    with p.open("rb") as fh:
        head = fh.read(16)
    if head.startswith(bag1.MAGIC[:9]):
        return _open_bag1(p, recover)
    if head.startswith(MCAP_MAGIC):
        return _open_mcap(p, recover, verify)
    if head.startswith(b"SQLite format 3"):
        raise RecordingError(
            f"{p}: a bare sqlite3 file; open the ROS2 bag directory holding it and its metadata.yaml"
        )
    raise RecordingError(f"{p}: not a recording (expected a ROS1 .bag, a .mcap or a ROS2 bag directory)")


def _truncated(path: Path, readable: int, recover: bool) -> None:
    if not recover:
        raise TruncatedRecordingError(
            f"{path} is truncated: the recording was cut short mid-record "
            f"({readable} messages readable); pass --recover to use them",
            readable=readable,
        )
    warnings.warn(
        f"{path} is truncated: reading its {readable} complete messages", TruncationWarning, stacklevel=3
    )


# -- rosbags: ROS1 bags and ROS2 directories ---------------------------------------------------


def _anyreader(p: Path) -> AnyReader:
    from rosbags.highlevel import AnyReader

    return AnyReader([p], default_typestore=ros2_store())


def _anyreader_recording(p: Path, fmt: str) -> Recording:
    try:
        with _anyreader(p) as r:
            topics = {
                name: (ros2_name(info.msgtype or "unknown"), int(info.msgcount))
                for name, info in r.topics.items()
            }
            # rosbags' end_time is one past the last message (ROS1 and ROS2 alike)
            start, end = (r.start_time, r.end_time - 1) if r.message_count else (0, 0)
    except library_errors.ROSBAGS as err:
        raise RecordingError(f"{p}: cannot read {fmt} recording: {one_line(err)}") from err

    def iterate(wanted: set[str] | None) -> Iterator[RawMessage]:
        with _anyreader(p) as r:
            conns = [c for c in r.connections if wanted is None or c.topic in wanted]
            if not conns:
                return
            it = r.messages(connections=conns)
            while True:
                try:
                    conn, stamp, raw = next(it)
                except StopIteration:
                    return
                except library_errors.ROSBAGS as err:  # lz4/bz2 checksum errors, ReaderError
                    raise RecordingError(f"{p}: damaged: {_where_damaged(p, fmt, err)}") from err
                yield conn.topic, ros2_name(conn.msgtype), stamp, r.deserialize(raw, conn.msgtype)

    return Recording(
        p, fmt, topics, start, end, iterate, verify=(lambda: _verify_bag1(p)) if fmt == "ros1" else None
    )


def _where_damaged(p: Path, fmt: str, err: Exception) -> str:
    """The place a reading error of rosbags comes from: for a ROS1 bag, the first chunk whose
    data does not decode or whose records do not parse (found by walking the file)."""
    where = bag1.find_damage(p) if fmt == "ros1" else None
    return where or f"{type(err).__name__}: {one_line(err)}"


def _verify_bag1(p: Path) -> None:
    where = bag1.find_damage(p)
    if where is not None:
        raise RecordingError(f"{p}: damaged: {where}")


def _open_ros2_dir(p: Path, recover: bool, verify: bool) -> Recording:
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
    if storage == "mcap" and len(files) == 1:
        # one file (the usual case, and what a ros2 recorder that crashed leaves without its
        # footer): read it with mcap's reader, which checks its CRCs
        rec = _open_mcap(files[0], recover, verify)
        rec.path, rec.format = p, "ros2-mcap"
        return rec
    rec = _anyreader_recording(p, f"ros2-{storage}")
    if storage == "mcap":
        rec._verify = lambda: _verify_mcaps(files)
    return rec


def _verify_mcaps(paths: list[Path]) -> None:
    from interseg_cli.io.mcap_source import McapSource

    for path in paths:
        McapSource(path, verify=True).verify()


def _open_bag1(p: Path, recover: bool) -> Recording:
    index_pos = bag1.read_index_pos(p)
    if index_pos is None:
        raise RecordingError(f"{p}: not a ROS1 bag (bad header)")
    size = p.stat().st_size
    if 0 < index_pos < size:
        try:
            return _anyreader_recording(p, "ros1")
        except RecordingError as err:
            scan = bag1.scan(p)
            if scan.complete:
                raise
            if not scan.cut:  # damage in the middle, not a recorder that crashed
                raise RecordingError(f"{p}: damaged at {scan.stopped}") from err
    else:  # no index (index_pos 0 or past the end): the recorder never finished the file
        scan = bag1.scan(p)
        if not scan.complete and not scan.cut:
            raise RecordingError(f"{p}: damaged at {scan.stopped} (the bag has no index)")
        scan.complete = False
    _truncated(p, scan.message_count, recover)
    return _scanned_bag1(p, scan)


def _scanned_bag1(p: Path, scan: bag1.ScanResult) -> Recording:
    """A ROS1 bag read through its own record walk (no index, or a cut one)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.EMPTY)
    for c in scan.connections.values():
        try:
            ts.register(get_types_from_msg(c.msgdef, ros2_name(c.msgtype)))
        except library_errors.ROSBAGS as err:  # TypesysError on a definition it cannot parse
            raise RecordingError(
                f"{p}: connection {c.conn} ({c.topic}) has a message definition "
                f"of {c.msgtype or 'no type'} that does not parse: {one_line(err)}"
            ) from err
    counts: dict[str, tuple[str, int]] = {}
    for c in scan.connections.values():
        counts.setdefault(c.topic, (ros2_name(c.msgtype), 0))
    ids, per_conn = np.unique(scan.conns, return_counts=True)
    for conn, n in zip(ids.tolist(), per_conn.tolist()):
        c = scan.connections[conn]
        counts[c.topic] = (counts[c.topic][0], counts[c.topic][1] + n)
    start = int(scan.times[0]) if scan.times.size else 0
    end = int(scan.times[-1]) if scan.times.size else 0

    def iterate(wanted: set[str] | None) -> Iterator[RawMessage]:
        conns = None if wanted is None else {c.conn for c in scan.connections.values() if c.topic in wanted}
        for stamp, conn, raw in _bag1_messages(p, scan, conns):
            c = scan.connections[conn]
            t = ros2_name(c.msgtype)
            yield c.topic, t, stamp, ts.deserialize_ros1(raw, t)

    return Recording(
        p, "ros1", counts, start, end, iterate, truncated=not scan.complete, verify=lambda: _verify_bag1(p)
    )


def _bag1_messages(
    p: Path, scan: bag1.ScanResult, conns: set[int] | None
) -> Iterator[tuple[int, int, bytes]]:
    try:
        yield from bag1.iter_messages(p, scan, conns)
    except bag1.BagDamage as err:
        raise RecordingError(f"{p}: damaged: {err} (the file changed since it was opened?)") from err


# -- bare .mcap --------------------------------------------------------------------------------


def _open_mcap(p: Path, recover: bool, verify: bool) -> Recording:
    from interseg_cli.io.mcap_source import McapSource

    src = McapSource(p, verify=verify)
    if src.truncated:
        _truncated(p, src.readable, recover)
    return Recording(
        p,
        "mcap",
        src.topics,
        src.start_ns,
        src.end_ns,
        src.iterate,
        truncated=src.truncated,
        verify=src.verify,
    )
