"""A content fingerprint of a recording, cheap to compute on a multi-GB file.

``size`` plus a SHA-256 of the first and the last MiB of each file: the head holds the file header
and the first chunk, the tail the MCAP summary (chunk index, statistics) or the ROS1 index (chunk
infos with their time ranges), so a file recorded again at the same path gets another fingerprint
while a copy or a move keeps it. A ROS2 bag directory hashes its metadata.yaml and every storage
file the same way.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from interseg_cli.io.errors import RecordingError

EDGE = 1 << 20


def _file_part(h: hashlib._Hash, path: Path) -> None:
    size = path.stat().st_size
    h.update(f"{path.name}\0{size}\0".encode())
    with path.open("rb") as fh:
        h.update(fh.read(EDGE))
        if size > EDGE:
            fh.seek(max(size - EDGE, EDGE))
            h.update(fh.read(EDGE))


def recording_fingerprint(path: str | Path) -> str:
    """``"<total bytes>:<sha256 hex, 16 chars>"`` of a recording file or ROS2 bag directory."""
    p = Path(path)
    h = hashlib.sha256()
    try:
        if p.is_dir():
            files = sorted(x for x in p.iterdir() if x.is_file() and x.suffix in (".yaml", ".mcap", ".db3"))
        else:
            files = [p]
        total = 0
        for f in files:
            _file_part(h, f)
            total += f.stat().st_size
    except OSError as err:
        raise RecordingError(f"{p}: cannot read it to fingerprint it: {err.strerror}") from err
    return f"{total}:{h.hexdigest()[:16]}"
