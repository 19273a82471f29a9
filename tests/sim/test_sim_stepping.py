"""The hand's stepping is the plain one-step-at-a-time loop, bit for bit: batched waits call
``tick`` after the same steps, precomputed moves put the mocap hand at the same waypoints, and
the guard stops at the same step with the same message."""

from __future__ import annotations

import mujoco
import numpy as np
from sim_helpers import robot

from interseg_cli.sim.primitives import ApproachBlocked, Hand


def _reference_step(hand: Hand, ticks: list[float], n: int) -> None:
    m, d = hand.scene.model, hand.scene.data
    for _ in range(n):
        mujoco.mj_step(m, d)
        if hand.attached:
            hand._carry()
        if d.time + 1e-9 >= hand.next_tick:
            hand.next_tick += 1.0 / hand.cfg.record_rate
            ticks.append(d.time)


def _reference_move(hand: Hand, ticks: list[float], goal: np.ndarray, speed: float, guard: bool) -> str:
    d = hand.scene.data
    start = hand.pos
    n = max(1, int(np.ceil(float(np.linalg.norm(goal - start)) / speed / hand.scene.model.opt.timestep)))
    for i in range(1, n + 1):
        d.mocap_pos[hand.scene.hand_mocap] = start + (goal - start) * (i / n)
        _reference_step(hand, ticks, 1)
        if guard and hand.hand_contacts():
            return "blocked"
    return ""


def _state(hand: Hand) -> np.ndarray:
    d = hand.scene.data
    return np.concatenate([d.qpos, d.qvel, d.mocap_pos.ravel(), [d.time, hand.next_tick]])


def _run(seed: int, reference: bool) -> tuple[np.ndarray, list[float], list[str]]:
    r = robot(seed=seed, n=(4, 4))
    hand, ticks, events = r.hand, [], []
    hand.next_tick = r.scene.data.time + 0.1
    hand.tick = lambda: ticks.append(r.scene.data.time)
    target = r.scene.data.xpos[r.scene.body_ids[1]].copy()
    above = np.array([target[0], target[1], r.config.table_center[2] + r.config.approach_height])
    plan = [("move", above, r.config.hand_speed, False), ("wait", 0.33), ("move", target, 1.0, True)]
    plan += [("attach",), ("move", above, 1.0, False), ("wait", 0.04), ("detach",), ("wait", 0.05)]
    for step in plan:
        if step[0] == "attach":
            hand.attach(1)  # carried: placed with the hand after every step
        elif step[0] == "detach":
            hand.detach()
        elif step[0] == "wait":
            n = max(1, int(step[1] / r.scene.model.opt.timestep))
            _reference_step(hand, ticks, n) if reference else hand.wait(step[1])
        elif reference:
            events.append(_reference_move(hand, ticks, step[1], step[2], step[3]))
        else:
            try:
                hand.move(step[1], step[2], guard=step[3])
                events.append("")
            except ApproachBlocked:
                events.append("blocked")
    out = _state(hand)
    r.close()
    return out, ticks, events


def test_hand_stepping_equals_the_one_step_loop() -> None:
    blocked = False
    for seed in (3, 8):
        new, ticks, events = _run(seed, reference=False)
        ref, ref_ticks, ref_events = _run(seed, reference=True)
        assert np.array_equal(new, ref)
        assert ticks == ref_ticks and len(ticks) > 5
        assert events == ref_events
        blocked |= "blocked" in events
    assert blocked  # the guard fired in at least one scene (descending onto an object)
