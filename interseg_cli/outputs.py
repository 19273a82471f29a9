"""Check output paths before any work starts: each can be written, none is one of the inputs.

A command names its inputs and outputs (flag or argument name -> path) once, at its start;
:func:`check_outputs` refuses, with one :class:`~interseg_cli.errors.OutputError` naming the flag
and the path, an output that resolves to an input or to another output, an existing directory or
device given as an output file, a path under a regular file, and a folder the user cannot create
files in (probed by creating and removing a temporary file, which is what the atomic write will
do). Nothing is created: missing parent folders are only checked to be creatable.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from interseg_cli.errors import OutputError

PathLike = str | Path
Paths = PathLike | Sequence[PathLike] | None


def _as_list(value: Paths) -> list[Path]:
    if value is None:
        return []
    if isinstance(value, (str, Path)):
        return [Path(value)]
    return [Path(v) for v in value]


def _nearest_existing(path: Path) -> Path:
    """``path`` itself or its closest ancestor that exists (``lexists``: a dangling link counts)."""
    p = path.absolute()
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def _check_creatable(flag: str, path: Path, folder: Path) -> None:
    """``folder`` (which will hold ``path``) exists or can be made, and accepts a new file."""
    anchor = _nearest_existing(folder.absolute())
    if not anchor.is_dir():
        raise OutputError(f"{flag} {path}: {anchor} is not a directory")
    import tempfile  # only when an output is checked: ~2 ms to import

    try:
        fd, probe = tempfile.mkstemp(prefix=".interseg-write-probe.", dir=anchor)
    except OSError as err:
        raise OutputError(f"{flag} {path}: cannot write in {anchor} ({err.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def check_output_file(flag: str, path: PathLike) -> None:
    """``path`` can be (re)written as a regular file by an atomic rename."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{flag} {path}: is a directory, not a file")
    if os.path.lexists(path) and not path.is_file():
        raise OutputError(f"{flag} {path}: exists and is not a regular file")
    _check_creatable(flag, path, path.parent)


def check_output_dir(flag: str, path: PathLike) -> None:
    """``path`` is a folder files can be created in, or can be made one."""
    path = Path(path)
    if os.path.lexists(path) and not path.is_dir():
        raise OutputError(f"{flag} {path}: exists and is not a directory")
    _check_creatable(flag, path, path)


def check_outputs(
    inputs: Mapping[str, Paths] | None = None,
    files: Mapping[str, Paths] | None = None,
    dirs: Mapping[str, Paths] | None = None,
) -> None:
    """Refuse bad outputs before any work: ``files`` and ``dirs`` map a flag to the output
    path(s) it names, ``inputs`` a flag or argument name to what the command reads.

    Each output file must be writable (:func:`check_output_file`), each output folder creatable
    (:func:`check_output_dir`), and no output may resolve to an input (or to another output, or
    lie inside an output folder's own input)."""
    seen: dict[Path, tuple[str, str]] = {}
    for flag, value in (inputs or {}).items():
        for p in _as_list(value):
            seen.setdefault(p.resolve(), ("input", flag))
    for kind, table in (("output", files or {}), ("output", dirs or {})):
        for flag, value in table.items():
            for p in _as_list(value):
                key = p.resolve()
                if key in seen:
                    role, other = seen[key]
                    raise OutputError(f"{flag} {p}: is also the {role} {other}; choose another path")
                seen[key] = (kind, flag)
    for flag, value in (files or {}).items():
        for p in _as_list(value):
            check_output_file(flag, p)
    for flag, value in (dirs or {}).items():
        for p in _as_list(value):
            check_output_dir(flag, p)
