"""Errors of the robot layer: a robot (simulated or real) failed to observe or execute."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class RobotError(InterSegError):
    """A robot (simulated or real) failed to observe or execute."""


class RobotTimeout(RobotError):
    """The robot did not answer a primitive request in time (the online loop ends the episode
    with ``stopped_because: robot_timeout``)."""

    timeout = True
