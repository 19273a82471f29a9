"""End to end on the MuJoCo simulator: drive-robot --policy maxent recorded to .mcap, replayed
by replay-online with the same weights and seed (parity), through the CLI as a user runs it."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from online_boxes import box_weights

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
        rep = drive_online(robot, policy="maxent", weights=w, adapt=True, max_actions=3,
                           seed=77, episode=0, recorder=RecordingRobot(robot, writer), rrd=None)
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
    res = CliRunner().invoke(app, ["replay-online", str(rec_path), "--weights", str(w),
                                   "--seed", "77", "--report", str(out)])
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
