"""Check and read back ``.rrd`` files: ``rerun rrd verify`` from the wheel, entity paths and
timelines from the file itself (``rerun.chunk.RrdReader``, Rerun >= 0.41)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from interseg_cli.viz.errors import VizError

VERIFY_TIMEOUT_S = 300.0
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def rerun_executable() -> Path:
    """The ``rerun`` CLI of the installed rerun-sdk wheel: next to ``sys.executable`` (a venv's
    bin/), else inside the ``rerun_cli`` package, else on PATH."""
    candidates = [Path(sys.executable).parent / "rerun"]
    try:
        import rerun_cli

        candidates.append(Path(rerun_cli.__file__).parent / "rerun")
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found:
        candidates.append(Path(found))
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise VizError(
        "the rerun executable was not found next to the Python interpreter, in rerun_cli or on "
        "PATH (install rerun-sdk into this environment)"
    )


def rerun_cli_env() -> dict[str, str]:
    """Environment of the package's own runs of the ``rerun`` CLI, with Rerun's usage analytics
    off and the user's own Rerun settings untouched.

    rerun-sdk 0.41 documents one opt-out, ``rerun analytics disable``, which writes
    ``analytics.json`` under ``$XDG_CONFIG_HOME/rerun``. These runs point ``XDG_CONFIG_HOME`` at
    a private folder (``$XDG_CACHE_HOME/interseg/rerun-config``, default ``~/.cache/...``) in
    which that command has been run once."""
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    config_home = cache / "interseg" / "rerun-config"
    env = {**os.environ, "NO_COLOR": "1", "XDG_CONFIG_HOME": str(config_home)}
    if not (config_home / "rerun" / "analytics.json").is_file():
        try:
            config_home.mkdir(parents=True, exist_ok=True)
            subprocess.run(
                [str(rerun_executable()), "analytics", "disable"],
                env=env,
                capture_output=True,
                timeout=60,
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired) as err:
            raise VizError(f"cannot switch Rerun analytics off in {config_home}: {err}") from err
    return env


def _existing(path: str | Path) -> Path:
    p = Path(path)
    if not p.is_file():
        raise VizError(f"{p}: no such .rrd file")
    return p


def verify_rrd(path: str | Path) -> None:
    """Run ``rerun rrd verify PATH``; raise VizError with its stderr when the file does not load."""
    p = _existing(path)
    cmd = [str(rerun_executable()), "rrd", "verify", str(p)]
    env = rerun_cli_env()
    try:
        res = subprocess.run(
            cmd, capture_output=True, text=True, timeout=VERIFY_TIMEOUT_S, check=False, env=env
        )
    except subprocess.TimeoutExpired as err:
        raise VizError(f"{p}: rerun rrd verify did not finish in {VERIFY_TIMEOUT_S:.0f} s") from err
    if res.returncode != 0:
        detail = " ".join(_ANSI.sub("", res.stderr or res.stdout).split())[-800:]
        raise VizError(f"{p}: rerun rrd verify failed (exit {res.returncode}): {detail}")


def _chunks(path: str | Path) -> list[object]:
    p = _existing(path)
    try:
        import warnings

        from rerun.chunk import RrdReader

        with warnings.catch_warnings():  # a footer-less file is read by a full scan: fine here
            warnings.simplefilter("ignore")
            return list(RrdReader(p).stream())
    except Exception as err:  # the bindings raise ValueError/OSError/RuntimeError variants
        raise VizError(f"{p}: cannot read the Rerun recording: {err}") from err


def rrd_entity_timelines(path: str | Path) -> dict[str, set[str]]:
    """Entity path (no leading ``/``) -> names of the timelines it was logged on (empty for
    static data), for every entity of the first recording in the file; Rerun's internal
    ``__properties`` entities are left out."""
    out: dict[str, set[str]] = {}
    for chunk in _chunks(path):
        entity = chunk.entity_path.lstrip("/")  # type: ignore[attr-defined]
        if entity.startswith("__"):
            continue
        out.setdefault(entity, set()).update(chunk.timeline_names)  # type: ignore[attr-defined]
    return out


def rrd_entity_paths(path: str | Path) -> set[str]:
    """Entity paths logged in an ``.rrd`` file (no leading ``/``), read back from the file."""
    return set(rrd_entity_timelines(path))


def rrd_column(path: str | Path, entity: str, component: str) -> list[object]:
    """Values of one component (e.g. ``"Points3D:positions"``, ``"Scalars:scalars"``) logged at
    ``entity``, one entry per logged row in file order (each a numpy array, or None where the
    row did not set it). For round-trip tests and quick checks of a log's content."""
    import numpy as np

    want = "/" + entity.lstrip("/")
    rows: list[object] = []
    seen = False
    for chunk in _chunks(path):
        if chunk.entity_path != want:  # type: ignore[attr-defined]
            continue
        seen = True
        batch = chunk.to_record_batch()  # type: ignore[attr-defined]
        if component not in batch.schema.names:
            continue
        for value in batch.column(component).to_pylist():
            rows.append(None if value is None else np.asarray(value))
    if not seen:
        raise VizError(f"{path}: no entity {entity!r} in the recording")
    return rows


def rrd_differences(a: str | Path, b: str | Path) -> str:
    """ "" when two logs hold the same data (``rerun rrd compare --unordered``: order, recording
    start time and wall-clock ``log_time`` ignored), else the CLI's summary of what differs.
    For parity checks, e.g. a live run and its replay logged with the same recording id."""
    pa, pb = _existing(a), _existing(b)
    cmd = [str(rerun_executable()), "rrd", "compare", "--unordered", str(pa), str(pb)]
    env = rerun_cli_env()
    try:
        res = subprocess.run(
            cmd, capture_output=True, text=True, timeout=VERIFY_TIMEOUT_S, check=False, env=env
        )
    except subprocess.TimeoutExpired as err:
        raise VizError(f"{pa} vs {pb}: rerun rrd compare did not finish in {VERIFY_TIMEOUT_S:.0f} s") from err
    if res.returncode == 0:
        return ""
    for p in (pa, pb):
        _chunks(p)  # an unreadable file is a user error, not a difference
    lines = [ln.strip() for ln in _ANSI.sub("", res.stderr or res.stdout).splitlines() if ln.strip()]
    summary = [ln for ln in lines if not ln.startswith(("│", "┌", "└", "╞", "├", "┆"))]
    return " ".join(summary)[:800] or f"rerun rrd compare exit {res.returncode}"
