"""replay-online user errors: one `error: ...` line naming the file, exit code 2."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from online_boxes import BoxRobot, box_weights
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.errors import ConfigError
from interseg_cli.jobs.drive import drive_online


def invoke(*args: str):
    return CliRunner().invoke(app, ["replay-online", *args])


def test_missing_recording(tmp_path) -> None:
    w = box_weights().save(tmp_path / "w.json")
    res = invoke(str(tmp_path / "nope.mcap"), "--weights", str(w))
    assert res.exit_code == 2
    assert "error:" in res.output and "nope.mcap" in res.output and "Traceback" not in res.output


@pytest.fixture()
def no_action_recording(tmp_path):
    from interseg_cli.io.writer import RecordingWriter

    path = tmp_path / "still.mcap"
    robot = BoxRobot(seed=0)
    with RecordingWriter(path) as w:
        for _ in range(2):
            w.write_observation(robot.observe())
    return path


def test_recording_without_actions(no_action_recording, tmp_path) -> None:
    w = box_weights().save(tmp_path / "w.json")
    res = invoke(str(no_action_recording), "--weights", str(w))
    assert res.exit_code == 2
    assert "no ActionEvent" in res.output and "still.mcap" in res.output


def test_bad_weights_file(no_action_recording, tmp_path) -> None:
    bad = tmp_path / "w.json"
    bad.write_text("{not json")
    res = invoke(str(no_action_recording), "--weights", str(bad))
    assert res.exit_code == 2 and "w.json" in res.output and "error:" in res.output


def test_bad_rrd_name(no_action_recording, tmp_path) -> None:
    w = box_weights().save(tmp_path / "w.json")
    res = invoke(str(no_action_recording), "--weights", str(w), "--rrd", str(tmp_path / "x.txt"))
    assert res.exit_code == 2 and ".rrd" in res.output


def _drive_without_weights(policy: str, *, adapt: bool = True, **kw: Any) -> None:
    """``drive_online`` on a box robot with no weights file (every case below is refused)."""
    drive_online(
        BoxRobot(),
        policy=policy,
        weights=None,
        adapt=adapt,
        max_actions=1,
        seed=0,
        episode=0,
        backend=object(),
        **kw,
    )


def test_drive_online_user_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match="--weights"):
        _drive_without_weights("maxent")
    with pytest.raises(ConfigError, match="--policy svm needs --weights"):
        _drive_without_weights("svm")
    with pytest.raises(ConfigError, match="--policy expert in the online loop needs online.action_space"):
        _drive_without_weights("expert")
    with pytest.raises(ConfigError, match="counterfactual oracle"):
        _drive_without_weights("expert", action_space="candidates")
    with pytest.raises(ConfigError, match="action space 'everywhere': choose"):
        _drive_without_weights("random", action_space="everywhere")
    with pytest.raises(
        ConfigError, match=r"--policy ranker needs --weights R\.json \(a ranker from `interseg demonstrate`\)"
    ):
        _drive_without_weights("ranker", adapt=False)
    with pytest.raises(ConfigError, match="'oracle': the online loop runs one of"):
        _drive_without_weights("oracle")
    assert np.isfinite(box_weights().W).all()


def test_session_and_shift_options_user_errors(tmp_path) -> None:
    """--carry-weights/--weights-out need an adapting weighted policy on the simulator, and an
    unknown --shift is refused before any scene runs: one error line, exit 2."""
    runner = CliRunner()
    res = runner.invoke(app, ["drive-robot", "--policy", "heuristic", "--carry-weights"])
    assert res.exit_code == 2
    assert res.output == (
        "error: --carry-weights / --weights-out need the online update: --policy maxent or svm "
        "(no --no-adapt), or --policy ranker --adapt\n"
    )
    res = runner.invoke(
        app,
        [
            "drive-robot",
            "--robot",
            "ros2",
            "--policy",
            "heuristic",
            "--weights-out",
            str(tmp_path / "w.json"),
        ],
    )
    assert res.exit_code == 2 and "apply to --robot sim only" in res.output
    assert not (tmp_path / "w.json").exists()
    res = runner.invoke(app, ["evaluate", "--shift", "sideways", "--out", str(tmp_path / "ev")])
    assert res.exit_code == 2 and "sideways" in res.output
    assert not (tmp_path / "ev" / "study.json").exists()
