"""Simulator speed: the per-frame cost split by part, recorded and unrecorded episodes in
simulated seconds per wall second, and physics-only rollouts of one primitive.

Every ratio is against a baseline measured in this process (physics alone, or the ideal-depth
render), because these machines are noisy. The GL renderer that ran is reported (llvmpipe =
software rendering; a GPU's name when ``MUJOCO_GL=egl`` finds hardware EGL).
"""

from __future__ import annotations

import os
import statistics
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


def _ms(fn, reps: int) -> float:
    """Median wall milliseconds of ``fn()`` over ``reps`` calls (after one warm-up call)."""
    fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def _episode(
    seed: int,
    *,
    record: bool,
    motion_frames_max: int,
    max_actions: int,
    bumblebee: bool = True,
    frame_instances: bool = True,
) -> dict:
    """One expert episode at 10 Hz; returns sim seconds, wall seconds, frames and bytes."""
    from dataclasses import replace

    import numpy as np

    from interseg_cli.io.writer import RecordingWriter
    from interseg_cli.robot.demonstration import make_policy, run_demo_episode
    from interseg_cli.robot.recording import RecordingRobot
    from interseg_cli.robot.sim_robot import SimRobot
    from interseg_cli.sim.config import SimConfig

    cfg = replace(SimConfig(), motion_frames_max=motion_frames_max)
    robot = SimRobot(seed, objects=(6, 6), noise=True, config=cfg, bumblebee=bumblebee)
    if not frame_instances:  # the online loop's consumer: tracking frames without ground truth
        plain = robot.execute

        def execute(primitive, target, **kw):  # noqa: ANN001, ANN202
            return plain(primitive, target, frame_instances=False, **kw)

        robot.execute = execute  # type: ignore[method-assign]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        writer = RecordingWriter(path) if record else None
        rec = RecordingRobot(robot, writer) if writer else None
        t0 = time.perf_counter()
        rep = run_demo_episode(
            robot,
            make_policy("expert", robot.config.table_center[2]),
            max_actions=max_actions,
            rng=np.random.default_rng(0),
            episode=0,
            recorder=rec,
        )
        if writer:
            writer.close()
        wall = time.perf_counter() - t0
        size = path.stat().st_size if record else 0
    sim_s = robot.scene.data.time
    robot.close()
    frames = sum(a["frames"] for a in rep["actions"]) + 1
    return {"sim_s": sim_s, "wall_s": wall, "frames": frames, "bytes": size, "actions": len(rep["actions"])}


def _rollouts(quick: bool) -> dict:
    """Median wall ms of one physics-only primitive (fast and exact) over candidate actions at
    the vertices' objects of a few scenes, the simulated seconds they cover, and (a second pass
    over the fast ones, ``mj_step`` timed) the share of a rollout spent inside ``mj_step``."""
    import mujoco
    import numpy as np

    from interseg_cli.io.types import PRIMITIVES
    from interseg_cli.robot.sim_robot import SimRobot

    out: dict[str, list[float]] = {"fast": [], "exact": [], "fast_sim": [], "exact_sim": []}
    agree = total = 0
    stepping = wall = 0.0
    for seed in range(2 if quick else 4):
        robot = SimRobot(300 + seed, objects=(5, 7), bumblebee=False)
        ids = robot.object_ids()
        candidates = [
            (p, robot.scene.data.xpos[robot.scene.body_ids[k]].copy())
            for k in ids[: 2 if quick else 3]
            for p in PRIMITIVES
        ]
        for p, target in candidates:
            res = {}
            for mode in ("fast", "exact"):
                t0 = time.perf_counter()
                r = robot.rollout(p, target, exact=mode == "exact")
                out[mode].append((time.perf_counter() - t0) * 1e3)
                out[f"{mode}_sim"].append(r.sim_seconds)
                res[mode] = r
            total += 1
            agree += int(
                res["fast"].success == res["exact"].success
                and np.array_equal(res["fast"].pairs_after, res["exact"].pairs_after)
            )
        step = mujoco.mj_step
        timer = [0.0]

        def timed(m, d, nstep=1, _step=step, _t=timer):  # noqa: ANN001, ANN202
            t = time.perf_counter()
            _step(m, d, nstep)
            _t[0] += time.perf_counter() - t

        mujoco.mj_step = timed
        try:
            t0 = time.perf_counter()
            for p, target in candidates:
                robot.rollout(p, target)
            wall += time.perf_counter() - t0
        finally:
            mujoco.mj_step = step
        stepping += timer[0]
        robot.close()
    return (
        {k: statistics.median(v) for k, v in out.items()}
        | {"agree": agree, "total": total}
        | {"step_share": stepping / wall}
    )


def _camera_setup(quick: bool) -> dict:
    """Median wall ms from a robot's model to its first Xtion and Bumblebee2 images, two ways
    alternately in this process: :class:`~interseg_cli.sim.sensors.Cameras` (an MjrContext on
    the thread's shared GL context) and a pair of ``mujoco.Renderer`` (a GL context each, how
    the cameras were made before), which is the baseline."""
    import mujoco

    from interseg_cli.robot.sim_robot import SimRobot
    from interseg_cli.sim.sensors import Cameras

    robot = SimRobot(23, objects=(6, 6), noise=False)
    m, d, cfg = robot.scene.model, robot.scene.data, robot.config
    (w, h), (bw, bh) = cfg.xtion_size, cfg.bumblebee_size
    Cameras(m, cfg, robot.scene.geom_object).close()  # the process's context exists from here on
    shared: list[float] = []
    own: list[float] = []
    for _ in range(2 if quick else 4):
        t0 = time.perf_counter()
        cams = Cameras(m, cfg, robot.scene.geom_object)
        cams.render_xtion(d, None)
        cams.render_bumblebee(d)
        shared.append((time.perf_counter() - t0) * 1e3)
        cams.close()
        t0 = time.perf_counter()
        pair = [mujoco.Renderer(m, h, w), mujoco.Renderer(m, bh, bw)]
        for r, cam in zip(pair, ("xtion", "bumblebee")):
            r.update_scene(d, cam)
            r.render()
        own.append((time.perf_counter() - t0) * 1e3)
        for r in pair:
            r.close()
    robot.close()
    return {"shared": statistics.median(shared), "own": statistics.median(own), "n": len(shared)}


def run(quick: bool = False) -> dict:
    import numpy as np

    from interseg_cli.online.config import OnlineConfig
    from interseg_cli.robot.sim_robot import SimRobot
    from interseg_cli.sim.sensors import depth_noise

    rows = []
    # baseline: physics alone on a fresh 6-object scene
    base_robot = SimRobot(21, objects=(6, 6), noise=True)
    phys = _physics_rate(base_robot, 1.0 if quick else 3.0)
    phys_frame_ms = 100.0 / phys  # wall ms of physics per 10 Hz frame interval
    reps = 3 if quick else 10
    cams = base_robot.cameras()
    renderer = cams.gl_renderer()
    d = base_robot.scene.data
    colour = _ms(lambda: cams.render_xtion(d, None, instances=False), reps)
    with_seg = _ms(lambda: cams.render_xtion(d, None, instances=True), reps)
    raw = cams.render_xtion(d, None, instances=False).depth
    raw = np.where(np.isfinite(raw), raw, np.float32(0))
    rng = np.random.default_rng(0)
    K = cams._K  # noqa: SLF001 - the camera's own intrinsics
    noise = _ms(lambda: depth_noise(raw, K, base_robot.config, rng), reps)
    bb = _ms(lambda: cams.render_bumblebee(d), reps)
    base_robot.close()
    setup = _camera_setup(quick)
    track_frames = OnlineConfig().max_track_frames
    n_act = 2 if quick else 5
    full = _episode(22, record=True, motion_frames_max=0, max_actions=n_act)
    needed = _episode(22, record=True, motion_frames_max=track_frames, max_actions=n_act)
    online = _episode(
        22,
        record=False,
        motion_frames_max=track_frames,
        max_actions=n_act,
        bumblebee=False,
        frame_instances=False,
    )
    roll = _rollouts(quick)
    rate = lambda e: e["sim_s"] / e["wall_s"]  # noqa: E731
    per_frame = lambda e: 1000 * e["wall_s"] / max(e["frames"], 1)  # noqa: E731
    rows += [
        {
            "metric": "GL renderer",
            "value": None,
            "unit": "",
            "baseline": None,
            "ratio": None,
            "note": renderer,
        },
        {
            "metric": "physics alone (6 objects + hand)",
            "value": phys,
            "unit": "sim s / wall s",
            "baseline": None,
            "ratio": None,
            "note": "baseline",
        },
        {
            "metric": "part: physics of one 0.1 s frame",
            "value": phys_frame_ms,
            "unit": "ms/frame",
            "baseline": phys_frame_ms,
            "ratio": 1.0,
            "note": "baseline of the parts below",
        },
        {
            "metric": "part: Xtion colour + depth (one pass)",
            "value": colour,
            "unit": "ms/frame",
            "baseline": phys_frame_ms,
            "ratio": colour / phys_frame_ms,
            "note": "ideal depth",
        },
        {
            "metric": "part: Xtion instance ids (segmentation pass)",
            "value": with_seg - colour,
            "unit": "ms/frame",
            "baseline": phys_frame_ms,
            "ratio": (with_seg - colour) / phys_frame_ms,
            "note": "settled views and recorded frames only",
        },
        {
            "metric": "part: depth noise model",
            "value": noise,
            "unit": "ms/frame",
            "baseline": phys_frame_ms,
            "ratio": noise / phys_frame_ms,
            "note": "of which ~3.5 ms are the two (480, 640) random draws a frame",
        },
        {
            "metric": "part: Bumblebee2 1024x768 render",
            "value": bb,
            "unit": "ms/frame",
            "baseline": phys_frame_ms,
            "ratio": bb / phys_frame_ms,
            "note": "settled views only",
        },
        {
            "metric": "cameras of a new robot to their first Xtion + Bumblebee2 images",
            "value": setup["shared"],
            "unit": "ms",
            "baseline": setup["own"],
            "ratio": setup["shared"] / setup["own"],
            "note": f"one MjrContext on the thread's shared GL context; baseline: two mujoco.Renderer "
            f"(a GL context each, the previous path), alternately, median of {setup['n']}",
        },
        {
            "metric": "recorded episode, every 10 Hz frame",
            "value": rate(full),
            "unit": "sim s / wall s",
            "baseline": phys,
            "ratio": rate(full) / phys,
            "note": f"{full['actions']} actions, {full['frames']} frames, {full['sim_s']:.1f} sim s, "
            f"{per_frame(full):.0f} ms/frame",
        },
        {
            "metric": f"recorded episode, {track_frames} motion frames per primitive",
            "value": rate(needed),
            "unit": "sim s / wall s",
            "baseline": phys,
            "ratio": rate(needed) / phys,
            "note": f"what tracking uses (online.max_track_frames); {needed['frames']} frames, "
            f"noise on, Bumblebee on settled views; goal >= 5x real time",
        },
        {
            "metric": "unrecorded online-loop episode (evaluate's consumer)",
            "value": rate(online),
            "unit": "sim s / wall s",
            "baseline": phys,
            "ratio": rate(online) / phys,
            "note": f"{track_frames} frames per primitive without instances, no Bumblebee",
        },
        {
            "metric": "recording size",
            "value": full["bytes"] / max(full["frames"], 1) / 1e3,
            "unit": "kB/frame",
            "baseline": 640 * 480 * 5 / 1e3,
            "ratio": full["bytes"] / max(full["frames"], 1) / (640 * 480 * 5),
            "note": "baseline: raw rgb8 + 16UC1 bytes",
        },
        {
            "metric": "physics-only rollout of one primitive (fast)",
            "value": roll["fast"],
            "unit": "ms",
            "baseline": 1000 * roll["fast_sim"] / phys,
            "ratio": roll["fast"] / (1000 * roll["fast_sim"] / phys),
            "note": f"median over {roll['total']} candidates, {roll['fast_sim']:.2f} sim s each; "
            f"baseline: bare physics of that sim time; goal <= 50 ms",
        },
        {
            "metric": "physics-only rollout (fast): share of its wall time inside mj_step",
            "value": roll["step_share"],
            "unit": "fraction",
            "baseline": None,
            "ratio": None,
            "note": "the rest is the Python around it (hand moves, guard, ground truth); above the "
            "bare-physics baseline, the rollout's own contacts (pushes, grasps) cost the difference",
        },
        {
            "metric": "physics-only rollout of one primitive (exact)",
            "value": roll["exact"],
            "unit": "ms",
            "baseline": roll["fast"],
            "ratio": roll["exact"] / roll["fast"],
            "note": f"{roll['exact_sim']:.2f} sim s; fast and exact agree on success and touching "
            f"pairs in {roll['agree']}/{roll['total']}",
        },
    ]
    return {
        "title": "Simulator (MuJoCo): cost per frame by part, episodes, rollouts",
        "rows": rows,
        "renderer": renderer,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
