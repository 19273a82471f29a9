"""Perception speed at 640x480: plane + clusters + superpixels + graph, and per tracked frame.

Baseline, measured in the same process: the plain composition (scikit-image Felzenszwalb at
full resolution, DBSCAN on every above-plane point; full-resolution Farneback for tracking).
Ratios are ours / baseline (< 1 = faster). Goals: <= 100 ms static, <= 33 ms per tracked frame.
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from interseg_cli.perception import synthetic as sy
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.matching import match
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.tracking import track

REAL = Path(__file__).resolve().parent.parent.parent / "shared" / "real-rgbd" / "scene_00"
STAGES = ("cloud", "plane", "clusters", "superpixels", "graph", "total")


def _stage_medians(obs, cfg: PerceptionConfig, repeats: int, baseline: bool) -> dict[str, float]:
    runs = [perceive(obs, cfg, baseline=baseline).timings_ms for _ in range(repeats)]
    return {k: statistics.median(r[k] for r in runs) for k in STAGES}


_COLD_FRAME = """
import json, sys, time
t0 = time.perf_counter()
from pathlib import Path
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.realrgbd import load_rgbd_folder
t1 = time.perf_counter()
obs = load_rgbd_folder(Path(sys.argv[1]))
first = perceive(obs).timings_ms["total"]
second = perceive(obs).timings_ms["total"]
print(json.dumps({"import_ms": (t1 - t0) * 1e3, "first_ms": first, "second_ms": second}))
"""


def cold_start(frame: Path, repeats: int) -> list[dict]:
    """Rows for a fresh process: the first frame against the second (perception only), and a
    whole `interseg segment FRAME --json` call (interpreter start, imports, reading, perception,
    output) against a warm frame."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    runs = [
        json.loads(
            subprocess.run(
                [sys.executable, "-c", _COLD_FRAME, str(frame)],
                env=env,
                check=True,
                capture_output=True,
                text=True,
            ).stdout
        )
        for _ in range(repeats)
    ]
    first = statistics.median(r["first_ms"] for r in runs)
    second = statistics.median(r["second_ms"] for r in runs)
    imports = statistics.median(r["import_ms"] for r in runs)
    walls = []
    cli = "import sys; from interseg_cli.cli import main; sys.argv[0] = 'interseg'; sys.exit(main())"
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-c", cli, "segment", str(frame), "--json"],
            env=env,
            check=True,
            capture_output=True,
        )
        walls.append((time.perf_counter() - t0) * 1e3)
    wall = statistics.median(walls)
    return [
        {
            "metric": f"{frame.name}: first frame of a process (goal <= 2x warm)",
            "value": round(first, 2),
            "unit": "ms",
            "baseline": round(second, 2),
            "ratio": round(first / second, 3),
            "note": f"fresh process, median of {repeats}; baseline = its second frame; perception imports {imports:.0f} ms",
        },
        {
            "metric": f"{frame.name}: cold `interseg segment --json` (goal <= 500 ms)",
            "value": round(wall, 1),
            "unit": "ms",
            "baseline": round(second, 2),
            "ratio": round(wall / second, 3),
            "note": f"process start to exit, median of {repeats}; baseline = a warm frame",
        },
    ]


def run(quick: bool = False) -> dict:
    cfg = PerceptionConfig()
    repeats = 3 if quick else 9
    rows: list[dict] = []
    views = [("synthetic", sy.observation(sy.demo_boxes(), np.random.default_rng(0)))]
    if REAL.is_dir():
        from interseg_cli.perception.realrgbd import load_rgbd_folder

        views.append(("real scene_00", load_rgbd_folder(REAL)))
    try:  # a simulator view (MuJoCo, headless EGL) when the sim package is there
        os.environ.setdefault("MUJOCO_GL", "egl")
        from interseg_cli.robot.sim_robot import SimRobot

        with SimRobot(0, objects=(6, 6), noise=True) as robot:
            views.append(("sim 6 objects", robot.observe(bumblebee=False)))
    except Exception as err:  # noqa: BLE001 - the benchmark still runs on the other views
        print(f"bench_perception: no simulator view ({err})")
    for name, obs in views:
        perceive(obs, cfg)  # warm-up: imports, open3d/scipy initialisation
        perceive(obs, cfg, baseline=True)
        ours = _stage_medians(obs, cfg, repeats, baseline=False)
        base = _stage_medians(obs, cfg, max(2, repeats // 3), baseline=True)
        for k in STAGES:
            label = "static total (goal <= 100 ms)" if k == "total" else k
            rows.append(
                {
                    "metric": f"{name}: {label}",
                    "value": round(ours[k], 2),
                    "unit": "ms",
                    "baseline": round(base[k], 2),
                    "ratio": round(ours[k] / base[k], 3) if base[k] > 0 else None,
                    "note": f"median of {repeats}",
                }
            )
    if REAL.is_dir():
        rows += cold_start(REAL, 2 if quick else 5)
    # tracking: per frame, ours (flow at flow_scale) vs full-resolution Farneback
    n_frames = 4 if quick else 8
    obs0, frames = sy.push_sequence(n_frames)
    scene = perceive(obs0, cfg)
    rgbs, depths = [f.rgb for f in frames], [f.depth for f in frames]
    track(scene, rgbs[:1], cfg)  # warm-up
    per_ours, per_base = [], []
    for _ in range(2 if quick else 3):
        per_ours += track(scene, rgbs, cfg, depths=depths).timings_ms
        per_base += track(scene, rgbs, dataclasses.replace(cfg, flow_scale=1.0), depths=depths).timings_ms
    mo, mb = statistics.median(per_ours), statistics.median(per_base)
    rows.append(
        {
            "metric": "tracked frame (goal <= 33 ms)",
            "value": round(mo, 2),
            "unit": "ms",
            "baseline": round(mb, 2),
            "ratio": round(mo / mb, 3),
            "note": f"Farneback at flow_scale={cfg.flow_scale} vs 1.0, {len(scene.graphs)} graphs",
        }
    )
    pred = track(scene, rgbs, cfg, depths=depths)
    observed = perceive(frames[-1], cfg)
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        match(pred, observed, cfg)
        t.append((time.perf_counter() - t0) * 1e3)
    n_v = sum(len(g.vertices) for g in scene.graphs)
    rows.append(
        {
            "metric": "matching (once per action)",
            "value": round(statistics.median(t), 2),
            "unit": "ms",
            "baseline": None,
            "ratio": None,
            "note": f"{n_v} x {sum(len(g.vertices) for g in observed.graphs)} vertices",
        }
    )
    return {"title": "perception (640x480)", "rows": rows}


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=1))
