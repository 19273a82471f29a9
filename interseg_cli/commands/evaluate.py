"""``interseg evaluate``: the experiment the paper planned, every policy on the same scenes (the
job is :func:`interseg_cli.jobs.study.run_study`)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from interseg_cli.commands._common import (
    AllowMismatchOption,
    ConfigOption,
    SetOption,
    make_executor,
    pipeline_config,
    print_warnings,
    user_errors,
)
from interseg_cli.outputs import check_outputs
from interseg_cli.seeds import check_seed


@user_errors
def evaluate_cmd(
    episodes: Annotated[int, typer.Option("--episodes", help="Scenes per policy.")] = 10,
    policies: Annotated[str, typer.Option(
        "--policies", help="Comma-separated: static,random,heuristic,svm,maxent,maxent-fg")
    ] = "static,random,heuristic,svm,maxent,maxent-fg",
    out: Annotated[Path, typer.Option("--out", help="Output folder (resumable).")] = Path("out/evaluate"),
    objects: Annotated[str, typer.Option("--objects", help="Objects per scene, MIN-MAX.")] = "3-8",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the study (scene seeds derive from it).")] = 0,
    jobs: Annotated[int, typer.Option("--jobs", help="Workers over episodes (process pool size, or CPUs of a local Ray runtime).")] = 1,
    executor: Annotated[str, typer.Option("--executor", help="Where episodes run: process (local pool) or ray.")] = "process",
    ray_address: Annotated[Optional[str], typer.Option("--ray-address", help="Ray cluster to join (auto, ray://HOST:10001); default: a local runtime.")] = None,
    max_actions: Annotated[int, typer.Option("--max-actions", help="Actions per episode at most.")] = 10,
    weights: Annotated[Optional[Path], typer.Option(
        "--weights", help="Max-ent weights (default: train them first on disjoint scenes).")] = None,
    svm_weights: Annotated[Optional[Path], typer.Option(
        "--svm-weights", help="SVM weights (default: trained with the max-ent ones).")] = None,
    train_episodes: Annotated[int, typer.Option(
        "--train-episodes", help="Demonstration episodes when training the weights here.")] = 12,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal depth (no sensor noise).")] = False,
    config: ConfigOption = None,
    sets: SetOption = None,
    allow_config_mismatch: AllowMismatchOption = False,
    fresh: Annotated[
        bool, typer.Option("--fresh", help="Start over: delete the episodes and training already in --out.")
    ] = False,
) -> None:
    """Run every policy on the same simulated scenes; write results.parquet, summary.json,
    report.md and PNG plots to --out."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from interseg_cli.jobs.study import run_study

    check_seed(seed)
    check_outputs(inputs={"--weights": weights, "--svm-weights": svm_weights, "--config": config},
                  dirs={"--out": out})
    runner = make_executor(executor, jobs, ray_address)
    pipe = pipeline_config(config, sets)
    err = Console(stderr=True)
    command = "interseg evaluate " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), TimeRemainingColumn(), console=err) as progress:
        task = progress.add_task("episodes", total=None, visible=False)
        result = run_study(
            out, pipe, episodes=episodes, policies=policies, objects=objects, seed=seed, jobs=jobs,
            max_actions=max_actions, weights=weights, svm_weights=svm_weights,
            train_episodes=train_episodes, no_noise=no_noise, config_path=config,
            overrides=list(sets or []), fresh=fresh, allow_config_mismatch=allow_config_mismatch,
            command=command, executor=runner, log=lambda line: err.print(line, style="dim"),
            on_plan=lambda n: progress.update(task, total=n, visible=True),
            on_done=lambda job, row: progress.advance(task))
    print_warnings(result.warnings)
    summary, names, wall = result.summary, result.policies, result.wall_s
    typer.echo(f"evaluate: {summary['episodes']} episodes, {summary['interactions']} interactions "
               f"in {wall / 60:.1f} min -> {out / 'report.md'}")
    for p in names:
        s = summary["policies"][p]
        typer.echo(f"  {p:10s} actions {s['actions']['mean']:.2f}  overlap F after "
                   f"{s['overlap_f_after']['mean']:.3f}  singulated {s['singulated_after']['mean']:.3f}")


def register(app: typer.Typer) -> None:
    app.command("evaluate")(evaluate_cmd)
