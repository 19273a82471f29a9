"""Run one demonstration episode (expert or random policy) on a simulated robot.

Each step: the policy picks (primitive, target, object) from ground truth, the robot executes it
(frames recorded while it runs when a RecordingRobot is driven), and the action is labelled 1/0
by its ground-truth outcome and written as an ActionEvent. The episode ends when no two objects
touch, the scene is empty, or after ``max_actions``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from interseg_cli.io.types import ActionEvent, ObjectContacts, Observation
from interseg_cli.robot.demonstrators import ExpertPolicy, RandomPolicy, ground_truth_label, no_object_touches
from interseg_cli.robot.errors import RobotError
from interseg_cli.robot.recording import RecordingRobot
from interseg_cli.robot.sim_robot import SimRobot


def ground_truth(obs: Observation) -> ObjectContacts:
    """The ground-truth contacts of a simulated view (RobotError when it carries none)."""
    if obs.contacts is None:
        raise RobotError(
            f"view {obs.index} carries no ground-truth contacts: demonstrations need a simulated robot"
        )
    return obs.contacts


class EpisodeLog(Protocol):
    """What a demonstration logs to (:class:`interseg_cli.viz.rerun_log.RerunLog` has these)."""

    def log_observation(self, obs: Observation, *, frame: int | None = None) -> None: ...

    def set_step(self, step: int) -> None: ...

    def log_scalars(self, prefix: str, values: dict[str, float]) -> None: ...

    def log_text(self, text: str, level: str = "INFO") -> None: ...


def make_policy(name: str, table_z: float) -> ExpertPolicy | RandomPolicy:
    """The demonstrator called ``name`` (expert or random)."""
    return ExpertPolicy(table_z=table_z) if name == "expert" else RandomPolicy()


def run_demo_episode(
    robot: SimRobot,
    policy: ExpertPolicy | RandomPolicy,
    *,
    max_actions: int,
    rng: np.random.Generator,
    episode: int,
    recorder: RecordingRobot | None = None,
    on_step: Callable[[int], None] | None = None,
    viz: EpisodeLog | None = None,
) -> dict[str, Any]:
    """Drive ``robot`` (a SimRobot, or a RecordingRobot around one) for one episode.

    ``viz`` (an :class:`interseg_cli.viz.rerun_log.RerunLog`) receives every view, frame and
    action. Returns the report entry: actions (primitive, target, object, success, label, message),
    the number of objects, touching pairs at the start and end, and the outcome
    (``singulated``, ``cleared`` or ``max_actions``).
    """
    actor = recorder if recorder is not None else robot
    push_distance = float(robot.config.push_distance)
    obs = actor.observe()
    start_pairs = int(len(ground_truth(obs).pairs))
    frame = 0
    if viz is not None:
        viz.log_observation(obs, frame=frame)
        viz.log_scalars("ground_truth", {"touching_pairs": start_pairs})
    actions: list[dict[str, Any]] = []
    outcome = "max_actions"
    for step in range(max_actions):
        before = ground_truth(obs)
        if len(before.object_ids) == 0:
            outcome = "cleared"
            break
        if no_object_touches(before):
            outcome = "singulated"
            break
        prim, target, obj = policy.choose(obs, robot, rng)
        res = actor.execute(prim, np.asarray(target, float))
        if hasattr(policy, "feedback"):  # an empty grasp changed nothing: do not repeat it
            policy.feedback(prim, obj, bool(res.success) and (prim != "grasp" or bool(res.removed_object)))
        obs = res.frames[-1] if res.frames else actor.observe()
        after = ground_truth(obs)
        label = ground_truth_label(before, after, obj, grasped=int(res.removed_object)) if res.success else 0
        event = ActionEvent(
            stamp_ns=int(res.start_stamp_ns),
            end_stamp_ns=int(res.end_stamp_ns),
            frame_id=obs.base_frame,
            primitive=prim,
            target=np.asarray(target, np.float64),
            push_distance=0.0 if prim == "grasp" else push_distance,
            policy=policy.name,
            episode=int(episode),
            step=step,
            label=int(label),
            success=bool(res.success),
            target_object=int(obj),
            message=res.message,
        )
        if recorder is not None:
            recorder.write_action(event)
        if viz is not None:
            for f in res.frames:
                frame += 1
                viz.log_observation(f, frame=frame)
            viz.set_step(step)
            viz.log_scalars("ground_truth", {"touching_pairs": len(after.pairs), "label": label})
            viz.log_text(
                f"step {step}: {prim} object {obj} -> success {res.success}, label {label}"
                + (f" ({res.message})" if res.message else "")
            )
        actions.append(
            {
                "step": step,
                "primitive": prim,
                "target": [round(float(v), 4) for v in target],
                "target_object": int(obj),
                "success": bool(res.success),
                "label": int(label),
                "pairs_before": int(len(before.pairs)),
                "pairs_after": int(len(after.pairs)),
                "removed": int(res.removed_object),
                "frames": len(res.frames),
                "message": res.message,
            }
        )
        if on_step is not None:
            on_step(step)
    else:
        c = ground_truth(obs)
        if len(c.object_ids) == 0:
            outcome = "cleared"
        elif no_object_touches(c):
            outcome = "singulated"
    return {
        "episode": int(episode),
        "seed": int(robot.seed),
        "policy": policy.name,
        "objects": int(robot.n_objects),
        "pairs_start": start_pairs,
        "pairs_end": int(len(ground_truth(obs).pairs)),
        "removed": [int(v) for v in ground_truth(obs).removed],
        "actions": actions,
        "labels": [a["label"] for a in actions],
        "outcome": outcome,
        "sim_time_s": round(robot.scene.data.time, 3),
    }
