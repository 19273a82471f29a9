"""Lazy re-exports for package ``__init__`` files, so importing a package (and ``interseg --help``)
does not load rerun, open3d, OpenCV or rosbags until a name is used."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], list[str]]:
    """``(__getattr__, __all__)`` for ``package``: ``exports`` maps a public name to the module
    defining it (absolute, or relative to ``package`` when it has no dot)."""

    def __getattr__(name: str) -> Any:
        if name in exports:
            mod = exports[name]
            return getattr(importlib.import_module(mod if "." in mod else f"{package}.{mod}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__, sorted(exports)
