"""Errors of the simulator: a scene cannot be built or rendered."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class SimError(InterSegError):
    """The simulator could not build or render a scene."""
