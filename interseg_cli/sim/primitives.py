"""The floating hand and the five Cartesian movement primitives, stepped in MuJoCo.

The hand is a mocap body moved along straight lines at a fixed speed; physics runs underneath, so
pushed objects slide, topple and collide. A grasp closes the fingers and, if both fingers touch one
object, carries it rigidly (kinematic attachment, like a weld) to the bin. While a primitive runs,
``tick`` is called every ``1 / record_rate`` simulated seconds so the robot can capture a frame.
A primitive that cannot be executed (target off the workspace, the hand hits something on its way
down) restores the physical state and reports why.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from interseg_cli.sim.config import SimConfig
from interseg_cli.sim.errors import SimError
from interseg_cli.sim.scene import Scene, hand_park, settle

DIRECTIONS: dict[str, np.ndarray] = {
    "push_forward": np.array([1.0, 0.0, 0.0]),
    "pull_backward": np.array([-1.0, 0.0, 0.0]),
    "push_left": np.array([0.0, 1.0, 0.0]),
    "push_right": np.array([0.0, -1.0, 0.0]),
}


@dataclass
class Outcome:
    """Result of one primitive in the simulator."""

    success: bool
    message: str = ""
    removed_object: int = 0


class ApproachBlocked(SimError):
    """The hand touched something while descending onto the target."""


class Hand:
    """Moves the mocap hand, steps physics and calls ``tick`` at the recording rate."""

    def __init__(self, scene: Scene, cfg: SimConfig, present: np.ndarray) -> None:
        self.scene, self.cfg, self.present = scene, cfg, present
        m = scene.model
        names = ("palm", "wrist", "finger_l", "finger_r")
        self.hand_geoms = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names}
        self._is_hand = np.zeros(m.ngeom, dtype=bool)
        self._is_hand[sorted(self.hand_geoms)] = True
        self.fingers = (
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "finger_l"),
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "finger_r"),
        )
        self.table_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self.tick: Callable[[], None] = lambda: None
        self.next_tick = 0.0
        self.attached = 0
        self._rel: tuple[np.ndarray, np.ndarray] | None = None

    # -- low level ---------------------------------------------------------------------------
    @property
    def pos(self) -> np.ndarray:
        return self.scene.data.mocap_pos[self.scene.hand_mocap].copy()

    def _step(self, n: int = 1) -> None:
        """``n`` physics steps, carrying an attached object after each and calling ``tick``
        after the step that reaches the next recording time. Without an attached object the
        steps up to the next tick run as one ``mj_step(nstep=k)`` call (the same steps: MuJoCo
        advances ``time`` by ``timestep`` per step, which is how ``k`` is counted here)."""
        m, d = self.scene.model, self.scene.data
        h = m.opt.timestep
        while n > 0:
            if self.attached:
                mujoco.mj_step(m, d)
                self._carry()
                n -= 1
            else:
                k, t = 0, d.time
                while k < n:
                    k += 1
                    t += h
                    if t + 1e-9 >= self.next_tick:
                        break
                mujoco.mj_step(m, d, nstep=k)
                n -= k
            if d.time + 1e-9 >= self.next_tick:
                self.next_tick += 1.0 / self.cfg.record_rate
                self.tick()

    def _touching(self) -> bool:
        """Whether the hand touches anything (not of the hand) now: ``bool(hand_contacts())``,
        checked once per guarded step, so in plain Python over the few contacts."""
        d = self.scene.data
        if d.ncon == 0:
            return False
        hand, dist = self.hand_geoms, None
        for i, (g1, g2) in enumerate(d.contact.geom.tolist()):
            if (g1 in hand) != (g2 in hand):
                if dist is None:
                    dist = d.contact.dist
                if dist[i] <= 0:
                    return True
        return False

    def hand_contacts(self) -> set[int]:
        """Geom ids (not of the hand) the hand touches now."""
        d = self.scene.data
        if d.ncon == 0:
            return set()
        geom = d.contact.geom.reshape(-1, 2)
        touching = d.contact.dist <= 0
        in_hand = self._is_hand[geom]
        first = touching & in_hand[:, 0] & ~in_hand[:, 1]
        second = touching & in_hand[:, 1] & ~in_hand[:, 0]
        return {int(g) for g in geom[first, 1]} | {int(g) for g in geom[second, 0]}

    def move(self, goal: np.ndarray, speed: float, *, guard: bool = False) -> None:
        """Straight-line move of the hand to ``goal`` (3,) at ``speed`` m/s, one mocap waypoint
        per physics step; with ``guard`` raise ApproachBlocked on the first contact with anything."""
        m, d = self.scene.model, self.scene.data
        start = self.pos
        dist = float(np.linalg.norm(goal - start))
        n = max(1, int(np.ceil(dist / speed / m.opt.timestep)))
        # waypoint i is start + (goal - start) * (i / n), all of them at once
        path = start + (np.asarray(goal) - start) * (np.arange(1, n + 1) / n)[:, None]
        mocap = d.mocap_pos[self.scene.hand_mocap]  # a view into the MjData
        step, period = mujoco.mj_step, 1.0 / self.cfg.record_rate
        for p in path:
            mocap[:] = p
            step(m, d)
            if self.attached:
                self._carry()
            if d.time + 1e-9 >= self.next_tick:
                self.next_tick += period
                self.tick()
            if guard and self._touching():
                hit = sorted(
                    mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or str(g) for g in self.hand_contacts()
                )
                raise ApproachBlocked(f"the hand would touch {', '.join(hit)} on its way down")

    def wait(self, seconds: float) -> None:
        self._step(max(1, int(seconds / self.scene.model.opt.timestep)))

    def fingers_to(self, half_opening: float, seconds: float = 0.25) -> None:
        self.scene.data.ctrl[:] = half_opening
        self.wait(seconds)

    # -- attachment ----------------------------------------------------------------------------
    def _finger_object(self) -> int:
        """Object id touched by both fingers (0 if none)."""
        d, go = self.scene.data, self.scene.geom_object
        touched: dict[int, set[int]] = {self.fingers[0]: set(), self.fingers[1]: set()}
        for i in range(d.ncon):
            g1, g2 = int(d.contact[i].geom[0]), int(d.contact[i].geom[1])
            for f, other in ((g1, g2), (g2, g1)):
                if f in touched and go[other]:
                    touched[f].add(int(go[other]))
        both = touched[self.fingers[0]] & touched[self.fingers[1]]
        return min(both) if both else 0

    def attach(self, obj: int) -> None:
        d, b = self.scene.data, self.scene.body_ids[obj]
        hp = self.pos
        self._rel = (d.xpos[b] - hp, d.xquat[b].copy())
        self.attached = obj

    def detach(self) -> None:
        self.attached = 0
        self._rel = None

    def _carry(self) -> None:
        m, d = self.scene.model, self.scene.data
        assert self._rel is not None
        a = self.scene.qpos_adr[self.attached]
        d.qpos[a : a + 3] = self.pos + self._rel[0]
        d.qpos[a + 3 : a + 7] = self._rel[1]
        dof = m.jnt_dofadr[m.body_jntadr[self.scene.body_ids[self.attached]]]
        d.qvel[dof : dof + 6] = 0.0

    # -- state ---------------------------------------------------------------------------------
    def snapshot(self) -> dict[str, np.ndarray]:
        d = self.scene.data
        return {k: getattr(d, k).copy() for k in ("qpos", "qvel", "act", "ctrl", "mocap_pos", "mocap_quat")}

    def restore(self, snap: dict[str, np.ndarray]) -> None:
        """Put the physical state back (simulated time keeps running, so stamps stay monotonic)."""
        d = self.scene.data
        for k, v in snap.items():
            getattr(d, k)[:] = v
        d.qacc_warmstart[:] = 0
        self.detach()
        mujoco.mj_forward(self.scene.model, d)


def _reachable(cfg: SimConfig, p: np.ndarray) -> bool:
    cx, cy, tz = cfg.table_center
    sx, sy = cfg.table_size
    m = cfg.workspace_margin
    return abs(p[0] - cx) <= sx / 2 - m and abs(p[1] - cy) <= sy / 2 - m and tz - 0.02 <= p[2] <= tz + 0.35


def run_primitive(hand: Hand, primitive: str, target: np.ndarray) -> Outcome:
    """Execute ``primitive`` at ``target`` (3,) base frame; the hand starts and ends parked."""
    cfg = hand.cfg
    target = np.asarray(target, float).reshape(3)
    if not np.all(np.isfinite(target)) or not _reachable(cfg, target):
        return Outcome(False, f"target {np.round(target, 3).tolist()} is outside the workspace")
    if primitive == "grasp":
        return _grasp(hand, target)
    direction = DIRECTIONS[primitive]
    end = target + direction * cfg.push_distance
    if not _reachable(cfg, end):
        return Outcome(False, f"{primitive} would end at {np.round(end, 3).tolist()}, outside the workspace")
    return _push(hand, target, direction)


def _finish(hand: Hand) -> None:
    hand.move(np.array(hand_park(hand.cfg)), hand.cfg.hand_speed)
    hand.fingers_to(hand.cfg.gripper_opening / 2, 0.05)
    settle(hand.scene, 0.05, max_extra=0.6, vel_tol=0.02)


def _approach_free(hand: Hand, above: np.ndarray, low: np.ndarray) -> str:
    """Probe the approach (move above, then descend to ``low``) without recording and without
    time passing, then put everything back. Returns "" if free, else what was hit. (The robot
    plans its approach; a blocked one is reported, not executed.)"""
    d = hand.scene.data
    snap, t, tick, nt = hand.snapshot(), d.time, hand.tick, hand.next_tick
    hand.tick = lambda: None
    try:
        hand.move(above, hand.cfg.hand_speed)
        hand.move(low, hand.cfg.hand_speed / 2, guard=True)
        return ""
    except ApproachBlocked as err:
        return str(err)
    finally:
        hand.restore(snap)
        d.time, hand.tick, hand.next_tick = t, tick, nt


def _push(hand: Hand, target: np.ndarray, direction: np.ndarray) -> Outcome:
    cfg = hand.cfg
    tz = cfg.table_center[2]
    z = max(tz + 0.012, target[2] - 0.015)
    high = tz + cfg.approach_height
    blocked = ""
    hand.scene.data.ctrl[:] = 0.0  # fingers closed: a compact pusher
    for standoff in cfg.push_standoffs:
        start = target - direction * standoff
        start[2] = z
        above = np.array([start[0], start[1], high])
        if not _reachable(cfg, start):
            blocked = f"approach point {np.round(start, 3).tolist()} is outside the workspace"
            continue
        blocked = _approach_free(hand, above, start)
        if blocked:
            continue
        hand.fingers_to(0.0, 0.0)
        hand.move(above, cfg.hand_speed)
        hand.move(start, cfg.hand_speed / 2)
        end = target + direction * cfg.push_distance
        end[2] = z
        hand.move(end, cfg.push_speed)
        hand.move(np.array([end[0], end[1], high]), cfg.hand_speed / 2)
        _finish(hand)
        return Outcome(True)
    hand.scene.data.ctrl[:] = cfg.gripper_opening / 2
    return Outcome(False, f"collision on approach: {blocked}")


def _grasp(hand: Hand, target: np.ndarray) -> Outcome:
    cfg = hand.cfg
    tz = cfg.table_center[2]
    high = tz + cfg.approach_height
    z = max(tz + 0.006, target[2] - 0.03)
    above = np.array([target[0], target[1], high])
    low = np.array([target[0], target[1], z])
    hand.scene.data.ctrl[:] = cfg.gripper_opening / 2
    blocked = _approach_free(hand, above, low)
    if blocked:
        return Outcome(False, f"collision on approach: {blocked}")
    hand.move(above, cfg.hand_speed)
    hand.move(low, cfg.hand_speed / 2)
    hand.fingers_to(0.0, 0.3)
    obj = hand._finger_object()
    removed = 0
    if obj and float(hand.scene.model.body_mass[hand.scene.body_ids[obj]]) > cfg.payload_kg:
        # beyond the gripper's payload the object slips out as the hand lifts: it stays put
        hand.fingers_to(cfg.gripper_opening / 2, 0.2)
        hand.move(above, cfg.hand_speed / 2)
        _finish(hand)
        return Outcome(True, "object too heavy to lift: it slipped out")
    if obj:
        hand.attach(obj)
    hand.move(above, cfg.hand_speed / 2)
    if obj:
        bx, by, bz = cfg.bin_center
        hand.move(np.array([bx, by, bz + 0.25]), cfg.hand_speed)
        hand.detach()
        hand.fingers_to(cfg.gripper_opening / 2, 0.2)
        hand.present[obj] = False
        removed = obj
    _finish(hand)
    return Outcome(True, "" if obj else "grasp closed on nothing", removed)
