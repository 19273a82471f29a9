"""Physics-only rollouts and frames rendered on demand: the same physics and pixels as the full
path, without touching the robot's state."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from interseg_cli.online.sources import split_frames  # noqa: E402
from interseg_cli.robot.protocol import evenly_spaced  # noqa: E402
from interseg_cli.robot.sim_robot import SimRobot  # noqa: E402


def _target(robot: SimRobot, k: int) -> np.ndarray:
    return robot.scene.data.xpos[robot.scene.body_ids[k]].copy()


def test_exact_rollout_reaches_the_state_execute_reaches_and_leaves_the_robot_alone() -> None:
    with SimRobot(7, objects=(4, 4), noise=False) as robot:
        k = int(robot.object_ids()[0])
        qpos = robot.scene.data.qpos.copy()
        t = robot.scene.data.time
        fast = robot.rollout("push_left", _target(robot, k))
        exact = robot.rollout("push_left", _target(robot, k), exact=True)
        assert np.array_equal(robot.scene.data.qpos, qpos) and robot.scene.data.time == t
        res = robot.execute("push_left", _target(robot, k), max_frames=0)
        assert exact.success == res.success
        live = np.array([robot.scene.data.xpos[b] for b in robot.scene.body_ids[1:]])
        assert np.array_equal(exact.poses_after[1:, :3], live)
        if exact.success:  # the pushed object moved in both fidelities, about the same way
            assert exact.moved[k] > 0.01 and fast.moved[k] > 0.01
            assert abs(exact.moved[k] - fast.moved[k]) < 0.05
        assert fast.sim_seconds < exact.sim_seconds


def test_a_rollout_grasp_takes_the_object_off_the_table() -> None:
    with SimRobot(13, objects=(3, 3), noise=False) as robot:
        for k in robot.object_ids():
            r = robot.rollout("grasp", _target(robot, int(k)))
            if r.removed_object:
                assert not r.present_after[r.removed_object]
                assert r.removed_object not in r.pairs_after
                assert robot.present[r.removed_object]  # the robot's own scene still has it
                return
        pytest.fail("no object of the scene could be grasped in a rollout")


def test_frames_rendered_on_demand_equal_the_full_stream() -> None:
    def run(max_frames: int | None) -> tuple[list, object, np.ndarray]:
        with SimRobot(11, objects=(3, 3), noise=True) as robot:
            robot.observe()
            res = robot.execute(
                "push_right", _target(robot, int(robot.object_ids()[0])), max_frames=max_frames
            )
            during, after = split_frames(res.frames, res.start_stamp_ns, res.end_stamp_ns)
            return during, after, robot.observe().depth

    full, after_full, next_full = run(None)
    some, after_some, next_some = run(3)
    assert len(full) > 3
    picked = [full[i] for i in evenly_spaced(len(full), 3)]
    assert [f.stamp_ns for f in some] == [f.stamp_ns for f in picked]
    for a, b in [*zip(picked, some, strict=True), (after_full, after_some)]:
        assert a.index == b.index and np.array_equal(a.rgb, b.rgb)
        assert np.array_equal(a.depth, b.depth, equal_nan=True)
        assert np.array_equal(a.instances, b.instances)
        assert np.array_equal(a.contacts.pairs, b.contacts.pairs)
    # the noise of the views after a primitive does not depend on how many frames were rendered
    assert np.array_equal(next_full, next_some, equal_nan=True)
