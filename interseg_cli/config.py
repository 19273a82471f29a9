"""Reading pipeline TOMLs into frozen dataclasses, and the canonical hash of a configuration.

Each layer defines the frozen dataclass of its table (``perception.config.PerceptionConfig`` ...);
``interseg_cli.jobs.pipeline`` assembles them into one ``PipelineConfig`` with :func:`from_dict`,
which names the TOML key of any unknown key or wrong type.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from interseg_cli.errors import ConfigError
from interseg_cli.jsonsafe import jsonable

T = TypeVar("T")


def pipelines_dir() -> Path:
    """Where the shipped pipeline TOMLs are: ``$INTERSEG_PIPELINES``, else the source checkout's
    ``pipelines/`` (editable install), else the copy a wheel installs as data files under
    ``<scheme data>/share/interseg/pipelines``: found through the installed distribution's file
    list, so a ``pip install --user``, ``--prefix`` or ``--target`` install finds its own; then
    the interpreter's and the user's prefixes."""
    import os
    import site
    import sys

    env = os.environ.get("INTERSEG_PIPELINES")
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parent.parent / "pipelines"
    if (checkout / "default.toml").exists():
        return checkout
    installed = _installed_pipelines()
    if installed is not None:
        return installed
    for prefix in (sys.prefix, sys.base_prefix, site.getuserbase()):
        candidate = Path(prefix) / "share" / "interseg" / "pipelines"
        if (candidate / "default.toml").exists():
            return candidate
    return checkout  # missing everywhere: load_toml names this path in its error


def _installed_pipelines() -> Path | None:
    """``share/interseg/pipelines`` of the installed ``interseg`` distribution (from its RECORD,
    wherever the installer put the data files), or None."""
    from importlib import metadata

    try:
        files = metadata.distribution("interseg").files or []
    except metadata.PackageNotFoundError:
        return None
    for f in files:
        if f.as_posix().endswith("share/interseg/pipelines/default.toml"):
            path = Path(str(f.locate())).resolve()
            if path.exists():
                return path.parent
    return None


PIPELINES_DIR = pipelines_dir()
DEFAULT_PIPELINE = PIPELINES_DIR / "default.toml"


def load_toml(path: str | Path | None = None) -> dict[str, Any]:
    """Read a pipeline TOML (the shipped ``pipelines/default.toml`` when ``path`` is None)."""
    p = Path(path) if path is not None else DEFAULT_PIPELINE
    if not p.exists():
        raise ConfigError(f"{p}: config file does not exist")
    if p.is_dir():
        raise ConfigError(f"{p}: config is a directory, not a TOML file")
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ConfigError(f"{p}: config cannot be read ({err.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{p}: config is not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start})"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: not valid TOML: {err}") from err


def _coerce(value: Any, annotation: Any, key: str) -> Any:
    origin = typing.get_origin(annotation)
    if annotation is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if origin is tuple:
        args = typing.get_args(annotation)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config key {key!r}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], key) for v in value)
        if len(args) != len(value):
            raise ConfigError(f"config key {key!r}: expected {len(args)} values, got {value!r}")
        return tuple(_coerce(v, a, key) for v, a in zip(value, args))
    if dataclasses.is_dataclass(annotation) and isinstance(value, dict):
        return from_dict(annotation, value, prefix=key)  # type: ignore[arg-type]
    if origin in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(annotation) if a is not type(None)]
        if value is None:
            return None
        for a in members:
            try:
                return _coerce(value, a, key)
            except ConfigError:
                continue
        raise ConfigError(f"config key {key!r}: value {value!r} does not fit {annotation}")
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        try:
            return annotation(value)
        except ValueError as err:
            choices = ", ".join(str(m.value) for m in annotation)
            raise ConfigError(f"config key {key!r}: {value!r} is not one of {choices}") from err
    if annotation in (int, float, str, bool):
        if annotation is int and isinstance(value, bool) or not isinstance(value, annotation):
            raise ConfigError(f"config key {key!r}: expected {annotation.__name__}, got {value!r}")
    return value


def from_dict(cls: type[T], data: dict[str, Any], prefix: str = "") -> T:
    """Build dataclass ``cls`` from a TOML table, naming the offending key on error."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - names)
    if unknown:
        where = f"[{prefix}] " if prefix else ""
        raise ConfigError(
            f"config {where}has unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
        )
    kwargs = {k: _coerce(v, hints[k], f"{prefix}.{k}" if prefix else k) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"config [{prefix}]: {err}") from err


def canonical_hash(data: Any) -> str:
    """sha256 (hex) of ``data`` as canonical JSON: dataclasses as dicts, sorted keys, no
    whitespace, JSON-safe values (enums by value, tuples as lists)."""
    blob = json.dumps(jsonable(data), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(blob.encode()).hexdigest()
