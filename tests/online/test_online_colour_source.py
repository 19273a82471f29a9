"""The online loop's colour source: the live view keeps the Bumblebee2 only when the recording
does (so a replay computes the same features), and each step records which image was used."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from online_fakes import FakeBackend, FakeGibbs, FakeRobot, FakeWeights, make_world

from interseg_cli.io.types import Image
from interseg_cli.jobs.drive import RecordedView
from interseg_cli.online.config import OnlineConfig
from interseg_cli.online.loop import OnlineLoop
from interseg_cli.online.sources import RobotSource


class Recorder:
    def __init__(self, bumblebee: bool) -> None:
        self.bumblebee = bumblebee

    @property
    def records_bumblebee(self) -> bool:
        return self.bumblebee


def _view_with_bumblebee():
    obs = FakeRobot(make_world([[1]])).observe()
    bb = Image(obs.stamp_ns, "bumblebee_left_optical_frame", "rgb8", np.zeros((4, 4, 3), np.uint8))
    return replace(obs, bumblebee=bb, bumblebee_info=obs.camera_info, base_T_bumblebee=np.eye(4))


def test_the_live_view_drops_the_bumblebee_only_when_the_recording_does():
    obs = _view_with_bumblebee()
    assert RecordedView(Recorder(True))(obs).bumblebee is not None
    assert RecordedView(object())(obs).bumblebee is not None  # a bare robot: nothing recorded
    dropped = RecordedView(Recorder(False))(obs)
    assert dropped.bumblebee is None and dropped.base_T_bumblebee is None


class SourcedBackend(FakeBackend):
    def features(self, scene, graph, vertex):
        self.last_colour_source = "bumblebee" if len(graph.vertices) > 2 else "xtion"
        return super().features(scene, graph, vertex)


def test_each_step_records_the_colour_source_of_its_features():
    robot = FakeRobot(make_world([[1, 2]]))
    w = FakeWeights(np.zeros((5, 6)))
    loop = OnlineLoop(SourcedBackend(robot.states), FakeGibbs(), w, OnlineConfig(max_actions=1), adapt=False)
    res = loop.run(RobotSource(robot, policy="maxent"))
    assert res.steps[0]["colour_source"] == "bumblebee"  # the 4-vertex pile
