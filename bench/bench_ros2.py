"""Zenoh bridge latency: one VGA RGB-D view from the start of its publication (colour, 16UC1 depth,
camera info, TF, ground truth; CDR + rmw_zenoh attachment) to the Observation the online loop gets
from ``Ros2Robot.observe()``, over a Zenoh router on 127.0.0.1 in this process. Baseline: the
in-process simulator handing the loop an Observation (``SimRobot.observe()``, render + noise),
measured in the same process. Skipped (reported as an error row) without ``interseg[ros2]``."""

from __future__ import annotations

import os
import socket
import statistics
import threading
import time
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def run(quick: bool = False) -> dict[str, Any]:
    from interseg_cli.io import encode
    from interseg_cli.io.profile import load_profile
    from interseg_cli.robot.config import Ros2Config
    from interseg_cli.robot.ros2_node import ZenohNode, open_router
    from interseg_cli.robot.ros2_zenoh import Ros2Robot
    from interseg_cli.robot.sim_node import SimNode
    from interseg_cli.robot.sim_robot import SimRobot

    reps = 10 if quick else 40
    sim = SimRobot(21, objects=(6, 6))
    sim.observe()  # renderers made; excluded
    t_render = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        obs = sim.observe()
        t_render.append(time.perf_counter_ns() - t0)

    ep = _endpoint()
    router = open_router(ep)
    cfg = Ros2Config(connect=ep, observe_timeout_s=10.0)
    profile = load_profile()
    node = SimNode(sim, ZenohNode("interseg_sim", connect=ep), profile, cfg)
    node.tf_static_pub.publish(encode.tf_msg(node.ts, sim.transforms(True)))
    stop = threading.Event()

    def keep_publishing() -> None:  # until the robot has its first view
        while not stop.is_set():
            node.publish_view(obs)
            time.sleep(0.05)

    pump = threading.Thread(target=keep_publishing, daemon=True)
    pump.start()
    robot = Ros2Robot(cfg, profile)
    stop.set()
    pump.join()
    time.sleep(0.2)
    robot.observe()  # drain
    t_bridge, t_total, payload = [], [], 0
    try:
        for _ in range(reps):
            t0 = time.perf_counter_ns()
            view = sim.observe()
            t1 = time.perf_counter_ns()
            node.publish_view(view)
            got = robot.observe()
            t2 = time.perf_counter_ns()
            assert got.stamp_ns == view.stamp_ns and got.rgb.shape == (480, 640, 3)
            t_bridge.append(t2 - t1)
            t_total.append(t2 - t0)
        payload = sum(s.received for s in robot.subscriptions.values())
    finally:
        robot.close()
        node.close()
        sim.close()
        router.close()

    def med(xs: list[int]) -> float:
        return statistics.median(xs) / 1e6

    base = med(t_render)
    rows = [
        {
            "metric": "in-process SimRobot.observe() -> Observation",
            "value": base,
            "unit": "ms",
            "baseline": None,
            "ratio": None,
            "note": f"median of {reps}; VGA Xtion + Bumblebee render, noise",
        },
        {
            "metric": "zenoh: publish view -> Ros2Robot Observation",
            "value": med(t_bridge),
            "unit": "ms",
            "baseline": base,
            "ratio": med(t_bridge) / base,
            "note": "CDR + attachment, router on 127.0.0.1, decode, sync; ratio = bridge cost / in-process observe",
        },
        {
            "metric": "zenoh: render + publish -> Observation",
            "value": med(t_total),
            "unit": "ms",
            "baseline": base,
            "ratio": med(t_total) / base,
            "note": "what the loop waits for over Zenoh",
        },
        {
            "metric": "zenoh: bridge latency p90",
            "value": sorted(t_bridge)[int(0.9 * (reps - 1))] / 1e6,
            "unit": "ms",
            "baseline": None,
            "ratio": None,
            "note": f"{payload} samples received in all",
        },
    ]
    return {"title": "ROS 2 over Zenoh: frame latency", "rows": rows}
