"""Benchmark of the 112-d features: one vector at one vertex on 640x480, and the whole job.

Rows: median ms of a vector at a vertex with the per-scene cache warm (baseline: the same vertex
computed without the cache, i.e. ``compute_features``, which redoes the per-scene work), the cold
first vector of a new scene, per-family medians, and events/s of the extract-features job over
the fixture recordings (or synthetic episodes when fixtures/bags is empty).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def _scenes(quick: bool) -> list[tuple[str, object]]:
    from interseg_cli.perception.pipeline import perceive
    from interseg_cli.perception.synthetic import demo_boxes, observation

    out = [("synthetic demo_boxes", perceive(observation(demo_boxes(), np.random.default_rng(0))))]
    real = REPO.parent / "shared" / "real-rgbd" / "scene_02"
    if real.is_dir() and not quick:
        from interseg_cli.perception.realrgbd import load_rgbd_folder

        out.append(("real-rgbd scene_02", perceive(load_rgbd_folder(real))))
    return out


def _vertex_rows(quick: bool) -> list[dict]:
    from interseg_cli.features.textons import TextonCodebook
    from interseg_cli.features.vector import FeatureExtractor, compute_features

    book = TextonCodebook.default()
    rows = []
    for name, scene in _scenes(quick):
        targets = [(g, p) for g in scene.graphs for p in range(len(g.vertices))]
        if quick:
            targets = targets[:8]
        fx = FeatureExtractor(codebook=book)
        fx.at(scene, *targets[0])  # fill the per-scene cache
        warm, warm_cpu, fam = [], [], {k: [] for k in fx.timings_ms}
        for g, p in targets:
            before = dict(fx.timings_ms)
            t, c = time.perf_counter(), time.process_time()
            fx.at(scene, g, p)
            warm.append((time.perf_counter() - t) * 1e3)
            warm_cpu.append((time.process_time() - c) * 1e3)
            for k in fam:
                fam[k].append(fx.timings_ms[k] - before[k])
        naive, naive_cpu = [], []
        for g, p in targets[: 3 if quick else 6]:
            t, c = time.perf_counter(), time.process_time()
            compute_features(scene, g, p, codebook=book)
            naive.append((time.perf_counter() - t) * 1e3)
            naive_cpu.append((time.process_time() - c) * 1e3)
        med = statistics.median
        m_warm, m_naive = med(warm), med(naive)
        rows.append(
            {
                "metric": f"vector at a vertex, cached ({name}, {len(targets)} vertices)",
                "value": m_warm,
                "unit": "ms",
                "baseline": m_naive,
                "ratio": m_naive / m_warm,
                "note": "wall median; baseline = compute_features without the per-scene cache "
                f"(= the first vector of a new scene); goal <= 50 ms: "
                f"{'met' if m_warm <= 50 else 'NOT met'}",
            }
        )
        rows.append(
            {
                "metric": f"  same, CPU time of this process ({name})",
                "value": med(warm_cpu),
                "unit": "ms",
                "baseline": med(naive_cpu),
                "ratio": med(naive_cpu) / med(warm_cpu),
                "note": "process_time medians: less sensitive to other jobs on the machine",
            }
        )
        for k, v in fam.items():
            rows.append(
                {
                    "metric": f"  {k} ({name})",
                    "value": med(v),
                    "unit": "ms",
                    "baseline": m_warm,
                    "ratio": med(v) / m_warm,
                    "note": "wall median per cached vector; ratio = share of the cached vector",
                }
            )
    return rows


def _colour_source_rows(quick: bool) -> list[dict]:
    """The colour blocks from the Bumblebee2 image (projection, 1024x768 HSV and textons) against
    the same scene's Xtion path: the first vector of a scene and a cached vector."""
    from interseg_cli.features.config import ColourSource, FeatureConfig
    from interseg_cli.features.textons import TextonCodebook
    from interseg_cli.features.vector import FeatureExtractor
    from interseg_cli.io.episode import load_episode
    from interseg_cli.perception.pipeline import perceive

    path = REPO / "fixtures" / "bags" / "sim_3obj_full.mcap"
    if not path.exists():
        return []
    ep = load_episode(path)
    obs = [o for o in ep.observations if o.bumblebee is not None][: 1 if quick else 2]
    scenes = [perceive(o) for o in obs]
    book = TextonCodebook.default()
    med = statistics.median
    cold: dict[str, list[float]] = {"bumblebee": [], "xtion": []}
    warm: dict[str, list[float]] = {"bumblebee": [], "xtion": []}
    for _ in range(2 if quick else 5):
        for scene in scenes:
            targets = [(g, p) for g in scene.graphs for p in range(len(g.vertices))]
            for key, src in (("bumblebee", ColourSource.AUTO), ("xtion", ColourSource.XTION)):
                fx = FeatureExtractor(FeatureConfig(colour_camera=src), book)
                t = time.process_time()
                fx.at(scene, *targets[0])
                cold[key].append((time.process_time() - t) * 1e3)
                for g, p in targets[1:]:
                    t = time.process_time()
                    fx.at(scene, g, p)
                    warm[key].append((time.process_time() - t) * 1e3)
    rows = []
    for what, d in (("first vector of a scene", cold), ("cached vector", warm)):
        b, x = med(d["bumblebee"]), med(d["xtion"])
        rows.append(
            {
                "metric": f"colour from the Bumblebee2: {what} (sim fixture)",
                "value": b,
                "unit": "ms",
                "baseline": x,
                "ratio": b / x,
                "note": "CPU-time median; baseline = the same scene with colour_camera = "
                '"xtion" (same process)',
            }
        )
    return rows


def _synthetic_loader(path: str, recover: bool = False):
    """An Episode of two pushes on the perception engineer's synthetic boxes (no fixtures)."""
    from interseg_cli.io.types import ActionEvent, Episode
    from interseg_cli.perception.synthetic import demo_boxes, observation

    seed = int(Path(path).stem.split("_")[-1])
    rng = np.random.default_rng(seed)
    boxes = demo_boxes()
    obs, acts = [], []
    for k in range(3):
        o = observation(boxes, rng)
        o.stamp_ns, o.index = k * 10**9, k
        obs.append(o)
        if k < 2:
            b = boxes[k]
            acts.append(
                ActionEvent(
                    k * 10**9 + 1,
                    k * 10**9 + 5 * 10**8,
                    "base_link",
                    "push_left",
                    np.array([*b.center, b.size[2]]),
                    0.05,
                    "expert",
                    seed,
                    k,
                )
            )
            boxes[k] = b.moved(-0.05, 0.0)
    return Episode(path=path, observations=obs, actions=acts)


def _job_rows(quick: bool) -> list[dict]:
    from interseg_cli.features.config import FeatureConfig
    from interseg_cli.features.job import JobSettings, run_pool
    from interseg_cli.features.textons import TextonCodebook

    fix = REPO / "fixtures" / "bags"
    fixtures = sorted(
        [*fix.glob("*.mcap"), *fix.glob("*.bag"), *(m.parent for m in fix.glob("*/metadata.yaml"))]
    )
    if fixtures:
        paths, loader, what = [str(p) for p in fixtures[: 2 if quick else None]], None, "fixture recordings"
    else:
        paths, loader, what = (
            [f"synthetic_{i}" for i in range(1 if quick else 2)],
            _synthetic_loader,
            "synthetic episodes",
        )
    settings = JobSettings(features=FeatureConfig(), codebook=TextonCodebook.default(), loader=loader)
    t = time.perf_counter()
    res = run_pool(paths, settings, jobs=1)
    dt = time.perf_counter() - t
    events = sum(len(r.rows) for r in res)
    rows = [
        {
            "metric": f"extract-features job over {len(paths)} {what}",
            "value": events / dt,
            "unit": "events/s",
            "baseline": None,
            "ratio": None,
            "note": f"{events} events in {dt:.1f} s, --jobs 1, including loading and perception",
        }
    ]
    if loader is None and len(paths) > 1 and not quick:  # the pool needs importable loaders
        t = time.perf_counter()
        res2 = run_pool(paths, settings, jobs=2)
        dt2 = time.perf_counter() - t
        ev2 = sum(len(r.rows) for r in res2)
        rows.append(
            {
                "metric": "  same, --jobs 2",
                "value": ev2 / dt2,
                "unit": "events/s",
                "baseline": events / dt,
                "ratio": (ev2 / dt2) / (events / dt),
                "note": f"{ev2} events in {dt2:.1f} s; baseline = --jobs 1 (2 cores, shared)",
            }
        )
    return rows


def run(quick: bool = False) -> dict:
    return {
        "title": "features (112-d vector, extract-features)",
        "rows": _vertex_rows(quick) + _colour_source_rows(quick) + _job_rows(quick),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=1, default=float))
