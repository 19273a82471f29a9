"""Simulator speed: simulated seconds per wall second with recording at 10 Hz, render time per
frame, each against a baseline of physics alone measured in the same process."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def _physics_rate(robot, seconds: float) -> float:
    """Simulated seconds per wall second of bare mj_step on the robot's scene (hand pushing)."""
    import mujoco
    import numpy as np

    m, d = robot.scene.model, robot.scene.data
    n = int(seconds / m.opt.timestep)
    start = d.mocap_pos[robot.scene.hand_mocap].copy()
    target = np.array(robot.config.table_center) + [0, 0, 0.02]
    t0 = time.perf_counter()
    for i in range(n):
        d.mocap_pos[robot.scene.hand_mocap] = start + (target - start) * (i / n)
        mujoco.mj_step(m, d)
    return seconds / (time.perf_counter() - t0)


def run(quick: bool = False) -> dict:
    import numpy as np

    from interseg_cli.io.writer import RecordingWriter
    from interseg_cli.robot.recording import RecordingRobot
    from interseg_cli.robot.sim_robot import SimRobot
    from interseg_cli.robot.demonstration import make_policy, run_demo_episode

    n_obj = (6, 6)
    rows = []
    # baseline: physics alone on a fresh 6-object scene
    base_robot = SimRobot(21, objects=n_obj, noise=True)
    phys = _physics_rate(base_robot, 1.0 if quick else 3.0)
    # render times, reused renderers (first call creates them and is excluded)
    base_robot.observe()
    reps = 3 if quick else 10
    cams = base_robot.cameras()
    t0 = time.perf_counter()
    for _ in range(reps):
        cams.render_xtion(base_robot.scene.data, None)
    xtion_ideal = (time.perf_counter() - t0) / reps
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(reps):
        cams.render_xtion(base_robot.scene.data, rng)
    xtion_noisy = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        cams.render_bumblebee(base_robot.scene.data)
    bb = (time.perf_counter() - t0) / reps
    base_robot.close()
    phys_frame = 0.1 / phys  # wall seconds of physics per 10 Hz frame interval
    # full loop: expert episode recorded at 10 Hz (frames, TF, ground truth, mcap zstd)
    robot = SimRobot(22, objects=n_obj, noise=True)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        writer = RecordingWriter(path)
        rec = RecordingRobot(robot, writer)
        t0 = time.perf_counter()
        rep = run_demo_episode(robot, make_policy("expert", robot.config.table_center[2]),
                               max_actions=2 if quick else 5, rng=np.random.default_rng(0), episode=0,
                               recorder=rec)
        writer.close()
        wall = time.perf_counter() - t0
        size = path.stat().st_size
    sim_s = robot.scene.data.time
    robot.close()
    frames = sum(a["frames"] for a in rep["actions"]) + 1
    loop_rate = sim_s / wall
    rows += [
        {"metric": "physics alone (6 objects + hand)", "value": phys, "unit": "sim s / wall s",
         "baseline": None, "ratio": None, "note": "baseline"},
        {"metric": "recorded episode at 10 Hz (expert)", "value": loop_rate, "unit": "sim s / wall s",
         "baseline": phys, "ratio": loop_rate / phys,
         "note": f"{len(rep['actions'])} actions, {frames} frames, {sim_s:.1f} sim s; goal >= 5x real time"},
        {"metric": "Xtion rgb+depth+seg render (ideal depth)", "value": 1000 * xtion_ideal, "unit": "ms/frame",
         "baseline": 1000 * phys_frame, "ratio": xtion_ideal / phys_frame, "note": "baseline: physics of one 0.1 s frame"},
        {"metric": "Xtion rgb+depth+seg + noise model", "value": 1000 * xtion_noisy, "unit": "ms/frame",
         "baseline": 1000 * xtion_ideal, "ratio": xtion_noisy / xtion_ideal, "note": "baseline: ideal depth render"},
        {"metric": "Bumblebee2 1024x768 render", "value": 1000 * bb, "unit": "ms/frame",
         "baseline": 1000 * phys_frame, "ratio": bb / phys_frame, "note": "baseline: physics of one 0.1 s frame"},
        {"metric": "recording size", "value": size / max(frames, 1) / 1e3, "unit": "kB/frame",
         "baseline": 640 * 480 * 5 / 1e3, "ratio": size / max(frames, 1) / (640 * 480 * 5),
         "note": "baseline: raw rgb8 + 16UC1 bytes"},
    ]
    return {"title": "Simulator (MuJoCo, EGL): speed with recording, render time per frame", "rows": rows}


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
