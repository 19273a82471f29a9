"""Online loop: one full step (perceive, choose, track, match, update; robot time excluded).

Runs the max-ent loop with feature-gradient adaptation on a simulated pile (640x480 Xtion) and
takes the loop's own per-step timings, which exclude the robot (simulation and rendering). The
baseline is ``perceive()`` alone on the same views in the same process, so the ratio says how
many perceptions one loop step costs. Goal: step median <= 120 ms.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np


class _Keep:
    """Robot wrapper keeping the settled views (the after-views the loop perceives)."""

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self.views: list[Any] = []

    def observe(self) -> Any:
        o = self.robot.observe()
        self.views.append(o)
        return o

    def execute(self, primitive: str, target: np.ndarray, *, on_frame: Any = None) -> Any:
        r = self.robot.execute(primitive, target, on_frame=on_frame)
        if r.frames:
            self.views.append(r.frames[-1])
        return r

    def write_action(self, event: Any) -> None:
        pass

    def close(self) -> None:
        self.robot.close()


def _weights(path: Path) -> Path:
    from interseg_cli.features.config import FeatureConfig
    from interseg_cli.io.types import PRIMITIVES
    from interseg_cli.learning.weights import Weights

    layout = FeatureConfig().layout
    rng = np.random.default_rng(0)
    d = layout.total
    w = Weights(
        PRIMITIVES,
        rng.normal(scale=0.2, size=(len(PRIMITIVES), d)),
        np.array([-3.0, 0, 0, 0, 0]),
        np.full(d, 0.05),
        np.full(d, 0.1),
        0.0,
        "maxent",
        layout.to_list(),
    )
    return w.save(path)


def _candidate_weights(path: Path) -> Path:
    from interseg_cli.features.vector import candidate_layout
    from interseg_cli.io.types import PRIMITIVES
    from interseg_cli.learning.weights import Weights

    layout = candidate_layout()
    rng = np.random.default_rng(0)
    d = layout.total
    w = Weights(
        PRIMITIVES,
        rng.normal(scale=0.2, size=(len(PRIMITIVES), d)),
        np.zeros(len(PRIMITIVES)),
        np.full(d, 0.05),
        np.full(d, 0.1),
        0.0,
        "maxent",
        layout.to_list(),
    )
    return w.save(path)


def _bench_episode(robot: Any, weights: Path, online: Any, n_steps: int, **kw: Any) -> dict:
    """One maxent episode of ``n_steps`` on the bench scene's ``robot`` (seed 1, the given
    ``[online]`` table); ``kw``: further drive_online arguments (adapt, backend, oracle, ...)."""
    from interseg_cli.jobs.drive import drive_online
    from interseg_cli.jobs.pipeline import PipelineConfig

    kw.setdefault("adapt", True)
    return drive_online(
        robot,
        policy="maxent",
        weights=weights,
        max_actions=n_steps,
        seed=1,
        episode=0,
        pipeline=PipelineConfig(online=online),
        **kw,
    )


def _candidate_rows(n_steps: int, base_med: float) -> list[dict]:
    """The loop in the candidate action space (greedy max-ent over every (location, primitive)
    candidate), once without and once with the counterfactual oracle (the simulator trying
    every candidate): per-step and per-candidate costs."""
    from interseg_cli.online.backend import PerceptionBackend
    from interseg_cli.online.config import ActionSpace, OnlineConfig, PolicyMode
    from interseg_cli.online.demonstrate import candidate_oracle
    from interseg_cli.robot.sim_robot import SimRobot

    cfg = replace(
        OnlineConfig(),
        patience=n_steps + 1,
        max_actions_per_graph=n_steps + 1,
        action_space=ActionSpace.CANDIDATES,
        mode=PolicyMode.GREEDY,
    )
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        wpath = _candidate_weights(Path(tmp) / "wc.json")
        for oracle in (False, True):
            with SimRobot(4242, objects=(5, 7)) as robot:
                rep = _bench_episode(
                    robot,
                    wpath,
                    cfg,
                    n_steps,
                    adapt=False,
                    backend=PerceptionBackend(),
                    oracle=candidate_oracle(robot) if oracle else None,
                )
            steps = rep["steps"]
            if not steps:
                continue
            counts = [s["candidates"]["count"] for s in steps]
            if not oracle:
                step_ms = [sum(s["timings_ms"].values()) for s in steps]
                choose = [s["timings_ms"]["choose"] for s in steps]
                med = statistics.median(step_ms)
                per = statistics.median([c / n for c, n in zip(choose, counts)])
                rows.append(
                    {
                        "metric": "candidates: loop step median",
                        "value": med,
                        "unit": "ms",
                        "baseline": base_med,
                        "ratio": med / base_med,
                        "note": f"{len(steps)} steps, median {statistics.median(counts):.0f} "
                        f"candidates; goal < 250 ms; "
                        f"{'under' if med < 250 else 'over'} goal",
                    }
                )
                rows.append(
                    {
                        "metric": "candidates: choose per candidate",
                        "value": per,
                        "unit": "ms",
                        "baseline": base_med,
                        "ratio": per / base_med,
                        "note": "phi(s, l, a) (vertex features cached per scene and vertex) "
                        "+ reachability + score, divided by the candidates",
                    }
                )
            else:
                cf = [s["timings_ms"].get("counterfactual", 0.0) / n for s, n in zip(steps, counts)]
                m = statistics.median(cf)
                rows.append(
                    {
                        "metric": "counterfactual label per candidate",
                        "value": m,
                        "unit": "ms",
                        "baseline": base_med,
                        "ratio": m / base_med,
                        "note": "MuJoCo state copied, primitive run physics-only (no "
                        "rendering), ground truth read, state restored",
                    }
                )
    return rows


def _overlap_rows(n_steps: int, rounds: int) -> list[dict]:
    """The loop step with tracking started on a worker thread while the new view is perceived
    (``PerceptionBackend(overlap_tracking=True)``) against the default sequential loop (the
    baseline), alternately in this process; the step records must agree."""
    from interseg_cli.online.backend import PerceptionBackend
    from interseg_cli.online.config import OnlineConfig
    from interseg_cli.robot.sim_robot import SimRobot

    cfg = replace(OnlineConfig(), patience=n_steps + 1, max_actions_per_graph=n_steps + 1)
    step_ms: dict[str, list[float]] = {"overlapped": [], "sequential": []}
    assoc_ms: dict[str, list[float]] = {"overlapped": [], "sequential": []}
    records: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        wpath = _weights(Path(tmp) / "w.json")
        for _ in range(rounds):
            for name, backend in (
                ("sequential", PerceptionBackend()),
                ("overlapped", PerceptionBackend(overlap_tracking=True)),
            ):
                with SimRobot(4242, objects=(5, 7)) as robot:
                    rep = _bench_episode(robot, wpath, cfg, n_steps, backend=backend)
                steps = rep["steps"]
                step_ms[name] += [sum(s["timings_ms"].values()) for s in steps]
                assoc_ms[name] += [s["timings_ms"]["perceive"] + s["timings_ms"]["associate"] for s in steps]
                records[name] = [(s["graph"], s["vertex"], s["executed"], s["reward"]) for s in steps]
    same = records["sequential"] == records["overlapped"]
    med = {k: statistics.median(v) for k, v in step_ms.items()}
    pa = {k: statistics.median(v) for k, v in assoc_ms.items()}
    return [
        {
            "metric": "loop step median, tracking overlapped with perceive",
            "value": med["overlapped"],
            "unit": "ms",
            "baseline": med["sequential"],
            "ratio": med["overlapped"] / med["sequential"],
            "note": f"baseline: the same loop tracking after perceive, alternately, {rounds} rounds; "
            f"steps {'identical' if same else 'DIFFER'}",
        },
        {
            "metric": "step part: perceive + associate, overlapped",
            "value": pa["overlapped"],
            "unit": "ms",
            "baseline": pa["sequential"],
            "ratio": pa["overlapped"] / pa["sequential"],
            "note": "perceive of the new view and Farneback tracking of the known graphs run at once",
        },
    ]


def run(quick: bool = False) -> dict:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from interseg_cli.jobs.drive import as_recorded
    from interseg_cli.online.backend import PerceptionBackend
    from interseg_cli.online.config import OnlineConfig
    from interseg_cli.perception.pipeline import perceive
    from interseg_cli.robot.sim_robot import SimRobot

    n_steps = 2 if quick else 6
    backend = PerceptionBackend()
    cfg = replace(OnlineConfig(), patience=n_steps + 1, max_actions_per_graph=n_steps + 1)
    with tempfile.TemporaryDirectory() as tmp:
        wpath = _weights(Path(tmp) / "w.json")
        robot = _Keep(SimRobot(4242, objects=(5, 7)))
        try:
            rep = _bench_episode(robot.robot, wpath, cfg, n_steps, recorder=robot, backend=backend)
        finally:
            robot.close()
    steps = rep["steps"]
    parts = {k: [s["timings_ms"][k] for s in steps] for k in ("choose", "perceive", "associate", "update")}
    step_ms = [sum(s["timings_ms"].values()) for s in steps]
    from threadpoolctl import threadpool_limits

    views = [as_recorded(v) for v in robot.views]

    def perceive_ms() -> list[float]:
        out = []
        for o in views:
            t0 = time.perf_counter()
            perceive(o, backend.pconfig)
            out.append((time.perf_counter() - t0) * 1e3)
        return out

    with threadpool_limits(limits=cfg.blas_threads, user_api="blas"):
        base = perceive_ms()  # same BLAS setting as the loop: apples to apples
    default_threads = statistics.median(perceive_ms())
    base_med = statistics.median(base)
    med = statistics.median(step_ms)
    rows = [
        {
            "metric": "loop step median (perceive+choose+track+match+update)",
            "value": med,
            "unit": "ms",
            "baseline": base_med,
            "ratio": med / base_med,
            "note": f"{len(steps)} steps, goal <= 120 ms; baseline = perceive() alone "
            f"({len(base)} views); {'under' if med <= 120 else 'over'} goal",
        }
    ]
    rows.append(
        {
            "metric": "perceive() with the process's default BLAS threads",
            "value": default_threads,
            "unit": "ms",
            "baseline": base_med,
            "ratio": default_threads / base_med,
            "note": f"the loop runs with blas_threads={cfg.blas_threads} (threadpoolctl)",
        }
    )
    for k, v in parts.items():
        m = statistics.median(v)
        rows.append(
            {
                "metric": f"step part: {k}",
                "value": m,
                "unit": "ms",
                "baseline": base_med,
                "ratio": m / base_med,
                "note": {
                    "choose": "features at the max-degree vertex + Gibbs policy",
                    "perceive": "static perception of the new view",
                    "associate": "Farneback tracking + matching + graph update",
                    "update": "reward + feature-gradient step",
                }[k],
            }
        )
    rows += _overlap_rows(n_steps, 1 if quick else 2)
    rows += _candidate_rows(n_steps, base_med)
    return {
        "title": "Online loop step (sim pile, 640x480)",
        "rows": rows,
        "stopped_because": rep["stopped_because"],
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=1))
