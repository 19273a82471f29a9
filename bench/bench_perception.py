"""Perception speed at 640x480: every rule of static perception, a cold `interseg segment`, and
per tracked frame.

Static perception: the per-rule split (``pipeline.STAGES``) of a warm frame on a synthetic view,
the five real RGB-D frames of ../shared/real-rgbd (mean over the frames of each one's median) and
a simulator view. Baseline, measured in the same process: the plain composition (scikit-image
Felzenszwalb at full resolution, DBSCAN on every above-plane point, none of the real-frame rules;
full-resolution Farneback for tracking). Ratios are ours / baseline (< 1 = faster).

Cold start: fresh processes with byte code cached; the first frame against the second, and a
whole `interseg segment FRAME --json` (interpreter, imports, reading, perception, output) split
into interpreter start, the imports of the segment path, pydantic (when typer loads it to coerce
the options; not where every value converts without it) and the rest, against a warm `segment` of the frame in-process.
Goals: <= 50 ms warm perception of a real frame, <= 2x warm for a process's first frame,
<= 500 ms cold `segment`, <= 33 ms per tracked frame.
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from interseg_cli.perception import synthetic as sy
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.matching import match
from interseg_cli.perception.pipeline import STAGES, perceive
from interseg_cli.perception.tracking import track

REAL_ROOT = Path(__file__).resolve().parent.parent.parent / "shared" / "real-rgbd"
REAL = REAL_ROOT / "scene_00"
GOAL_MS = {"real frames": 50.0}  # warm static total; others: the simulator-era 100 ms


def _stage_medians(views: list, cfg: PerceptionConfig, repeats: int, baseline: bool) -> dict[str, float]:
    """Per stage: the mean over ``views`` of each view's median over ``repeats`` warm runs."""
    per_view = []
    for obs in views:
        runs = [perceive(obs, cfg, baseline=baseline).timings_ms for _ in range(repeats)]
        per_view.append({k: statistics.median(r[k] for r in runs) for k in STAGES})
    return {k: statistics.mean(v[k] for v in per_view) for k in STAGES}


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

# prefix of a command line: reports on stderr at exit whether pydantic was imported
_LOADS_PYDANTIC = "import atexit, sys; atexit.register(lambda: print('pydantic loaded:', 'pydantic' in sys.modules, file=sys.stderr)); "

# the modules `interseg segment` imports before it reads a frame
_SEGMENT_IMPORTS = "import interseg_cli.cli, interseg_cli.commands.segment, interseg_cli.jobs.segment"


def _wall_ms(argv: list[str], env: dict[str, str], repeats: int) -> float:
    """Median wall time of ``repeats`` runs of a command (ms)."""
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(argv, env=env, check=True, capture_output=True)
        walls.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(walls)


def warm_segment_ms(frame: Path, repeats: int) -> float:
    """Median time of `segment` of one frame in a warm process (read, perceive, JSON summary)."""
    from interseg_cli.jobs import segment as job
    from interseg_cli.jobs.pipeline import load_pipeline

    pipe = load_pipeline(None)
    source = job.FrameSource([frame], pipeline=pipe)
    list(job.segment_frames(source, pipe.perception))  # warm-up
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        list(job.segment_frames(source, pipe.perception))
        t.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(t)


def cold_start(frame: Path, repeats: int) -> list[dict]:
    """Rows for fresh processes: the first frame against the second (perception only), and a
    whole `interseg segment FRAME --json` call against a warm `segment` of the frame, with its
    split (interpreter start, imports of the segment path, the rest)."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    # as an installed package starts: byte code cached (in a scratch prefix, filled by the first,
    # untimed call), even where PYTHONDONTWRITEBYTECODE is set (then every start compiles the
    # package's ~50 modules: ~50 ms more)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    with tempfile.TemporaryDirectory(prefix="interseg-bench-pycache-") as cache:
        env["PYTHONPYCACHEPREFIX"] = cache
        cli = "import sys; from interseg_cli.cli import main; sys.argv[0] = 'interseg'; sys.exit(main())"
        subprocess.run(
            [sys.executable, "-c", cli, "segment", str(frame), "--json"],
            env=env,
            check=True,
            capture_output=True,
        )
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
        wall = _wall_ms([sys.executable, "-c", cli, "segment", str(frame), "--json"], env, repeats)
        start = _wall_ms([sys.executable, "-c", "pass"], env, repeats)
        # as `segment` imports them: OpenBLAS without threads (interseg_cli.cli.ONE_BLAS_THREAD)
        seg_env = dict(env, OPENBLAS_NUM_THREADS="1", PYDANTIC_DISABLE_PLUGINS="__all__")
        imported = _wall_ms([sys.executable, "-c", _SEGMENT_IMPORTS], seg_env, repeats)
        # typer coerces options through pydantic TypeAdapters, unless every value converts
        # without (cli._plain_coercion): what the call loaded decides whether pydantic is a part
        loaded = subprocess.run(
            [sys.executable, "-c", _LOADS_PYDANTIC + cli, "segment", str(frame), "--json"],
            env=env,
            capture_output=True,
            text=True,
        ).stderr
        pydantic_loaded = "pydantic loaded: True" in loaded
        coercion = imported
        if pydantic_loaded:
            coercion = _wall_ms(
                [sys.executable, "-c", _SEGMENT_IMPORTS + ", typer._adapters"], seg_env, repeats
            )
    n_warm = max(3, repeats)
    warm = warm_segment_ms(frame, n_warm)
    note = f"median of {repeats}"
    row = lambda metric, value, base, note: {  # noqa: E731
        "metric": f"{frame.name}: {metric}",
        "value": round(value, 1),
        "unit": "ms",
        "baseline": None if base is None else round(base, 2),
        "ratio": None if not base else round(value / base, 3),
        "note": note,
    }
    return [
        row(
            "first frame of a process (goal <= 2x warm)",
            first,
            second,
            f"fresh process, {note}; baseline = its second frame; perception imports {imports:.0f} ms",
        ),
        row(
            "warm `segment` of the frame, in-process",
            warm,
            None,
            f"read + perceive + summary, median of {n_warm}",
        ),
        row(
            "cold `interseg segment --json` (goal <= 500 ms)",
            wall,
            warm,
            f"process start to exit, byte code cached, {note}; baseline = warm",
        ),
        row("cold split: interpreter start", start, wall, "python -c pass; ratio = share of the cold call"),
        row(
            "cold split: imports of the segment path",
            imported - start,
            wall,
            "cli, command, job, perception, numpy, OpenCV, typer",
        ),
        row(
            "cold split: pydantic (typer's option coercion)",
            max(coercion - imported, 0.0),
            wall,
            "import typer._adapters after the segment path; a dependency's cost"
            if pydantic_loaded
            else "not loaded: the options' values convert without it (cli._plain_coercion)",
        ),
        row(
            "cold split: the rest",
            max(wall - max(coercion, imported), 0.0),
            wall,
            "argument parsing, pipeline config, reading, first frame, JSON",
        ),
    ]


def run(quick: bool = False) -> dict:
    cfg = PerceptionConfig()
    repeats = 3 if quick else 9
    rows: list[dict] = []
    views: list[tuple[str, list]] = [
        ("synthetic", [sy.observation(sy.demo_boxes(), np.random.default_rng(0))])
    ]
    if REAL_ROOT.is_dir():
        from interseg_cli.perception.realrgbd import is_rgbd_folder, load_rgbd_folder

        frames = sorted(p for p in REAL_ROOT.iterdir() if is_rgbd_folder(p))
        if frames:
            views.append(("real frames", [load_rgbd_folder(p) for p in frames]))
    try:  # a simulator view (MuJoCo, headless EGL) when the sim package is there
        os.environ.setdefault("MUJOCO_GL", "egl")
        from interseg_cli.robot.sim_robot import SimRobot

        with SimRobot(0, objects=(6, 6), noise=True) as robot:
            views.append(("sim 6 objects", [robot.observe(bumblebee=False)]))
    except Exception as err:  # noqa: BLE001 - the benchmark still runs on the other views
        print(f"bench_perception: no simulator view ({err})")
    for name, obs_list in views:
        for obs in obs_list:
            perceive(obs, cfg)  # warm-up: imports, first-use initialisation
            perceive(obs, cfg, baseline=True)
        ours = _stage_medians(obs_list, cfg, repeats, baseline=False)
        base = _stage_medians(obs_list, cfg, max(2, repeats // 3), baseline=True)
        what = f"median of {repeats}" + (f", mean over {len(obs_list)} frames" if len(obs_list) > 1 else "")
        for k in STAGES:
            label = f"static total (goal <= {GOAL_MS.get(name, 100.0):.0f} ms)" if k == "total" else k
            rows.append(
                {
                    "metric": f"{name}: {label}",
                    "value": round(ours[k], 2),
                    "unit": "ms",
                    "baseline": round(base[k], 2),
                    "ratio": round(ours[k] / base[k], 3) if base[k] >= 0.5 else None,
                    "note": what if base[k] >= 0.5 else f"{what}; the baseline has no such rule",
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
