"""Physics-only rollouts: the outcome of a primitive from a MuJoCo state, without rendering.

For counterfactual demonstrations (what would each candidate action have done from this view?)
and anything else that needs outcomes, not images. A :class:`PhysicsRollout` owns one private
``MjData``; every :meth:`PhysicsRollout.run` copies the given state into it (``mj_copyData``),
runs the primitive there and reads the ground truth, so the caller's state is never touched and
rollouts from one state are independent of each other and of their order.

Two fidelities:

- ``exact=True`` runs :func:`interseg_cli.sim.primitives.run_primitive` unchanged (approach
  probe, free moves at hand speed, return to park, settle): the final state is the one
  :meth:`SimRobot.execute <interseg_cli.robot.sim_robot.SimRobot.execute>` reaches from the same
  state, bit for bit.
- ``exact=False`` (the default, ~2x faster) skips what cannot touch the pile: the hand is placed
  straight above the approach point instead of flying there from its park pose, the approach is
  descended once with the guard on (a blocked descent restores the state and tries the next
  standoff, as the probe of the exact path decides), and after the final lift the hand is placed
  back at park instead of flying there. Contacts with the pile, the push itself, the grasp and the
  settling are stepped exactly as in the exact path; outcomes agree with it up to the solver's
  sensitivity to the shorter idle time (see ``bench/bench_sim.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from interseg_cli.sim.config import SimConfig
from interseg_cli.sim.errors import SimError
from interseg_cli.sim.groundtruth import touching_pairs
from interseg_cli.sim.primitives import (
    DIRECTIONS,
    ApproachBlocked,
    Hand,
    Outcome,
    _reachable,
    run_primitive,
)
from interseg_cli.sim.scene import Scene, hand_park, settle


@dataclass
class Rollout:
    """What one physics-only primitive did.

    ``pairs_before`` / ``pairs_after`` (K, 2) touching object ids a < b; ``present_after``
    (N + 1,) bool objects still on the table (index 0 unused, False); ``poses_after`` (N + 1, 7)
    xyz + quaternion xyzw per object id; ``moved`` (N + 1,) metres each object's centre moved;
    ``sim_seconds`` simulated time the primitive took; ``steps`` physics steps run.
    """

    primitive: str
    target: np.ndarray
    success: bool
    message: str
    removed_object: int
    pairs_before: np.ndarray
    pairs_after: np.ndarray
    present_after: np.ndarray
    poses_after: np.ndarray
    moved: np.ndarray
    sim_seconds: float


def _poses(scene: Scene) -> np.ndarray:
    d = scene.data
    out = np.zeros((scene.n_objects + 1, 7))
    b = scene.body_ids[1:]
    out[1:, :3] = d.xpos[b]
    out[1:, 3:6] = d.xquat[b][:, 1:]
    out[1:, 6] = d.xquat[b][:, 0]
    return out


def _fell(scene: Scene, present: np.ndarray, table_z: float) -> None:
    """Objects below the table top by more than 5 cm left the scene (as SimRobot counts them)."""
    for k in np.flatnonzero(present):
        if scene.data.xpos[scene.body_ids[k]][2] < table_z - 0.05:
            present[k] = False


class PhysicsRollout:
    """Physics-only primitives on a private copy of a scene's state (see the module docstring)."""

    def __init__(self, scene: Scene, cfg: SimConfig) -> None:
        self.cfg = cfg
        self.model = scene.model
        self._data = mujoco.MjData(scene.model)
        self.scene = replace(scene, data=self._data)
        # touching pairs of the last start state, keyed by what they are computed from (geom
        # poses, present objects): candidates tried from one state share them
        self._before: tuple[bytes, np.ndarray] | None = None

    def run(
        self,
        state: mujoco.MjData,
        present: np.ndarray,
        primitive: str,
        target: np.ndarray,
        *,
        exact: bool = False,
    ) -> Rollout:
        """Outcome of ``primitive`` at ``target`` (3,) base frame from ``state`` with the objects
        ``present`` (N + 1,) bool; neither argument is modified."""
        if primitive not in DIRECTIONS and primitive != "grasp":
            raise SimError(f"unknown primitive {primitive!r}; expected one of grasp, {', '.join(DIRECTIONS)}")
        m, d = self.model, self._data
        mujoco.mj_copyData(d, m, state)  # the one copy; a blocked approach copies ``state`` again
        present = np.asarray(present, bool).copy()
        hand = Hand(self.scene, self.cfg, present)
        key = d.geom_xpos.tobytes() + d.geom_xmat.tobytes() + present.tobytes()
        if self._before is None or self._before[0] != key:
            self._before = (key, touching_pairs(self.scene, present))
        pairs_before = self._before[1].copy()
        poses_before = _poses(self.scene)
        t0 = d.time
        target = np.asarray(target, float).reshape(3)
        if exact:
            out = run_primitive(hand, primitive, target)
        else:
            out = _fast_primitive(hand, primitive, target, state)
        _fell(self.scene, present, self.cfg.table_center[2])
        poses = _poses(self.scene)
        moved = np.linalg.norm(poses[:, :3] - poses_before[:, :3], axis=1)
        moved[0] = 0.0
        return Rollout(
            primitive,
            target,
            out.success,
            out.message,
            out.removed_object,
            pairs_before,
            touching_pairs(self.scene, present),
            present,
            poses,
            moved,
            float(d.time - t0),
        )


def _place(hand: Hand, pos: np.ndarray) -> None:
    """Put the hand at ``pos`` at once (only where it touches nothing: above the pile)."""
    hand.scene.data.mocap_pos[hand.scene.hand_mocap] = pos
    mujoco.mj_forward(hand.scene.model, hand.scene.data)


def _fast_primitive(hand: Hand, primitive: str, target: np.ndarray, start: mujoco.MjData) -> Outcome:
    cfg = hand.cfg
    if not np.all(np.isfinite(target)) or not _reachable(cfg, target):
        return Outcome(False, f"target {np.round(target, 3).tolist()} is outside the workspace")
    if primitive == "grasp":
        return _fast_grasp(hand, target, start)
    direction = DIRECTIONS[primitive]
    end = target + direction * cfg.push_distance
    if not _reachable(cfg, end):
        return Outcome(False, f"{primitive} would end at {np.round(end, 3).tolist()}, outside the workspace")
    return _fast_push(hand, target, direction, start)


def _reset(hand: Hand, start: mujoco.MjData) -> None:
    mujoco.mj_copyData(hand.scene.data, hand.scene.model, start)
    hand.detach()


def _fast_finish(hand: Hand) -> None:
    _place(hand, np.array(hand_park(hand.cfg)))
    hand.fingers_to(hand.cfg.gripper_opening / 2, 0.05)
    settle(hand.scene, 0.05, max_extra=0.6, vel_tol=0.02)


def _fast_push(hand: Hand, target: np.ndarray, direction: np.ndarray, start: mujoco.MjData) -> Outcome:
    cfg = hand.cfg
    tz = cfg.table_center[2]
    z = max(tz + 0.012, target[2] - 0.015)
    high = tz + cfg.approach_height
    blocked = ""
    for standoff in cfg.push_standoffs:
        begin = target - direction * standoff
        begin[2] = z
        if not _reachable(cfg, begin):
            blocked = f"approach point {np.round(begin, 3).tolist()} is outside the workspace"
            continue
        hand.scene.data.ctrl[:] = 0.0  # fingers closed: a compact pusher
        _place(hand, np.array([begin[0], begin[1], high]))
        try:
            hand.move(begin, cfg.hand_speed / 2, guard=True)
        except ApproachBlocked as err:
            blocked = str(err)
            _reset(hand, start)
            continue
        end = target + direction * cfg.push_distance
        end[2] = z
        hand.move(end, cfg.push_speed)
        hand.move(np.array([end[0], end[1], high]), cfg.hand_speed / 2)
        _fast_finish(hand)
        return Outcome(True)
    hand.scene.data.ctrl[:] = cfg.gripper_opening / 2
    return Outcome(False, f"collision on approach: {blocked}")


def _fast_grasp(hand: Hand, target: np.ndarray, start: mujoco.MjData) -> Outcome:
    cfg = hand.cfg
    tz = cfg.table_center[2]
    high = tz + cfg.approach_height
    z = max(tz + 0.006, target[2] - 0.03)
    above = np.array([target[0], target[1], high])
    hand.scene.data.ctrl[:] = cfg.gripper_opening / 2
    _place(hand, above)
    try:
        hand.move(np.array([target[0], target[1], z]), cfg.hand_speed / 2, guard=True)
    except ApproachBlocked as err:
        _reset(hand, start)
        return Outcome(False, f"collision on approach: {err}")
    hand.fingers_to(0.0, 0.3)
    obj = hand._finger_object()  # noqa: SLF001 - the same rule as the live grasp
    removed = 0
    if obj:
        hand.attach(obj)
    hand.move(above, cfg.hand_speed / 2)
    if obj:
        # carried away: the object leaves the table with the hand (the flight to the bin
        # touches nothing on the table); it waits on the floor behind the robot, where the
        # scene's objects wait before the pile is dropped, instead of in the bin
        hand.detach()
        m, d = hand.scene.model, hand.scene.data
        a = hand.scene.qpos_adr[obj]
        d.qpos[a : a + 7] = (-2.0 - 0.3 * obj, 0.0, hand.scene.objects[obj - 1].extent, 1.0, 0.0, 0.0, 0.0)
        dof = m.jnt_dofadr[m.body_jntadr[hand.scene.body_ids[obj]]]
        d.qvel[dof : dof + 6] = 0.0
        hand.present[obj] = False
        removed = obj
    _fast_finish(hand)
    return Outcome(True, "" if obj else "grasp closed on nothing", removed)
