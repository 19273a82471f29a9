"""Child processes that do not outlive their parent.

A killed ``extract-features`` or ``evaluate`` must not leave worker processes (or the
``drive-robot`` runs they start) behind. On Linux each child asks the kernel, with
``prctl(PR_SET_PDEATHSIG, SIGTERM)``, to be sent SIGTERM when its parent dies, and exits at once
if the parent is already gone by then; elsewhere these helpers do nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys

PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int | None = None) -> None:
    """Make the calling process receive SIGTERM when its parent exits. ``parent_pid``: the pid
    the parent had (the process exits now if its parent is no longer that one). Usable as a
    ``ProcessPoolExecutor`` initializer and as a ``subprocess`` ``preexec_fn``."""
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)  # the parent died before the request was made


def popen_kwargs() -> dict[str, object]:
    """``preexec_fn`` for subprocess.run / Popen: the child dies with this process."""
    if not sys.platform.startswith("linux"):
        return {}
    pid = os.getpid()
    return {"preexec_fn": lambda: die_with_parent(pid)}
