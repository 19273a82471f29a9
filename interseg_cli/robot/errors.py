"""Errors of the robot layer: a robot (simulated or real) failed to observe or execute."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class RobotError(InterSegError):
    """A robot (simulated or real) failed to observe or execute."""
