"""drive-robot recordings: determinism, every role present, read back, labels, CLI errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.io.types import ObjectContacts
from interseg_cli.robot.demonstrators import ExpertPolicy, RandomPolicy, ground_truth_label

runner = CliRunner()


def _drive(tmp: Path, *extra: str) -> tuple[object, Path]:
    res = runner.invoke(
        app,
        [
            "drive-robot",
            "--policy",
            "expert",
            "--episodes",
            "1",
            "--seed",
            "3",
            "--objects",
            "3-3",
            "--max-actions",
            "2",
            "--record-dir",
            str(tmp),
            "--report",
            str(tmp / "report.json"),
            *extra,
        ],
    )
    assert res.exit_code == 0, res.output
    return res, tmp / "episode_3_0.mcap"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    _, path = _drive(tmp_path_factory.mktemp("rec"), "--cloud")
    return path


def test_same_seed_gives_byte_identical_recording(tmp_path: Path, recorded: Path) -> None:
    _, again = _drive(tmp_path, "--cloud")
    assert again.read_bytes() == recorded.read_bytes()


def test_recording_has_every_role(recorded: Path) -> None:
    res = runner.invoke(app, ["inspect", str(recorded), "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    assert info["format"] in ("mcap", "ros2-mcap")
    missing = [role for role, topic in info["roles"].items() if topic is None]
    assert missing == [], missing
    counts = {t["name"]: t["count"] for t in info["topics"]}
    assert counts["/interseg/action"] >= 1
    assert counts["/camera/rgb/image_raw"] > 2 * counts["/interseg/action"]  # frames during motion


def test_recording_reads_back_as_episode(recorded: Path) -> None:
    from interseg_cli.io.episode import load_episode

    ep = load_episode(recorded)
    report = json.loads((recorded.parent / "report.json").read_text())["episodes"][0]
    assert len(ep.actions) == len(report["actions"]) >= 1
    a = ep.actions[0]
    assert a.policy == "expert" and a.episode == 0 and a.step == 0 and a.label in (0, 1)
    assert (
        a.label == report["actions"][0]["label"] and a.target_object == report["actions"][0]["target_object"]
    )
    assert ep.observation_before(a) is not None and ep.observation_after(a) is not None
    during = ep.frames_during(a)
    assert len(during) >= 0.9 * 10 * (a.end_stamp_ns - a.stamp_ns) / 1e9 - 2  # >= 10 Hz
    obs = ep.observations[0]
    assert obs.rgb.shape == (480, 640, 3) and obs.instances is not None and obs.contacts is not None
    assert obs.base_T_camera[2, 3] == pytest.approx(1.42)


def _contacts(pairs: list[tuple[int, int]], ids=(1, 2, 3, 4), removed=()) -> ObjectContacts:
    return ObjectContacts(
        0,
        "base_link",
        np.array(ids),
        np.array(pairs).reshape(-1, 2),
        np.array(removed, int),
        np.zeros((len(ids), 7)),
    )


def test_ground_truth_label() -> None:
    before = _contacts([(1, 2), (2, 3)])
    assert ground_truth_label(before, _contacts([(2, 3)]), 1) == 1  # a pair fewer
    assert ground_truth_label(before, _contacts([(1, 2), (2, 3)]), 1) == 0  # nothing changed
    assert ground_truth_label(before, _contacts([(1, 3), (2, 3)]), 1) == 0  # same count
    # grasping a touching object away is good
    assert ground_truth_label(before, _contacts([(2, 3)], ids=(2, 3, 4), removed=(1,)), 1, grasped=1) == 1
    # pairs anywhere in the scene count
    other = _contacts([(1, 2), (3, 4)])
    assert ground_truth_label(other, _contacts([(1, 2)]), 1) == 1
    assert ground_truth_label(other, _contacts([(1, 2), (3, 4)]), 1) == 0


def test_ground_truth_label_grasp_of_isolated_object_and_knock_off() -> None:
    before = _contacts([(1, 2)])  # 3 and 4 stand alone
    # grasping an isolated object while others still touch is not good ...
    assert ground_truth_label(before, _contacts([(1, 2)], ids=(1, 2, 3), removed=(4,)), 4, grasped=4) == 0
    # ... unless the scene is otherwise singulated
    alone = _contacts([])
    assert ground_truth_label(alone, _contacts([], ids=(1, 2, 3), removed=(4,)), 4, grasped=4) == 1
    # a pair fewer, but object 4 fell off the table: bad
    assert ground_truth_label(before, _contacts([], ids=(1, 2, 3), removed=(4,)), 1, grasped=0) == 0
    # unknown grasp: one removed object is the grasped one, two are a knock-off
    assert ground_truth_label(before, _contacts([], ids=(3, 4), removed=(1, 2)), 1) == 0
    assert ground_truth_label(before, _contacts([], ids=(2, 3, 4), removed=(1,)), 1) == 1
    # the target singulated without adding pairs is good even if the count stays
    b2 = _contacts([(1, 2), (3, 4)])
    assert ground_truth_label(b2, _contacts([(2, 3), (3, 4)]), 1) == 1
    assert ground_truth_label(b2, _contacts([(2, 3), (3, 4), (2, 4)]), 1) == 0


def test_expert_pushes_max_degree_object_away_from_neighbours() -> None:
    ids = (1, 2, 3)
    poses = np.zeros((3, 7))
    poses[:, :3] = [[0.60, 0.0, 0.74], [0.65, 0.0, 0.74], [0.70, 0.0, 0.74]]
    c = ObjectContacts(0, "base_link", np.array(ids), np.array([[1, 2], [2, 3]]), np.zeros(0, int), poses)

    class Obs:
        contacts = c

    prim, target, obj = ExpertPolicy(table_z=0.72).choose(Obs(), None, np.random.default_rng(0))
    assert obj == 2 and prim in ("push_left", "push_right")  # along x it has neighbours both ways
    np.testing.assert_allclose(target, poses[1, :3])
    lone = ObjectContacts(0, "base_link", np.array(ids), np.array([[1, 2]]), np.zeros(0, int), poses)

    class Obs2:
        contacts = lone

    prim, _, obj = ExpertPolicy(table_z=0.72).choose(Obs2(), None, np.random.default_rng(0))
    assert obj in (1, 2) and prim == ("pull_backward" if obj == 1 else "push_forward")
    seen = {RandomPolicy().choose(Obs(), None, np.random.default_rng(s))[0] for s in range(40)}
    assert len(seen) == 5


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--objects", "8-3"], "--objects"),
        (["--objects", "lots"], "--objects"),
        (["--policy", "telepathy"], "--policy"),
        (["--robot", "pr2"], "--robot"),
        (["--record-dir", "x", "--record", "y.mcap"], "not both"),
        (["--record", "out.txt"], "must end in .mcap or .bag"),
        (["--policy", "maxent"], "--weights"),
        (["--policy", "random", "--rrd", "o.txt", "--max-actions", "0"], ".rrd"),
    ],
)
def test_user_errors_exit_2_with_one_line(tmp_path: Path, args: list[str], match: str, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["drive-robot", "--objects", "1-1", *args])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and match in lines[0], res.stderr


def test_ros1_bag_with_no_motion_frames(tmp_path: Path) -> None:
    out = tmp_path / "ep.bag"
    res = runner.invoke(
        app,
        [
            "drive-robot",
            "--policy",
            "random",
            "--seed",
            "2",
            "--objects",
            "2-2",
            "--max-actions",
            "1",
            "--record",
            str(out),
            "--no-motion-frames",
            "--no-bumblebee",
        ],
    )
    assert res.exit_code == 0, res.output
    info = json.loads(runner.invoke(app, ["inspect", str(out), "--json"]).stdout)
    assert info["format"] == "ros1"
    counts = {t["name"]: t["count"] for t in info["topics"]}
    assert counts["/interseg/action"] == 1 and counts["/camera/rgb/image_raw"] == 2  # before, after
    assert "/bumblebee/left/image_rect_color" not in counts


def test_expert_episode_rerun_log(tmp_path: Path) -> None:
    out = tmp_path / "ep.rrd"
    res = runner.invoke(
        app,
        [
            "drive-robot",
            "--policy",
            "expert",
            "--seed",
            "3",
            "--objects",
            "3-3",
            "--max-actions",
            "1",
            "--no-motion-frames",
            "--rrd",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert out.exists() and out.stat().st_size > 10_000
