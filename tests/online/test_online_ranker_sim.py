"""The candidate ranker end to end in the simulator: `demonstrate` writes it beside the weights,
`drive-robot --policy ranker` acts with it in the candidate space, and the counterfactual
diagnostic judges the very choices the loop made (driver and ranker-greedy agree state by state)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from interseg_cli.learning.ranker import load_ranker

pytestmark = pytest.mark.slow


def test_ranker_from_demonstrations_drives_and_is_judged_at_its_own_states(tmp_path: Path) -> None:
    from interseg_cli.cli import app

    os.environ.setdefault("MUJOCO_GL", "egl")
    runner = CliRunner()
    demo = tmp_path / "demo"
    res = runner.invoke(
        app,
        ["demonstrate", "--out", str(demo), "--rounds", "1", "--episodes", "3", "--objects", "4-5"]
        + ["--max-actions", "3", "--lambda", "1", "--seed", "2", "--jobs", "2"],
    )
    assert res.exit_code == 0, res.output
    ranker_path = demo / "ranker_candidates.json"
    assert f"ranker -> {ranker_path}" in res.output
    ranker = load_ranker(ranker_path)
    assert ranker.training["states"] >= 2 and ranker.training["dagger_round"] == 0
    assert json.loads(ranker_path.read_text())["models"] == ranker.models

    report = tmp_path / "drive.json"
    res = runner.invoke(
        app,
        ["drive-robot", "--policy", "ranker", "--weights", str(ranker_path), "--episodes", "1"]
        + [
            "--max-actions",
            "2",
            "--seed",
            "4",
            "--objects",
            "4-4",
            "--report",
            str(report),
            "--no-bumblebee",
        ],
    )
    assert res.exit_code == 0, res.output
    episode = json.loads(report.read_text())["episodes"][0]
    assert episode["policy"] == "ranker"
    steps = episode["steps"]
    # the ranker acts in the candidate space (drive-robot's default space is the paper's)
    assert steps and all(s["candidates"]["count"] > s["candidates"]["locations"] >= 1 for s in steps)

    # the online update adapts a linear residual on the ranker's score, carried across episodes
    adapted, report2 = tmp_path / "adapted.json", tmp_path / "drive2.json"
    res = runner.invoke(
        app,
        ["drive-robot", "--policy", "ranker", "--weights", str(ranker_path), "--adapt", "--episodes", "2"]
        + ["--max-actions", "2", "--seed", "4", "--objects", "4-4", "--no-bumblebee", "--carry-weights"]
        + ["--weights-out", str(adapted), "--report", str(report2), "--set", "online.estimator=outcome"],
    )
    assert res.exit_code == 0, res.output
    episodes = json.loads(report2.read_text())["episodes"]
    assert [e["policy"] for e in episodes] == ["ranker-fg", "ranker-fg"]
    # same scene and seed as above: the first decision is the offline ranker's own
    assert episodes[0]["steps"][0]["executed"] == steps[0]["executed"]
    session = json.loads(adapted.read_text())
    n_updates = sum(len(e["steps"]) for e in episodes)
    assert session["learner"] == "residual" and session["session"]["episodes"] == [0, 1]
    assert len(session["session"]["trajectory"]) == n_updates > 0
    assert session["session"]["estimator"] == "outcome"
    assert len(session["session"]["estimator_state"]["critic"]) == n_updates
    assert not any(any(r) for r in session["session"]["offline"]["W"])  # the residual starts at 0

    cf = tmp_path / "cf"
    res = runner.invoke(
        app,
        ["evaluate", "--counterfactual", "--episodes", "2", "--drivers", "ranker-cand", "--objects", "4-5"]
        + ["--max-actions", "3", "--seed", "5", "--candidate-ranker", str(ranker_path), "--out", str(cf)],
    )
    assert res.exit_code == 0, res.output
    judged = json.loads((cf / "counterfactual.json").read_text())["drivers"]["ranker-cand"]["policies"]
    assert judged["driver"]["states"] == judged["ranker-greedy"]["states"] > 0
    assert judged["driver"]["good_share"] == pytest.approx(judged["ranker-greedy"]["good_share"])
    assert judged["driver"]["touching_share"] == pytest.approx(judged["ranker-greedy"]["touching_share"])
