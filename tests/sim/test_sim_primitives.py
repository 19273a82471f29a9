"""Primitives: pushes move the target the commanded way, a grasp removes it, failures restore."""

from __future__ import annotations

import numpy as np
import pytest
from sim_helpers import robot

from interseg_cli.robot.errors import RobotError
from interseg_cli.sim.primitives import DIRECTIONS


def _pos(r, k: int) -> np.ndarray:
    return r.scene.data.xpos[r.scene.body_ids[k]].copy()


@pytest.mark.parametrize("primitive", sorted(DIRECTIONS))
def test_push_moves_target_in_commanded_direction(primitive: str) -> None:
    r = robot(seed=11, n=(1, 1))
    before = _pos(r, 1)
    res = r.execute(primitive, before)
    after = _pos(r, 1)
    r.close()
    assert res.success, res.message
    delta = (after - before)[:2]
    d = DIRECTIONS[primitive][:2]
    along = float(delta @ d)
    across = float(abs(delta @ np.array([-d[1], d[0]])))
    assert 0.5 * r.config.push_distance < along < 3 * r.config.push_distance, delta
    assert across < along / 2, delta
    # frames at >= 10 Hz while it ran, the last one the settled view at the end stamp
    stamps = np.array([f.stamp_ns for f in res.frames])
    assert len(stamps) >= 5 and np.all(np.diff(stamps) > 0)
    assert np.max(np.diff(stamps[:-1])) <= 1e8 + 1e6
    assert stamps[-1] == res.end_stamp_ns and stamps[0] > res.start_stamp_ns


def test_grasp_removes_the_object() -> None:
    r = robot(seed=11, n=(1, 1))
    res = r.execute("grasp", _pos(r, 1))
    assert res.success and res.removed_object == 1
    assert list(r.object_ids()) == []
    c = r.contacts()
    assert list(c.removed) == [1] and len(c.object_ids) == 0
    obs = res.frames[-1]
    assert not (obs.instances == 1).any()  # gone from the ground-truth image
    bx, by, _ = r.config.bin_center
    assert np.hypot(*(_pos(r, 1)[:2] - (bx, by))) < 0.15  # it lies in the bin
    r.close()


def test_unreachable_target_fails_and_leaves_scene_unchanged() -> None:
    r = robot(seed=5, n=(3, 3))
    q = r.scene.data.qpos.copy()
    res = r.execute("push_left", np.array([3.0, 0.0, 0.75]))
    assert not res.success and "workspace" in res.message
    np.testing.assert_allclose(r.scene.data.qpos, q, atol=1e-9)
    # a push whose end leaves the table fails too
    edge = np.array([r.config.table_center[0], r.config.table_size[1] / 2 - 0.06, 0.75])
    assert not r.execute("push_left", edge).success
    r.close()


def test_blocked_approach_fails_and_restores_the_state() -> None:
    # seed 5 with 6 objects: the open fingers descending onto object 1 hit its neighbours
    r = robot(seed=5, n=(6, 6))
    q = r.scene.data.qpos.copy()
    res = r.execute("grasp", _pos(r, 1))
    assert not res.success and "collision on approach" in res.message
    np.testing.assert_allclose(r.scene.data.qpos, q, atol=1e-9)
    assert res.frames and res.end_stamp_ns > res.start_stamp_ns  # time ran on, stamps stay monotonic
    assert list(r.object_ids()) == [1, 2, 3, 4, 5, 6]
    r.close()


def test_unknown_primitive_is_a_robot_error() -> None:
    r = robot(seed=1, n=(1, 1))
    with pytest.raises(RobotError, match="unknown primitive 'wave'"):
        r.execute("wave", np.zeros(3))
    r.close()


def test_an_object_beyond_the_grippers_payload_slips_out_and_stays() -> None:
    from dataclasses import replace

    from sim_helpers import CFG

    from interseg_cli.robot.sim_robot import SimRobot

    r = robot(seed=11, n=(1, 1))
    mass = float(r.scene.model.body_mass[r.scene.body_ids[1]])
    r.close()
    weak = SimRobot(11, objects=(1, 1), config=replace(CFG, payload_kg=0.5 * mass), noise=False)
    before = _pos(weak, 1)
    res = weak.execute("grasp", before)
    assert res.success and res.removed_object == 0 and "too heavy" in res.message
    assert list(weak.object_ids()) == [1]
    assert np.linalg.norm((_pos(weak, 1) - before)[:2]) < 0.02  # it stayed where it was
    weak.close()
