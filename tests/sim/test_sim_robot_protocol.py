"""SimRobot satisfies the Robot protocol; RecordingRobot records every view with TF."""

from __future__ import annotations

import numpy as np
from sim_helpers import robot

from interseg_cli.robot.protocol import Robot
from interseg_cli.robot.recording import RecordingRobot


class FakeWriter:
    """Collects what a RecordingWriter would write (the writer itself is tested in tests/io)."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, object]] = []

    def write_tf(self, transforms, static: bool = False) -> None:
        self.calls.append(("tf_static" if static else "tf", [t.child for t in transforms]))

    def write_observation(self, obs, cloud: bool = False, bumblebee: bool = True) -> None:
        self.calls.append(("obs", (obs.stamp_ns, cloud, obs.bumblebee is not None)))

    def write_action(self, event) -> None:
        self.calls.append(("action", event))


def test_sim_robot_is_a_robot_with_ground_truth() -> None:
    r = robot(seed=1, n=(3, 3))
    assert isinstance(r, Robot)
    assert r.n_objects == 3 and list(r.object_ids()) == [1, 2, 3]
    c = r.contacts()
    assert c.poses.shape == (3, 7) and c.frame_id == "base_link"
    assert np.all(c.pairs[:, 0] < c.pairs[:, 1]) if len(c.pairs) else True
    frames = {t.child for t in r.transforms(True)} | {t.child for t in r.transforms(False)}
    assert frames == {"head_link", "camera_rgb_optical_frame", "bumblebee_left_optical_frame", "hand"}
    r.close()


def test_recording_robot_records_views_frames_and_tf() -> None:
    w = FakeWriter()
    rec = RecordingRobot(robot(seed=11, n=(1, 1)), w, cloud=True)
    obs = rec.observe()
    seen = []
    res = rec.execute("push_left", obs.contacts.poses[0, :3], on_frame=seen.append)
    kinds = [k for k, _ in w.calls]
    assert kinds[0] == "tf_static" and kinds.count("tf_static") == 1
    n_obs = kinds.count("obs")
    assert n_obs == 1 + len(res.frames) == 1 + len(seen) and kinds.count("tf") == n_obs
    clouds = [c for k, (stamp, c, bb) in ((k, v) for k, v in w.calls if k == "obs")]
    assert clouds[0] and clouds[-1] and not any(clouds[1:-1])  # clouds for the settled views only
    assert rec.n_objects == 1  # ground-truth accessors pass through
    rec.close()
