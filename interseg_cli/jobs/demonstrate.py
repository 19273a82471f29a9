"""Counterfactual demonstrations: the online loop in the candidate action space on a simulated
robot, every candidate of every visited state tried on a copy of the physics and labelled.

One row per candidate (its features ``phi(s, l, a)``, the label, the measured effect, whether the
driving policy chose it), so a learner sees what was *not* done as well as what was. The driver is
the counterfactual expert (a good candidate, uniformly) or a learned policy (DAgger: the states the
current policy visits). Rows are the labelled-table format of ``interseg train-maxent``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.online.loop import Decision, Outcome
from interseg_cli.perception.types import PerceivedScene

LABEL_SOURCE = "counterfactual"
EFFECT_COLUMNS = ("target_object", "pairs_before", "pairs_after", "target_degree_before",
                  "target_degree_after", "removed", "fallen", "moved_m", "success")


def candidate_oracle(robot: Any) -> Any:
    """The loop's oracle over a SimRobot: ``oracle(observation, candidates) -> [Effect]``; the
    target object of a location is the ground-truth instance under most of its vertex."""
    from interseg_cli.online.sources import target_object
    from interseg_cli.robot.counterfactual import CounterfactualLabeller

    labeller = CounterfactualLabeller(robot)

    def oracle(obs: Any, candidates: list[Any]) -> list[Any]:
        objs: dict[int, int] = {}
        actions = []
        for c in candidates:
            key = id(c.location)
            if key not in objs:
                vertex = c.location.graph.vertices[c.location.vertex]
                objs[key] = target_object(obs, np.asarray(vertex.pixels))
            actions.append((c.primitive, c.target, objs[key]))
        return labeller.try_actions(actions)

    return oracle


class CandidateRows:
    """Loop observer turning every step's candidates (with features and effects) into rows."""

    def __init__(self, *, recording: str, episode: int, scene_seed: int, driver: str,
                 round_: int = 0) -> None:
        self.meta = {"recording": recording, "episode": int(episode),
                     "scene_seed": int(scene_seed), "driver": driver, "round": int(round_)}
        self.rows: list[dict[str, Any]] = []

    def on_view(self, step: int, obs: Any, scene: PerceivedScene) -> None:
        return None

    def on_step(self, record: dict[str, Any], decision: Decision, outcome: Outcome,
                before: PerceivedScene, dynamic: dict[int, np.ndarray]) -> None:
        cands, phi, eff = decision.candidates, decision.candidate_features, decision.effects
        if cands is None or phi is None or eff is None:
            return
        probs = decision.candidate_probabilities
        from interseg_cli.online.choosers import push_away

        first = cands[0].location
        heuristic = push_away(first.graph, first.vertex)
        loc_index: dict[int, int] = {}
        for i, (c, e) in enumerate(zip(cands, eff)):
            li = loc_index.setdefault(id(c.location), len(loc_index))
            t = c.target
            row = {**self.meta, "step": int(decision.step), "primitive": c.primitive,
                   "features": phi[i].astype(np.float32), "label": int(e.label),
                   "label_source": LABEL_SOURCE, "candidate": i, "location": li,
                   "graph_key": int(c.key), "vertex_id": int(c.location.graph.vertices[c.location.vertex].id),
                   "queued": bool(c.location.queued), "reachable": bool(c.reachable),
                   "reason": c.reason, "chosen": i == decision.chosen,
                   "heuristic": c.location is first and c.action == heuristic,
                   "probability": float(probs[i]) if probs is not None else float("nan"),
                   "target_x": float(t[0]), "target_y": float(t[1]), "target_z": float(t[2]),
                   "message": e.message}
            for k in EFFECT_COLUMNS:
                row[k] = getattr(e, k)
            self.rows.append(row)


def rows_table(rows: list[dict[str, Any]], layout: list[dict[str, Any]],
               provenance: dict[str, Any] | None = None) -> pa.Table:
    """Arrow table of candidate rows with the feature layout in the schema metadata."""
    dim = sum(int(b["size"]) for b in layout)
    cols: dict[str, Any] = {}
    names = list(rows[0]) if rows else ["recording", "episode", "step", "primitive", "features",
                                        "label", "label_source"]
    for name in names:
        vals = [r[name] for r in rows]
        if name == "features":
            flat = np.concatenate([np.asarray(v, dtype=np.float32) for v in vals]) if vals else \
                np.zeros(0, np.float32)
            cols[name] = pa.FixedSizeListArray.from_arrays(pa.array(flat, pa.float32()), dim)
        elif name == "label":
            cols[name] = pa.array(vals, pa.int8())
        else:
            cols[name] = pa.array(vals)
    table = pa.table(cols)
    meta = {b"interseg.feature_layout": json.dumps(layout).encode(),
            b"interseg.label_history": json.dumps([LABEL_SOURCE]).encode()}
    if provenance:
        meta[b"interseg.provenance"] = json.dumps(provenance).encode()
    return table.replace_schema_metadata(meta)


@dataclass(frozen=True)
class DemoJob:
    """One counterfactual episode (picklable for the process pool)."""

    episode: int
    scene_seed: int
    driver: str  # expert | maxent | random | heuristic
    objects: tuple[int, int]
    max_actions: int
    weights: str | None = None
    round: int = 0
    mode: str | None = None  # online.mode override for the driver (sample | greedy)
    space: str = "candidates"  # the driver's action space (max_degree_vertex: the paper's)
    explore: float = 0.0  # expert only: share of uniform reachable choices
    pipeline: str | None = None
    noise: bool = True


def run_demo_job(job: DemoJob) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Drive one episode with counterfactual labels at every visited state; (rows, summary)."""
    import os
    from dataclasses import replace

    from interseg_cli.online.config import PolicyMode, load_online_config
    from interseg_cli.jobs.drive import drive_online
    from interseg_cli.robot.sim_robot import SimRobot

    os.environ.setdefault("MUJOCO_GL", "egl")
    pipeline = Path(job.pipeline) if job.pipeline else None
    cfg = load_online_config(pipeline)
    if job.mode is not None:
        cfg = replace(cfg, mode=PolicyMode(job.mode))
    collector = CandidateRows(recording=f"{job.driver}-{job.space}-r{job.round}",
                              episode=job.episode,
                              scene_seed=job.scene_seed, driver=job.driver, round_=job.round)
    chooser = None
    if job.driver == "expert":
        from interseg_cli.online.choosers import OracleChooser

        chooser = OracleChooser(job.explore)
    with SimRobot(job.scene_seed, objects=job.objects, noise=job.noise) as robot:
        rep = drive_online(robot, policy=job.driver,
                           weights=Path(job.weights) if job.weights else None, adapt=False,
                           max_actions=job.max_actions, seed=job.scene_seed, episode=job.episode,
                           config=cfg, pipeline=pipeline, oracle=candidate_oracle(robot),
                           observers=[collector], action_space="candidates",
                           driver_space=job.space, chooser=chooser)
    steps = rep.get("steps", [])
    seg = (rep.get("segmentation") or {}).get("after") or {}
    summary = {"episode": job.episode, "scene_seed": job.scene_seed, "driver": job.driver,
               "round": job.round, "steps": len(steps), "rows": len(collector.rows),
               "all_singulated": bool(seg.get("all_singulated", False)),
               "chosen_good": [int((s.get("candidates") or {}).get("chosen_label", -1))
                               for s in steps],
               "timings_ms": [s.get("timings_ms", {}) for s in steps]}
    return collector.rows, summary


def run_demo_jobs(jobs: list[DemoJob], *, n_jobs: int = 1,
                  on_done: Any = None) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run the jobs (``n_jobs`` processes); rows and summaries in job order."""
    results: dict[int, tuple[list[dict[str, Any]], dict[str, Any]]] = {}
    if n_jobs <= 1:
        for i, job in enumerate(jobs):
            results[i] = run_demo_job(job)
            if on_done:
                on_done(job, results[i][1])
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=n_jobs, mp_context=mp.get_context("spawn")) as ex:
            futs = {ex.submit(run_demo_job, job): i for i, job in enumerate(jobs)}
            for fut in as_completed(futs):
                i = futs[fut]
                results[i] = fut.result()
                if on_done:
                    on_done(jobs[i], results[i][1])
    rows = [r for i in range(len(jobs)) for r in results[i][0]]
    return rows, [results[i][1] for i in range(len(jobs))]


__all__ = [
    "EFFECT_COLUMNS",
    "LABEL_SOURCE",
    "PRIMITIVES",
    "CandidateRows",
    "DemoJob",
    "candidate_oracle",
    "rows_table",
    "run_demo_job",
    "run_demo_jobs",
]
