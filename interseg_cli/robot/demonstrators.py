"""Demonstrators for the simulated robot: a ground-truth expert and a uniform random policy,
plus the ground-truth label of an action (used for expert labels and evaluation).

Both read the simulator's ground truth (object poses and touching pairs); the learned policies of
``interseg_cli.online`` see only the observation.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from interseg_cli.groundtruth.contacts import degree
from interseg_cli.groundtruth.outcome import action_outcome, is_good_action
from interseg_cli.io.types import PRIMITIVES, ObjectContacts, Observation
from interseg_cli.robot.errors import RobotError
from interseg_cli.sim.primitives import DIRECTIONS

Choice = tuple[str, np.ndarray, int]


class GroundTruthRobot(Protocol):
    """What the demonstrators need from a robot: ground-truth contacts (SimRobot has it)."""

    def contacts(self) -> ObjectContacts: ...


def ground_truth_label(
    before: ObjectContacts, after: ObjectContacts, target_object: int, *, grasped: int | None = None
) -> int:
    """1 when the action on ``target_object`` was good by the ground-truth rule
    (:func:`~interseg_cli.groundtruth.outcome.is_good_action`), else 0. ``grasped``: the object
    a grasp took away (0: none; None: unknown, see :func:`~interseg_cli.groundtruth.outcome.action_outcome`)."""
    outcome = action_outcome(before, after, int(target_object), grasped=grasped)
    return int(bool(is_good_action(outcome)))


def no_object_touches(c: ObjectContacts) -> bool:
    """True when no two objects in the scene touch (or the scene is empty)."""
    return len(np.asarray(c.pairs).reshape(-1, 2)) == 0


def _pose_of(c: ObjectContacts, obj: int) -> np.ndarray:
    row = int(np.flatnonzero(np.asarray(c.object_ids) == obj)[0])
    return np.asarray(c.poses[row, :3], float)


class ExpertPolicy:
    """Scripted demonstrator using ground truth.

    Ranks objects by contact count (ties broken by ``rng``); the best one is grasped away if it
    rests on top of others, otherwise pushed along the base-frame direction best aligned with
    "away from its neighbours' centroid". Actions that could not be executed in the current
    scene (``feedback``) are skipped, so it tries the next direction or object instead of
    repeating a blocked approach. With no touching pair left it grasps a random object.
    """

    name = "expert"

    def __init__(self, table_z: float = 0.72, stacked_above: float = 0.045) -> None:
        self.table_z = table_z
        self.stacked_above = stacked_above
        self._failed: set[tuple[int, str]] = set()

    def feedback(self, primitive: str, obj: int, success: bool) -> None:
        """Remember a blocked (object, primitive) until the scene changes."""
        if success:
            self._failed.clear()
        else:
            self._failed.add((int(obj), primitive))

    def _ranked(self, c: ObjectContacts, k: int, rng: np.random.Generator) -> list[str]:
        """Primitives for object ``k``, best first."""
        p = _pose_of(c, k)
        pairs = np.asarray(c.pairs).reshape(-1, 2)
        nbrs = [int(b) if int(a) == k else int(a) for a, b in pairs if k in (int(a), int(b))]
        centre = np.mean([_pose_of(c, j) for j in nbrs], axis=0)
        away = p - centre
        away[2] = 0.0
        if np.linalg.norm(away) < 1e-3:  # boxed in symmetrically: leave across the neighbours' line
            offs = np.array([_pose_of(c, j) - p for j in nbrs])[:, :2]
            axis = np.linalg.svd(offs - offs.mean(0) if len(offs) > 1 else offs)[2][0]
            away = np.array([-axis[1], axis[0], 0.0]) * (1 if rng.random() < 0.5 else -1)
        order = sorted(DIRECTIONS, key=lambda n: -float(DIRECTIONS[n] @ away))
        stacked = p[2] - self.table_z > self.stacked_above and p[2] > centre[2] + 0.01
        return ["grasp", *order] if stacked else [*order[:2], "grasp"]

    def choose(self, obs: Observation, robot: GroundTruthRobot, rng: np.random.Generator) -> Choice:
        c = obs.contacts if obs.contacts is not None else robot.contacts()
        ids = np.asarray(c.object_ids, int)
        if len(ids) == 0:
            raise RobotError("expert demonstrator: no object left in the scene")
        degs = {int(k): degree(c.pairs, int(k)) for k in ids}
        if max(degs.values()) == 0:
            k = int(rng.choice(ids))
            return "grasp", _pose_of(c, k), k
        shuffled = [int(k) for k in rng.permutation(ids)]
        for k in sorted((k for k in shuffled if degs[k] > 0), key=lambda k: -degs[k]):
            for prim in self._ranked(c, k, rng):
                if (k, prim) not in self._failed:
                    return prim, _pose_of(c, k), k
        k = shuffled[0]
        return PRIMITIVES[int(rng.integers(len(PRIMITIVES)))], _pose_of(c, k), k


class RandomPolicy:
    """Uniform over the five primitives and the objects in the scene (target: object centre)."""

    name = "random"

    def choose(self, obs: Observation, robot: GroundTruthRobot, rng: np.random.Generator) -> Choice:
        c = obs.contacts if obs.contacts is not None else robot.contacts()
        ids = np.asarray(c.object_ids, int)
        if len(ids) == 0:
            raise RobotError("random demonstrator: no object left in the scene")
        k = int(rng.choice(ids))
        prim = PRIMITIVES[int(rng.integers(len(PRIMITIVES)))]
        return prim, _pose_of(c, k), k


POLICIES = {"expert": ExpertPolicy, "random": RandomPolicy}
