"""Errors of the online loop: its inputs do not fit together (backend, chooser, weights)."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class OnlineError(InterSegError):
    """The online loop was given inputs that do not fit together (the message says which)."""
