"""Counterfactual demonstration episodes: the online loop in the candidate action space on a
simulated robot, every candidate of every visited state tried on a copy of the physics and
labelled (:mod:`interseg_cli.online.demonstrate`). The driver is the counterfactual expert (a good
candidate, uniformly, optionally mixed with uniform choices), a learned policy (DAgger: the
states the current policy visits) or a baseline; in its own action space or, for the paper's
policies, at the max-degree vertex.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from interseg_cli.jobs.pipeline import PipelineConfig

if TYPE_CHECKING:
    from interseg_cli.executor import Executor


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
    pipeline: PipelineConfig = field(default_factory=PipelineConfig)
    noise: bool = True


def run_demo_job(job: DemoJob) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Drive one episode with counterfactual labels at every visited state; (rows, summary)."""
    import os

    from interseg_cli.jobs.drive import drive_online
    from interseg_cli.online.config import PolicyMode
    from interseg_cli.online.demonstrate import CandidateRows, candidate_oracle
    from interseg_cli.robot.sim_robot import SimRobot

    os.environ.setdefault("MUJOCO_GL", "egl")
    pipeline = job.pipeline
    if job.mode is not None:
        pipeline = replace(pipeline, online=replace(pipeline.online, mode=PolicyMode(job.mode)))
    collector = CandidateRows(
        recording=f"{job.driver}-{job.space}-r{job.round}",
        episode=job.episode,
        scene_seed=job.scene_seed,
        driver=job.driver,
        round_=job.round,
    )
    chooser = None
    if job.driver == "expert":
        from interseg_cli.online.choosers import OracleChooser

        chooser = OracleChooser(job.explore)
    # as in the study: perception reads the Xtion only, the Bumblebee2 is not rendered
    with SimRobot(
        job.scene_seed, objects=job.objects, config=pipeline.sim, noise=job.noise, bumblebee=False
    ) as robot:
        rep = drive_online(
            robot,
            policy=job.driver,
            weights=Path(job.weights) if job.weights else None,
            adapt=False,
            max_actions=job.max_actions,
            seed=job.scene_seed,
            episode=job.episode,
            pipeline=pipeline,
            oracle=candidate_oracle(robot),
            observers=[collector],
            action_space="candidates",
            driver_space=job.space,
            chooser=chooser,
        )
    steps = rep.get("steps", [])
    seg = (rep.get("segmentation") or {}).get("after") or {}
    summary = {
        "episode": job.episode,
        "scene_seed": job.scene_seed,
        "driver": job.driver,
        "round": job.round,
        "steps": len(steps),
        "rows": len(collector.rows),
        "all_singulated": bool(seg.get("all_singulated", False)),
        "chosen_good": [int((s.get("candidates") or {}).get("chosen_label", -1)) for s in steps],
        "timings_ms": [s.get("timings_ms", {}) for s in steps],
    }
    return collector.rows, summary


def run_demo_jobs(
    jobs: list[DemoJob],
    *,
    executor: Executor | None = None,
    on_done: Callable[[DemoJob, dict[str, Any]], None] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run the jobs on ``executor`` (default: this process); rows and summaries in job order,
    whichever executor ran them and in whatever order they finished. ``on_done(job, summary)``
    runs here as each episode completes. An episode that fails on every attempt is an
    :class:`~interseg_cli.eval.errors.EvalError` naming it (after the others have run)."""
    from interseg_cli.eval.errors import EvalError
    from interseg_cli.executor import Executor, run_tasks

    ex = executor if executor is not None else Executor()

    def done(i: int, result: tuple[list[dict[str, Any]], dict[str, Any]]) -> None:
        if on_done is not None:
            on_done(jobs[i], result[1])

    report = run_tasks(
        run_demo_job,
        jobs,
        names=[f"{j.driver} episode {j.episode} (scene {j.scene_seed})" for j in jobs],
        executor=ex,
        on_done=done,
    )
    if report.failures:
        raise EvalError(report.failure_summary("demonstration episode") + "; rerun to retry them")
    results = [report.results[i] for i in range(len(jobs))]
    return [r for rows, _ in results for r in rows], [summary for _, summary in results]


__all__ = ["DemoJob", "run_demo_job", "run_demo_jobs"]
