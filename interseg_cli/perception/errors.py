"""Errors of perception: an observation cannot be processed."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class PerceptionError(InterSegError):
    """Perception could not process an observation (e.g. no valid depth)."""
