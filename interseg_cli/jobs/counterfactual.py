"""``evaluate --counterfactual``: drivers visit states on the evaluation scenes with every
candidate labelled by simulation (jobs.demonstrate), and every policy is judged at those states
(:func:`interseg_cli.eval.counterfactual.judge`)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa

from interseg_cli.eval.counterfactual import judge
from interseg_cli.jobs.pipeline import PipelineConfig

if TYPE_CHECKING:
    from interseg_cli.executor import Executor


def run_diagnostic(
    out: Path,
    *,
    drivers: list[tuple[str, str, str | None, str | None]],
    scenes: list[int],
    objects: tuple[int, int],
    max_actions: int,
    candidate_weights: Path | None,
    paper_weights: Path | None,
    executor: Executor | None = None,
    pipeline: PipelineConfig | None = None,
    log: Callable[[str], None] = print,
    candidate_ranker: Path | None = None,
    shift: str = "none",
) -> dict[str, Any]:
    """Run every driver ``(name, policy, space, mode)`` on ``scenes`` with counterfactual labels,
    write ``out/counterfactual.json`` (+ the rows per driver) and return the report. The
    episodes run on ``executor`` (default: this process); ``candidate_ranker``: the ranker that
    the ``ranker`` driver acts with and that is judged next to the weights; ``shift``: the name
    of the distribution shift ``pipeline``'s ``[sim]`` table is under (recorded in the report)."""
    from interseg_cli.atomic import atomic_path
    from interseg_cli.features.vector import candidate_layout
    from interseg_cli.jobs.demonstrate import DemoJob, run_demo_jobs
    from interseg_cli.learning.ranker import load_ranker
    from interseg_cli.learning.table import read_table, write_table
    from interseg_cli.learning.weights import load_weights
    from interseg_cli.online.demonstrate import rows_table

    out.mkdir(parents=True, exist_ok=True)
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    layout = candidate_layout(pipeline.features).to_list()
    cw = load_weights(candidate_weights, layout=layout) if candidate_weights else None
    pw = load_weights(paper_weights) if paper_weights else None
    rk = load_ranker(candidate_ranker, layout=layout) if candidate_ranker else None
    temperature = pipeline.online.temperature
    report: dict[str, Any] = {
        "scenes": len(scenes),
        "shift": shift,
        "objects": list(objects),
        "max_actions": max_actions,
        "candidate_weights": str(candidate_weights) if candidate_weights else None,
        "paper_weights": str(paper_weights) if paper_weights else None,
        "candidate_ranker": str(candidate_ranker) if candidate_ranker else None,
        "drivers": {},
    }
    tables = []
    for name, policy, space, mode in drivers:
        path = out / f"counterfactual_{name}.parquet"
        if not path.exists():
            w = (
                (candidate_weights if space == "candidates" else paper_weights)
                if policy in ("maxent", "svm")
                else candidate_ranker
                if policy == "ranker"
                else None
            )
            plan = [
                DemoJob(
                    episode=k,
                    scene_seed=s,
                    driver=policy,
                    objects=(int(objects[0]), int(objects[1])),
                    max_actions=max_actions,
                    weights=str(w) if w else None,
                    mode=mode,
                    pipeline=pipeline,
                    space=space or "candidates",
                )
                for k, s in enumerate(scenes)
            ]

            def done(j: DemoJob, s: dict[str, Any], name: str = name) -> None:
                log(f"{name}: scene {j.episode} {s['steps']} steps, chosen good {s['chosen_good']}")

            rows, _ = run_demo_jobs(plan, executor=executor, on_done=done)
            write_table(rows_table(rows, layout, {"driver": name}), path)
        table = read_table(path)
        tables.append(table)
        report["drivers"][name] = {
            "policy": policy,
            "space": space,
            "mode": mode,
            "policies": judge(
                table, candidate_weights=cw, paper_weights=pw, temperature=temperature, ranker=rk
            ),
        }
    if tables:
        allt = pa.concat_tables(tables, promote_options="default")
        report["pooled"] = judge(
            allt, candidate_weights=cw, paper_weights=pw, temperature=temperature, ranker=rk
        )
    with atomic_path(out / "counterfactual.json", suffix=".json") as tmp:
        tmp.write_text(json.dumps(report, indent=1, default=float) + "\n")
    return report
