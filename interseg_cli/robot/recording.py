"""RecordingRobot: wrap any Robot so every observation, in-motion frame and TF goes to a writer.

The online loop and ``drive-robot`` drive the wrapper exactly like the robot itself; the writer is
an :class:`interseg_cli.io.writer.RecordingWriter` (or anything with its ``write_*`` methods).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from interseg_cli.io.types import ActionEvent, Observation
from interseg_cli.io.writer import RecordingWriter
from interseg_cli.robot.protocol import ExecutionResult, Robot


class RecordingRobot:
    """A Robot that records what it sees.

    ``cloud``: also write a PointCloud2 for every full observation (one carrying the Bumblebee2
    image: before and after each primitive on the SimRobot; every frame of a robot without a
    Bumblebee) -- clouds at 10 Hz would dwarf everything else; ``bumblebee``: write the
    Bumblebee2 stream when an observation carries it. Static TF is written once, before the first
    observation; the robot's dynamic TF (``robot.transforms(False)``, when it has the method) at
    every observation and frame.
    """

    def __init__(
        self, robot: Robot, writer: RecordingWriter, *, cloud: bool = False, bumblebee: bool = True
    ) -> None:
        self.robot = robot
        self.writer = writer
        self.cloud = cloud
        self.bumblebee = bumblebee
        self._static_done = False
        self._in_motion = False
        self._has_bumblebee = False
        self.observations = 0
        self.actions = 0

    @property
    def records_bumblebee(self) -> bool:
        """Whether the Bumblebee2 stream goes into the recording."""
        return self.bumblebee

    def __getattr__(self, name: str) -> Any:
        # ground-truth accessors (contacts(), object_ids(), n_objects, ...) pass through
        return getattr(self.robot, name)

    def _record(self, obs: Observation) -> None:
        transforms = getattr(self.robot, "transforms", None)
        if transforms is not None:
            if not self._static_done:
                self.writer.write_tf(transforms(True), static=True)
                self._static_done = True
            self.writer.write_tf(transforms(False), static=False)
        full = obs.bumblebee is not None or not self._in_motion or not self._has_bumblebee
        self._has_bumblebee |= obs.bumblebee is not None
        self.writer.write_observation(obs, cloud=self.cloud and full, bumblebee=self.bumblebee)
        self.observations += 1

    def observe(self) -> Observation:
        """Observe through the robot and record the view (with TF)."""
        obs = self.robot.observe()
        self._record(obs)
        return obs

    def execute(
        self,
        primitive: str,
        target: np.ndarray,
        *,
        on_frame: Callable[[Observation], None] | None = None,
    ) -> ExecutionResult:
        """Execute through the robot, recording every frame as it arrives."""

        def frame(obs: Observation) -> None:
            self._record(obs)
            if on_frame is not None:
                on_frame(obs)

        self._in_motion = True
        try:
            return self.robot.execute(primitive, target, on_frame=frame)
        finally:
            self._in_motion = False

    def write_action(self, event: ActionEvent) -> None:
        """Record one ActionEvent on the actions topic."""
        self.writer.write_action(event)
        self.actions += 1

    def close(self) -> None:
        """Close the robot (the writer belongs to the caller, who closes it)."""
        self.robot.close()
