"""``evaluate --config X --set ...`` runs what it records: the overrides reach the simulator of
the demonstrations and of every episode, the trained weights, and the study manifest's hash."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

os.environ.setdefault("MUJOCO_GL", "egl")

from interseg_cli.cli import app  # noqa: E402
from interseg_cli.jobs import study  # noqa: E402
from interseg_cli.jobs.pipeline import PipelineConfig, load_pipeline  # noqa: E402
from interseg_cli.robot.sim_robot import SimRobot  # noqa: E402


def test_sim_friction_reaches_the_physics():
    """The [sim] friction is the sliding friction of the object geoms, and it changes how the
    same scene settles."""
    slippery = load_pipeline(overrides=["sim.friction=0.3"])
    jobs = study.plan_jobs(
        ["static"],
        1,
        seed=0,
        objects=(3, 3),
        max_actions=1,
        weights=None,
        svm_weights=None,
        pipeline=slippery,
    )
    assert jobs[0].pipeline.sim.friction == 0.3
    poses = {}
    for name, cfg in (("default", PipelineConfig().sim), ("slippery", jobs[0].pipeline.sim)):
        with SimRobot(jobs[0].scene_seed, objects=(3, 3), config=cfg, noise=False) as robot:
            model = robot.scene.model
            objects = np.flatnonzero(robot.scene.geom_object)
            assert np.allclose(model.geom_friction[objects, 0], cfg.friction)
            poses[name] = np.asarray(robot.contacts().poses)
    assert not np.allclose(poses["default"], poses["slippery"])


@pytest.mark.slow
def test_evaluate_runs_and_records_the_overridden_config(tmp_path: Path):
    toml = tmp_path / "x.toml"
    toml.write_text("[online]\nalpha = 0.1\n")
    args = [
        "--episodes",
        "1",
        "--policies",
        "static,maxent",
        "--objects",
        "3-3",
        "--max-actions",
        "2",
        "--train-episodes",
        "3",
        "--jobs",
        "1",
    ]
    out = tmp_path / "study"
    res = CliRunner().invoke(
        app, ["evaluate", *args, "--out", str(out), "--config", str(toml), "--set", "sim.friction=0.3"]
    )
    assert res.exit_code == 0, res.output
    ran = load_pipeline(toml, ["sim.friction=0.3"])
    assert ran.online.alpha == 0.1 and ran.sim.friction == 0.3
    assert json.loads((out / "study.json").read_text())["pipeline_hash"] == ran.hash()
    # the training subprocesses ran under the same effective config ...
    assert load_pipeline(out / "train" / "pipeline.toml") == ran
    weights = json.loads((out / "train" / "weights_maxent.json").read_text())
    assert weights["config"]["pipeline_hash"] == ran.hash()
    assert weights["config"]["feature_config_hash"] == ran.feature_hash()
    from mcap.reader import make_reader

    demo = sorted((out / "train" / "demos").glob("*/*.mcap"))[0]
    with demo.open("rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert meta["interseg"]["pipeline_hash"] == ran.hash()
    # ... and their weights differ from those trained on the same scenes at the default friction
    default_me, _ = study.train_weights(
        tmp_path / "default",
        episodes=3,
        seed=0,
        objects=(3, 3),
        max_actions=2,
        pipeline=load_pipeline(toml),
        log=lambda s: None,
    )
    default_w = json.loads(default_me.read_text())
    assert not np.allclose(np.asarray(default_w["W"]), np.asarray(weights["W"]))
