"""End to end on the MuJoCo simulator: drive-robot --policy maxent recorded to .mcap, replayed
by replay-online with the same weights and seed (parity), through the CLI as a user runs it."""

from __future__ import annotations

import json

import pytest
from online_boxes import box_weights
from typer.testing import CliRunner

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """(weights path, recording path, drive report) of a 3-action maxent-fg sim episode."""
    from interseg_cli.io.writer import RecordingWriter
    from interseg_cli.jobs.drive import drive_online
    from interseg_cli.robot.recording import RecordingRobot
    from interseg_cli.robot.sim_robot import SimRobot

    d = tmp_path_factory.mktemp("sim")
    w = box_weights(0).save(d / "w.json")
    rec_path = d / "run.mcap"
    robot = SimRobot(3736078279, objects=(4, 6))
    writer = RecordingWriter(rec_path)
    try:
        rep = drive_online(
            robot,
            policy="maxent",
            weights=w,
            adapt=True,
            max_actions=3,
            seed=77,
            episode=0,
            recorder=RecordingRobot(robot, writer),
            rrd=None,
        )
    finally:
        robot.close()
        writer.close()
    return w, rec_path, rep


def test_sim_report_has_segmentation_before_and_after(recorded) -> None:
    _, _, rep = recorded
    assert rep["steps"] and rep["stopped_because"]
    for when in ("before", "after"):
        seg = rep["segmentation"][when]
        for key in ("overlap_f", "boundary_f", "f75", "singulated"):
            assert 0.0 <= seg[key] <= 1.0
    assert all(a["label"] in (0, 1) for a in rep["actions"])


def test_replay_of_a_maxent_recording_reproduces_its_decisions(recorded, tmp_path) -> None:
    from interseg_cli.cli import app

    w, rec_path, live = recorded
    out = tmp_path / "replay.json"
    res = CliRunner().invoke(
        app, ["replay-online", str(rec_path), "--weights", str(w), "--seed", "77", "--report", str(out)]
    )
    assert res.exit_code == 0, res.output
    rep = json.loads(out.read_text())
    assert rep["parity"]["equal"], rep["parity"]
    assert [s["chosen"] for s in rep["steps"]] == [s["chosen"] for s in live["steps"]]
    assert rep["parity"]["max_probability_difference"] < 1e-9
    assert rep["weights"]["final_row_norms"] == pytest.approx(live["weights"]["final_row_norms"])
    assert "decisions equal the recorded ones" in res.output
    # not only the decisions: the whole loop state is the same at every step
    for a, b in zip(live["steps"], rep["steps"]):
        assert a["queue"] == b["queue"] and a["reward"] == b["reward"] and a["popped"] == b["popped"]
    assert rep["segmentation"]["before"] == live["segmentation"]["before"]


@pytest.fixture(scope="module")
def recorded_candidates(tmp_path_factory):
    """(weights path, recording path, drive report) of a 3-action episode in the candidate
    action space (greedy max-ent over every (location, primitive) candidate)."""
    from dataclasses import replace

    import numpy as np

    from interseg_cli.features.vector import candidate_layout
    from interseg_cli.io.types import PRIMITIVES
    from interseg_cli.io.writer import RecordingWriter
    from interseg_cli.jobs.drive import drive_online
    from interseg_cli.jobs.pipeline import PipelineConfig
    from interseg_cli.learning.weights import Weights
    from interseg_cli.online.config import ActionSpace, OnlineConfig, PolicyMode
    from interseg_cli.robot.recording import RecordingRobot
    from interseg_cli.robot.sim_robot import SimRobot

    d = tmp_path_factory.mktemp("simcand")
    layout = candidate_layout()
    rng = np.random.default_rng(5)
    w = Weights(
        PRIMITIVES,
        rng.normal(scale=0.3, size=(len(PRIMITIVES), layout.total)),
        np.array([-3.0, 0.0, 0.0, 0.0, 0.0]),
        np.full(layout.total, 0.05),
        np.full(layout.total, 0.1),
        0.0,
        "maxent",
        layout.to_list(),
    ).save(d / "wc.json")
    rec_path = d / "run.mcap"
    online = replace(OnlineConfig(), action_space=ActionSpace.CANDIDATES, mode=PolicyMode.SAMPLE)
    robot = SimRobot(3736078279, objects=(4, 6))
    writer = RecordingWriter(rec_path)
    try:
        rep = drive_online(
            robot,
            policy="maxent",
            weights=w,
            adapt=False,
            max_actions=3,
            seed=78,
            episode=0,
            recorder=RecordingRobot(robot, writer),
            rrd=None,
            pipeline=PipelineConfig(online=online),
        )
    finally:
        robot.close()
        writer.close()
    return w, rec_path, rep


def test_replay_in_the_candidate_space_reproduces_the_chosen_candidates(
    recorded_candidates, tmp_path
) -> None:
    from interseg_cli.cli import app

    w, rec_path, live = recorded_candidates
    assert live["steps"] and all("candidates" in s for s in live["steps"])
    out = tmp_path / "replay.json"
    res = CliRunner().invoke(
        app,
        [
            "replay-online",
            str(rec_path),
            "--weights",
            str(w),
            "--seed",
            "78",
            "--no-adapt",
            "--report",
            str(out),
            "--set",
            "online.action_space=candidates",
            "--set",
            "online.mode=sample",
        ],
    )
    assert res.exit_code == 0, res.output
    rep = json.loads(out.read_text())
    assert rep["parity"]["equal"], rep["parity"]
    assert [s["candidates"]["chosen"] for s in rep["steps"]] == [
        s["candidates"]["chosen"] for s in live["steps"]
    ]
    assert [s["target"] for s in rep["steps"]] == [s["target"] for s in live["steps"]]
    assert rep["parity"]["max_probability_difference"] < 1e-9
