"""Two processes over Zenoh on 127.0.0.1: ``interseg sim-node`` (also the Zenoh router) and
``interseg drive-robot --robot ros2``. The episode makes the same decisions as the in-process
simulator run of the same seed, and its recording replays with parity."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from online_boxes import box_weights

pytestmark = pytest.mark.slow
pytest.importorskip("zenoh")

REPO = Path(__file__).resolve().parents[2]
SEED, OBJECTS, ACTIONS = 3, "4-6", 3


def interseg(*args: str, **kw) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-m", "interseg_cli.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        **kw,
    )


def strip_timings(x):
    """``x`` without its wall-clock timings (keys ending in ``_ms``)."""
    if isinstance(x, dict):
        return {k: strip_timings(v) for k, v in x.items() if not k.endswith("_ms")}
    if isinstance(x, list):
        return [strip_timings(v) for v in x]
    return x


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(weights, live-over-zenoh report, recording, in-process report) of one maxent-fg episode."""
    d = tmp_path_factory.mktemp("ros2")
    w = box_weights(0).save(d / "w.json")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        ep = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    node = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "interseg_cli.cli",
            "sim-node",
            "--seed",
            str(SEED),
            "--objects",
            OBJECTS,
            "--router",
            ep,
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        common = [
            "--policy",
            "maxent",
            "--weights",
            str(w),
            "--seed",
            str(SEED),
            "--max-actions",
            str(ACTIONS),
        ]
        live = interseg(
            "drive-robot",
            "--robot",
            "ros2",
            "--zenoh-connect",
            ep,
            *common,
            "--record",
            str(d / "ros2.mcap"),
            "--report",
            str(d / "ros2.json"),
        )
    finally:
        node.send_signal(signal.SIGTERM)
        out, err = node.communicate(timeout=60)
    assert live.returncode == 0, live.stderr
    assert node.returncode == 0, err
    assert "served" in out
    sim = interseg(
        "drive-robot", "--robot", "sim", "--objects", OBJECTS, *common, "--report", str(d / "sim.json")
    )
    assert sim.returncode == 0, sim.stderr
    return (
        w,
        json.loads((d / "ros2.json").read_text()),
        d / "ros2.mcap",
        json.loads((d / "sim.json").read_text()),
    )


def test_the_episode_over_zenoh_decides_as_the_in_process_simulator(runs) -> None:
    _, live, _, sim = runs
    a, b = live["episodes"][0], sim["episodes"][0]
    assert a["actions"] and a["actions"] == b["actions"]  # primitive, target, object, success, label
    assert a["stopped_because"] == b["stopped_because"] and a["outcome"] == b["outcome"]
    assert strip_timings(a["steps"]) == strip_timings(b["steps"])  # the whole loop state, step by step
    assert a["segmentation"] == b["segmentation"]  # scored against the simulator's ground truth
    assert live["robot"] == "ros2" and live["summary"]["actions"] == len(a["actions"])


def test_the_zenoh_recording_replays_with_parity(runs, tmp_path) -> None:
    from interseg_cli.seeds import derive_seed

    w, live, rec, _ = runs
    out = tmp_path / "replay.json"
    res = interseg(
        "replay-online",
        str(rec),
        "--weights",
        str(w),
        "--seed",
        str(derive_seed(SEED, 0)),
        "--report",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    rep = json.loads(out.read_text())
    assert rep["parity"]["equal"], rep["parity"]
    steps = live["episodes"][0]["steps"]
    assert [s["chosen"] for s in rep["steps"]] == [s["chosen"] for s in steps]
    assert rep["parity"]["max_probability_difference"] < 1e-9
