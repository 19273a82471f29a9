"""Action sources of the online loop: a live robot (choose, then execute) and a recording (take
the recorded action; the loop still computes what its policy would have chosen).

Both split the frames of an action by the same rule as :class:`~interseg_cli.io.types.Episode`
(tracking frames strictly inside the motion, the settled view = first frame at or after its end),
so a live run and the replay of its recording see the same views: that is what makes
record/replay parity hold.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from interseg_cli.io.errors import RecordingError
from interseg_cli.io.types import PRIMITIVES, ActionEvent, Episode, Observation
from interseg_cli.online.loop import Decision, Outcome, SourceStopped
from interseg_cli.robot.errors import RobotError
from interseg_cli.robot.protocol import Robot
from interseg_cli.robot.recording import RecordingRobot


def split_frames(
    frames: list[Observation], start_ns: int, end_ns: int
) -> tuple[list[Observation], Observation | None]:
    """(frames strictly within (start, end), the first frame stamped at or after end)."""
    ordered = sorted(frames, key=lambda o: o.stamp_ns)
    during = [o for o in ordered if start_ns < o.stamp_ns < end_ns]
    after = next((o for o in ordered if o.stamp_ns >= end_ns), None)
    return during, after


def target_object(view: Observation | None, pixels: np.ndarray | None) -> int:
    """Ground-truth id under most of the chosen vertex's pixels (0: unknown / no ground truth)."""
    if view is None or view.instances is None or pixels is None or len(pixels) == 0:
        return 0
    ids = np.asarray(view.instances).reshape(-1)[np.asarray(pixels, dtype=np.int64)]
    ids = ids[ids > 0]
    return int(np.bincount(ids.astype(np.int64)).argmax()) if len(ids) else 0


def event_summary(event: ActionEvent) -> dict[str, object]:
    """JSON-able summary of an ActionEvent for reports (the drive-robot report's ``actions``)."""
    return {
        "step": int(event.step),
        "primitive": event.primitive,
        "target": [round(float(v), 4) for v in event.target],
        "target_object": int(event.target_object),
        "success": bool(event.success),
        "label": int(event.label),
        "policy": event.policy,
        "message": event.message,
    }


def _accepts(fn: Callable[..., object], name: str) -> bool:
    """Whether callable ``fn`` takes keyword argument ``name``."""
    import inspect

    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


class RobotSource:
    """Drive a :class:`~interseg_cli.robot.protocol.Robot`; each executed primitive becomes an
    ActionEvent (with the policy's probabilities), written to ``recorder`` when given.

    The episode ends early, after the current primitive, when the robot's ``stop_requested`` is
    set (``stopped_because: interrupted``, e.g. on Ctrl-C), and when a primitive's result does
    not come in time (the robot raises an error with ``timeout`` True: ``robot_timeout``)."""

    def __init__(
        self,
        robot: Robot,
        *,
        policy: str,
        episode: int = 0,
        push_distance: float = 0.08,
        recorder: RecordingRobot | None = None,
        prepare: Callable[[Observation], Observation] | None = None,
        max_frames: int | None = None,
    ) -> None:
        self.robot = robot
        # a robot that can render only some motion frames (SimRobot) renders those tracking
        # uses; the others are never drawn (``max_frames`` None: every frame)
        self._hints: dict[str, Any] = {}
        if max_frames is not None and _accepts(robot.execute, "max_frames"):
            self._hints = {"max_frames": int(max_frames)}
            if _accepts(robot.execute, "frame_instances"):
                self._hints["frame_instances"] = False
        self.policy = policy
        self.episode = episode
        self.push_distance = push_distance
        self.recorder = recorder
        self.prepare = prepare or (lambda o: o)  # e.g. quantise like the recording does
        self.events: list[ActionEvent] = []
        self._view: Observation | None = None  # the view the next decision is made on
        self.stop_reason: str | None = None

    def initial(self) -> Observation:
        self._view = self.prepare(self.robot.observe())
        return self._view

    def has_next(self, step: int) -> bool:
        if getattr(self.robot, "stop_requested", False):
            self.stop_reason = "interrupted"
            return False
        return True

    def act(self, decision: Decision) -> Outcome:
        try:
            result = self.robot.execute(decision.primitive, decision.target, **self._hints)
        except RobotError as err:
            if getattr(err, "timeout", False):
                self.stop_reason = "robot_timeout"
                raise SourceStopped("robot_timeout", str(err)) from err
            raise
        during, after = split_frames(list(result.frames), result.start_stamp_ns, result.end_stamp_ns)
        if after is None:
            after = self.robot.observe()
        during = [self.prepare(o) for o in during]
        after = self.prepare(after)
        obj = target_object(self._view, decision.pixels)
        label = -1
        if self._view is not None and self._view.contacts is not None and after.contacts is not None:
            from interseg_cli.robot.demonstrators import ground_truth_label

            label = (
                ground_truth_label(
                    self._view.contacts,
                    after.contacts,
                    obj,
                    grasped=int(getattr(result, "removed_object", 0) or 0),
                )
                if (result.success and obj > 0)
                else 0
            )
        self._view = after
        event = ActionEvent(
            stamp_ns=int(result.start_stamp_ns),
            end_stamp_ns=int(result.end_stamp_ns),
            frame_id=after.base_frame,
            primitive=decision.primitive,
            target=np.asarray(decision.target, dtype=np.float64),
            push_distance=0.0 if decision.primitive == "grasp" else self.push_distance,
            policy=self.policy,
            episode=self.episode,
            step=decision.step,
            probabilities=np.asarray(decision.probabilities, dtype=np.float64),
            label=int(label),
            success=bool(result.success),
            target_object=int(obj),
            message=str(result.message),
        )
        if self.recorder is not None:
            self.recorder.write_action(event)
        self.events.append(event)
        return Outcome(decision.action, bool(result.success), during, after, event)


class RecordingSource:
    """Replay an :class:`~interseg_cli.io.types.Episode`: the recorded actions in order."""

    def __init__(self, episode: Episode) -> None:
        if not episode.observations:
            raise RecordingError(f"{episode.path}: the recording holds no synchronised observation")
        self.episode = episode
        self.actions = sorted(episode.actions, key=lambda a: a.stamp_ns)
        for a in self.actions:
            if a.primitive not in PRIMITIVES:
                raise RecordingError(f"{episode.path}: action {a.step} has unknown primitive {a.primitive!r}")

    def initial(self) -> Observation:
        if self.actions:
            before = self.episode.observation_before(self.actions[0])
            if before is not None:
                return before
        return self.episode.observations[0]

    def has_next(self, step: int) -> bool:
        return step < len(self.actions) and (self.episode.observation_after(self.actions[step]) is not None)

    def act(self, decision: Decision) -> Outcome:
        event = self.actions[decision.step]
        during, after = split_frames(self.episode.observations, event.stamp_ns, event.end_stamp_ns)
        if after is None:
            raise RecordingError(f"{self.episode.path}: no observation after action {decision.step}")
        return Outcome(PRIMITIVES.index(event.primitive), bool(event.success), during, after, event)
