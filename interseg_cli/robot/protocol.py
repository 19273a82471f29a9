"""The Robot protocol: what the online loop needs from a robot, simulated or real.

A lab adapts its own robot by implementing these three methods (see README, "Your robot").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from interseg_cli.io.types import Observation


@dataclass
class ExecutionResult:
    """What happened when a primitive ran.

    ``frames``: observations captured while it ran (>= 10 Hz), for optical-flow tracking, ending
    with the settled view after the motion. ``success`` False means the primitive could not be
    executed (unreachable target, collision on approach) and the scene is unchanged.
    """

    success: bool
    start_stamp_ns: int
    end_stamp_ns: int
    frames: list[Observation] = field(default_factory=list)
    message: str = ""
    removed_object: int = 0  # simulation only: id of an object a grasp took out of the scene


def evenly_spaced(n_total: int, n: int) -> list[int]:
    """Indices of at most ``n`` of ``n_total`` items, evenly spaced, the last one kept (tracking
    cost is linear in the frames; 10 Hz frames of a slow push move a few pixels each, so a few of
    them are enough for the pyramidal flow). ``n`` = 0 keeps none."""
    if n_total <= n:
        return list(range(n_total))
    if n <= 0:
        return []
    return np.unique(np.round(np.linspace(n_total - 1, 0, n)[::-1]).astype(int)).tolist()


@runtime_checkable
class Robot(Protocol):
    """A robot with an RGB-D head camera and the five Cartesian movement primitives."""

    def observe(self) -> Observation:
        """Capture one synchronised observation of the scene (robot at rest)."""
        ...

    def execute(
        self,
        primitive: str,
        target: np.ndarray,
        *,
        on_frame: Callable[[Observation], None] | None = None,
    ) -> ExecutionResult:
        """Run ``primitive`` (one of io.types.PRIMITIVES) at ``target`` (3,) in the base frame."""
        ...

    def close(self) -> None:
        """Release the robot (stop recording, free renderers)."""
        ...
