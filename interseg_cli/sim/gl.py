"""MuJoCo's headless GL backend, chosen before MuJoCo loads (it reads $MUJOCO_GL once, at import).

``select_before_mujoco`` defers the choice to the moment ``mujoco`` is first imported (an import
hook), so code that imports the simulation's configuration but never renders does not pay for
looking up libEGL (``ctypes.util.find_library`` runs ``ldconfig``: tens of milliseconds).
"""

from __future__ import annotations

import os
import sys


def ensure_gl_backend() -> str:
    """Pick MuJoCo's headless GL before mujoco is imported: $MUJOCO_GL if set, else EGL when
    libEGL loads, else OSMesa. (MuJoCo reads the variable once, at import.)"""
    backend = os.environ.get("MUJOCO_GL")
    if not backend:
        import ctypes.util

        backend = "egl" if ctypes.util.find_library("EGL") else "osmesa"
        os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


class _GlBeforeMujoco:
    """Import hook (a meta path finder: ``find_spec`` is all the import system asks of one; no
    ``importlib.abc`` base, which would import ``importlib.resources`` and ``tempfile``): runs
    ``ensure_gl_backend`` when ``mujoco`` is about to be imported, then lets the usual finders
    load it."""

    def find_spec(self, fullname: str, path: object = None, target: object = None) -> None:
        if fullname == "mujoco":
            ensure_gl_backend()
        return None


def select_before_mujoco() -> None:
    """Make sure ``ensure_gl_backend`` runs before MuJoCo loads: now when it is already
    imported (too late to change, but the variables then say what it uses), else on its import."""
    if "mujoco" in sys.modules:
        ensure_gl_backend()
    elif not any(isinstance(f, _GlBeforeMujoco) for f in sys.meta_path):
        sys.meta_path.insert(0, _GlBeforeMujoco())
