"""Atomic file output: write to a temporary file next to the target, rename on success.

Every artifact the package writes (tables, weights, reports, recordings, plots) goes through
:func:`atomic_path`, so a failed or interrupted job never leaves a half-written output.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from interseg_cli.errors import OutputError


@contextmanager
def atomic_path(target: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``target``; rename it onto ``target`` only on success,
    so a failed job never leaves a half-written output."""
    import tempfile  # only when something is written: ~2 ms to import

    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=suffix or target.suffix or ".tmp", dir=target.parent
        )
    except OSError as err:
        raise OutputError(f"{target}: cannot write ({err.strerror})") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs get the usual file mode
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        try:
            os.replace(tmp_path, target)
        except OSError as err:
            raise OutputError(f"{target}: cannot write ({err.strerror})") from None
    finally:
        if tmp_path.exists():
            tmp_path.unlink()
