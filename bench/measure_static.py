"""Static perception quality: real-frame counts and simulator overlap F against ground truth.

Usage: python -m bench.measure_static [--sim 20] [--seed 0] [--objects 3-8] [--no-fixtures]
       [--no-real] [--set TABLE.KEY=VALUE ...] [--json OUT]

- real frames (../shared/real-rgbd): clusters and object hypotheses per scene next to the eye
  count of its README;
- fixtures (fixtures/bags/*.mcap with ground truth): overlap F of the first view's hypotheses;
- simulator: the study's first views (scene seeds of ``jobs.study.scene_seed(EVAL_STREAM,
  seed, k)``, k < --sim), static overlap / boundary F and %F75 of the hypotheses.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli.eval.metrics import segmentation_metrics
from interseg_cli.jobs.pipeline import load_pipeline
from interseg_cli.perception.graph import object_hypotheses
from interseg_cli.perception.pipeline import perceive

ROOT = Path(__file__).resolve().parent.parent
REAL = ROOT.parent / "shared" / "real-rgbd"
FIXTURES = ROOT / "fixtures" / "bags"


def eye_counts(readme: str) -> dict[str, int]:
    """{scene: objects counted by eye} from the table of the real-rgbd README."""
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"\|\s*(scene_\d+)\s*\|\s*(\d+)\s*\|", readme)}


def real_counts(cfg: Any) -> list[dict[str, Any]]:
    """Clusters and hypotheses per real frame (and the warm perception time, median of 3)."""
    from interseg_cli.perception.realrgbd import load_rgbd_folder

    eye = eye_counts((REAL / "README.md").read_text())
    rows = []
    for name in sorted(eye):
        obs = load_rgbd_folder(REAL / name)
        scene = perceive(obs, cfg)
        times = [perceive(obs, cfg).timings_ms["total"] for _ in range(3)]
        lab = object_hypotheses(scene)
        rows.append(
            {
                "scene": name,
                "eye": eye[name],
                "clusters": len(scene.graphs),
                "objects": int(lab.max()) if (lab > 0).any() else 0,
                "warm_ms": round(statistics.median(times), 1),
            }
        )
    return rows


def fixture_scores(cfg: Any) -> list[dict[str, Any]]:
    """Overlap F of the first observation of every fixture recording with ground truth."""
    from interseg_cli.io.episode import load_episode

    rows = []
    for path in sorted(FIXTURES.glob("*.mcap")) + sorted(FIXTURES.glob("*.bag")):
        ep = load_episode(path)
        obs = next((o for o in ep.observations if o.instances is not None), None)
        if obs is None:
            continue
        m = segmentation_metrics(object_hypotheses(perceive(obs, cfg)), np.asarray(obs.instances))
        rows.append(
            {
                "fixture": path.name,
                "overlap_f": round(float(m["overlap_f"]), 4),
                "boundary_f": round(float(m["boundary_f"]), 4),
            }
        )
    return rows


def sim_scores(cfg: Any, n: int, seed: int, objects: tuple[int, int]) -> list[dict[str, Any]]:
    """Static segmentation metrics of the study's first views (EVAL_STREAM scene seeds)."""
    from interseg_cli.jobs.study import EVAL_STREAM, scene_seed
    from interseg_cli.robot.sim_robot import SimRobot

    rows = []
    for k in range(n):
        s = scene_seed(EVAL_STREAM, seed, k)
        with SimRobot(s, objects=objects, noise=True) as robot:
            obs = robot.observe(bumblebee=False)
        m = segmentation_metrics(object_hypotheses(perceive(obs, cfg)), np.asarray(obs.instances))
        rows.append(
            {
                "k": k,
                "scene_seed": s,
                **{key: round(float(m[key]), 4) for key in ("overlap_f", "boundary_f", "f75")},
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", type=int, default=20, help="simulator scenes (0 = none)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--objects", default="3-8")
    ap.add_argument("--no-fixtures", action="store_true")
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        help="override TABLE.KEY=VALUE (e.g. perception.min_height=0.01)",
    )
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    cfg = load_pipeline(None, a.set).perception
    lo, hi = (int(x) for x in a.objects.split("-"))
    out: dict[str, Any] = {}
    t0 = time.perf_counter()
    if not a.no_real and REAL.is_dir():
        out["real"] = real_counts(cfg)
        for r in out["real"]:
            print(
                f"{r['scene']}: eye {r['eye']}  clusters {r['clusters']}  objects {r['objects']}  warm {r['warm_ms']} ms"
            )
    if not a.no_fixtures and FIXTURES.is_dir():
        out["fixtures"] = fixture_scores(cfg)
        for r in out["fixtures"]:
            print(f"{r['fixture']}: overlap F {r['overlap_f']:.4f}  boundary F {r['boundary_f']:.4f}")
    if a.sim > 0:
        out["sim"] = sim_scores(cfg, a.sim, a.seed, (lo, hi))
        for key in ("overlap_f", "boundary_f", "f75"):
            vals = [r[key] for r in out["sim"]]
            print(f"sim {len(vals)} first views: mean {key} {np.mean(vals):.4f}")
    out["seconds"] = round(time.perf_counter() - t0, 1)
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
