"""Cost of the Rerun log and the PNG overlays per 640x480 view.

Baselines measured in the same process: writing the same colour and depth arrays raw with
``numpy.save`` (the I/O floor of "just keep the pixels"), and a lossless log (raw RGB, every
point) for the default compressed one.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from interseg_cli.io.types import Observation
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.synthetic import demo_boxes, observation
from interseg_cli.perception.types import PerceivedScene
from interseg_cli.viz.plots import save_graph_overlay, save_segmentation_overlay
from interseg_cli.viz.rerun_log import RerunLog
from interseg_cli.viz.rrd import verify_rrd


def _median_s(fn: Callable[[], None], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run(quick: bool = False) -> dict:
    frames = 3 if quick else 10
    repeats = 3 if quick else 5
    obs = observation(demo_boxes(), np.random.default_rng(0))
    scene = perceive(obs)
    with tempfile.TemporaryDirectory(prefix="bench_viz_") as d:
        return _run(Path(d), obs, scene, frames, repeats)


def _run(tmp: Path, obs: Observation, scene: PerceivedScene, frames: int, repeats: int) -> dict:
    dyn = [np.arange(len(g.edges)) % 3 == 0 for g in scene.graphs]

    def log_run(name: str, **kw: object) -> Callable[[], None]:
        def go() -> None:
            with RerunLog(tmp / f"{name}.rrd", recording_id="bench", **kw) as log:  # type: ignore[arg-type]
                for f in range(frames):
                    log.set_step(f)
                    log.log_observation(obs, frame=f)
                    log.log_scene(scene, dynamic_edges=dyn)
                    log.log_segmentation("hypotheses", scene.cluster_labels)

        return go

    def raw_dump() -> None:
        for f in range(frames):
            np.save(tmp / f"rgb_{f}.npy", obs.rgb)
            np.save(tmp / f"depth_{f}.npy", obs.depth)

    t_raw = _median_s(raw_dump, repeats) / frames
    raw_bytes = sum((tmp / f"{k}_0.npy").stat().st_size for k in ("rgb", "depth"))
    t_default = _median_s(log_run("default"), repeats) / frames
    t_lossless = _median_s(log_run("lossless", jpeg_quality=None, points_stride=1), repeats) / frames
    size_default = (tmp / "default.rrd").stat().st_size / frames
    size_lossless = (tmp / "lossless.rrd").stat().st_size / frames
    t_verify = _median_s(lambda: verify_rrd(tmp / "default.rrd"), repeats)
    t_graph = _median_s(lambda: save_graph_overlay(tmp / "g.png", scene, dyn), repeats)
    t_seg = _median_s(
        lambda: save_segmentation_overlay(tmp / "s.png", obs.rgb, scene.cluster_labels, "t"), repeats
    )
    t_png = _median_s(lambda: cv2.imwrite(str(tmp / "plain.png"), obs.rgb), repeats)
    ms = 1e3
    rows = [
        {
            "metric": "rrd log per view (default: jpeg 90, points stride 4)",
            "value": t_default * ms,
            "unit": "ms",
            "baseline": t_raw * ms,
            "ratio": t_default / t_raw,
            "note": "observation + scene + hypotheses; baseline np.save of rgb+depth",
        },
        {
            "metric": "rrd log per view (lossless, every point)",
            "value": t_lossless * ms,
            "unit": "ms",
            "baseline": t_default * ms,
            "ratio": t_lossless / t_default,
            "note": "baseline: default settings",
        },
        {
            "metric": "rrd bytes per view (default)",
            "value": size_default / 1e3,
            "unit": "kB",
            "baseline": raw_bytes / 1e3,
            "ratio": size_default / raw_bytes,
            "note": "baseline: raw rgb+depth .npy",
        },
        {
            "metric": "rrd bytes per view (lossless)",
            "value": size_lossless / 1e3,
            "unit": "kB",
            "baseline": size_default / 1e3,
            "ratio": size_lossless / size_default,
            "note": "baseline: default settings",
        },
        {
            "metric": f"rerun rrd verify ({frames} views)",
            "value": t_verify * ms,
            "unit": "ms",
            "baseline": None,
            "ratio": None,
            "note": "subprocess of the wheel's rerun CLI",
        },
        {
            "metric": "graph overlay PNG",
            "value": t_graph * ms,
            "unit": "ms",
            "baseline": t_png * ms,
            "ratio": t_graph / t_png,
            "note": "baseline: cv2.imwrite of the bare image",
        },
        {
            "metric": "segmentation overlay PNG",
            "value": t_seg * ms,
            "unit": "ms",
            "baseline": t_png * ms,
            "ratio": t_seg / t_png,
            "note": "baseline: cv2.imwrite of the bare image",
        },
    ]
    return {"title": "viz: Rerun log and PNG overlays (640x480)", "rows": rows}


if __name__ == "__main__":
    for r in run(quick=True)["rows"]:
        print(r)
