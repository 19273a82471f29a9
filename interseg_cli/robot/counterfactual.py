"""Counterfactual labels from the simulator: what each candidate action *would* do.

At a visited state the whole physics state is copied (``mj_copyData``: positions, velocities,
actuation, time, warm start and every derived quantity, so a restored state renders and steps
bit-identically), each candidate is run physics-only (no frame is rendered), its effect on the
ground truth is measured and labelled by :func:`~interseg_cli.robot.demonstrators.ground_truth_label`,
and the state is put back before the next one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from interseg_cli.groundtruth.contacts import degree
from interseg_cli.io.types import ObjectContacts
from interseg_cli.robot.demonstrators import ground_truth_label
from interseg_cli.robot.sim_robot import SimRobot
from interseg_cli.sim.primitives import Outcome, run_primitive


@dataclass(frozen=True)
class Effect:
    """Ground-truth effect of one candidate tried on a copy of the state."""

    label: int
    success: bool
    target_object: int
    pairs_before: int
    pairs_after: int
    target_degree_before: int
    target_degree_after: int
    removed: int  # object the grasp took away (0: none)
    fallen: int  # objects knocked off the table
    moved_m: float  # displacement of the target object's centre
    message: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class SimState:
    """A full copy of a SimRobot's physical state (MjData, present objects, hand attachment)."""

    def __init__(self, robot: SimRobot) -> None:
        self.robot = robot
        m = robot.scene.model
        self._data = mujoco.MjData(m)
        mujoco.mj_copyData(self._data, m, robot.scene.data)
        self._present = robot.present.copy()
        hand = robot.hand
        self._hand = (hand.attached, hand._rel, hand.next_tick)

    def restore(self) -> None:
        r = self.robot
        mujoco.mj_copyData(r.scene.data, r.scene.model, self._data)
        r.present[:] = self._present
        r.hand.attached, r.hand._rel, r.hand.next_tick = self._hand


def _pose(c: ObjectContacts, obj: int) -> np.ndarray | None:
    hit = np.flatnonzero(np.asarray(c.object_ids) == obj)
    return np.asarray(c.poses[int(hit[0]), :3], float) if len(hit) else None


class CounterfactualLabeller:
    """Try actions on a :class:`~interseg_cli.robot.sim_robot.SimRobot` and put it back."""

    def __init__(self, robot: SimRobot) -> None:
        self.robot = robot
        self.tried = 0

    def try_actions(self, actions: Sequence[tuple[str, np.ndarray, int]]) -> list[Effect]:
        """Effect of each ``(primitive, target (3,), target object)``, each from the current
        state; the state is exactly the same afterwards."""
        r = self.robot
        state = SimState(r)
        before = r.contacts()
        state.restore()  # contacts() may mark fallen objects; keep the state untouched
        tick = r.hand.tick
        r.hand.tick = lambda: None
        out = []
        try:
            for prim, target, obj in actions:
                res = run_primitive(r.hand, prim, np.asarray(target, dtype=np.float64))
                after = r.contacts()
                self.tried += 1
                out.append(self._effect(before, after, int(obj), res))
                state.restore()
        finally:
            r.hand.tick = tick
            state.restore()
        return out

    @staticmethod
    def _effect(before: ObjectContacts, after: ObjectContacts, obj: int, res: Outcome) -> Effect:
        removed_now = set(np.asarray(after.removed).tolist()) - set(np.asarray(before.removed).tolist())
        grasped = int(res.removed_object)
        label = ground_truth_label(before, after, obj, grasped=grasped) if res.success else 0
        if obj <= 0:  # the location lies on no object: nothing to singulate there
            label = 0
        p0, p1 = _pose(before, obj), _pose(after, obj)
        moved = float(np.linalg.norm(p1 - p0)) if p0 is not None and p1 is not None else float("nan")
        return Effect(
            label=int(label),
            success=bool(res.success),
            target_object=obj,
            pairs_before=len(np.asarray(before.pairs).reshape(-1, 2)),
            pairs_after=len(np.asarray(after.pairs).reshape(-1, 2)),
            target_degree_before=degree(before.pairs, obj) if obj > 0 else 0,
            target_degree_after=degree(after.pairs, obj) if obj > 0 else 0,
            removed=grasped,
            fallen=len(removed_now - {grasped}),
            moved_m=moved,
            message=str(res.message),
        )
