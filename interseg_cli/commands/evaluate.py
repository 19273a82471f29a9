"""``interseg evaluate``: the experiment the paper planned, every policy on the same scenes (the
job is :func:`interseg_cli.jobs.study.run_study`)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer

from interseg_cli.commands._common import (
    AllowMismatchOption,
    ConfigOption,
    EpisodeJobsOption,
    ExecutorOption,
    RayAddressOption,
    SetOption,
    make_executor,
    pipeline_config,
    print_warnings,
    user_errors,
)
from interseg_cli.errors import ConfigError
from interseg_cli.outputs import check_outputs
from interseg_cli.seeds import check_seed

if TYPE_CHECKING:
    from rich.console import Console

    from interseg_cli.executor import Executor
    from interseg_cli.jobs.pipeline import PipelineConfig


@user_errors
def evaluate_cmd(
    episodes: Annotated[int, typer.Option("--episodes", help="Scenes per policy.")] = 10,
    policies: Annotated[
        str,
        typer.Option(
            "--policies",
            help="Comma-separated: static,random,heuristic,svm,maxent,maxent-fg,maxent-cand,maxent-cand-fg,"
            "ranker-cand,ranker-cand-fg",
        ),
    ] = "static,random,heuristic,svm,maxent,maxent-fg",
    out: Annotated[Path, typer.Option("--out", help="Output folder (resumable).")] = Path("out/evaluate"),
    objects: Annotated[str, typer.Option("--objects", help="Objects per scene, MIN-MAX.")] = "3-8",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the study (scene seeds derive from it).")] = 0,
    jobs: EpisodeJobsOption = 1,
    executor: ExecutorOption = "process",
    ray_address: RayAddressOption = None,
    max_actions: Annotated[int, typer.Option("--max-actions", help="Actions per episode at most.")] = 10,
    weights: Annotated[
        Optional[Path],
        typer.Option("--weights", help="Max-ent weights (default: train them first on disjoint scenes)."),
    ] = None,
    svm_weights: Annotated[
        Optional[Path],
        typer.Option("--svm-weights", help="SVM weights (default: trained with the max-ent ones)."),
    ] = None,
    train_episodes: Annotated[
        int, typer.Option("--train-episodes", help="Demonstration episodes when training the weights here.")
    ] = 12,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal depth (no sensor noise).")] = False,
    config: ConfigOption = None,
    sets: SetOption = None,
    allow_config_mismatch: AllowMismatchOption = False,
    fresh: Annotated[
        bool, typer.Option("--fresh", help="Start over: delete the episodes and training already in --out.")
    ] = False,
    shift: Annotated[
        str,
        typer.Option(
            "--shift",
            help="Test scenes from a shifted distribution (weights trained on the default): "
            "none, friction3x, heavy, weak_gripper, camera_high, held_out_family.",
        ),
    ] = "none",
    carry_weights: Annotated[
        bool,
        typer.Option(
            "--carry-weights",
            help="maxent-fg and maxent-cand-fg keep their adapted weights from one episode to the next "
            "(one session over the scenes, in order).",
        ),
    ] = False,
    candidate_weights: Annotated[
        Optional[Path],
        typer.Option("--candidate-weights", help="maxent-cand weights (default: DAgger rounds here first)."),
    ] = None,
    candidate_ranker: Annotated[
        Optional[Path],
        typer.Option(
            "--candidate-ranker",
            help="ranker-cand ranker (default: DAgger rounds here first, beside the weights).",
        ),
    ] = None,
    dagger_rounds: Annotated[
        int,
        typer.Option(
            "--dagger-rounds", help="DAgger rounds when training the maxent-cand weights / ranker here."
        ),
    ] = 3,
    dagger_learner: Annotated[
        str,
        typer.Option("--dagger-learner", help="Policy that drives DAgger rounds 1.. here: ranker | maxent."),
    ] = "ranker",
    dagger_episodes: Annotated[
        int, typer.Option("--dagger-episodes", help="Counterfactual episodes per DAgger round.")
    ] = 16,
    counterfactual: Annotated[
        bool,
        typer.Option(
            "--counterfactual",
            help="Instead of the study: judge the policies at the states the "
            "--drivers visit, every candidate labelled by simulation -> DIR/counterfactual.json.",
        ),
    ] = False,
    drivers: Annotated[
        str,
        typer.Option(
            "--drivers",
            help="--counterfactual: policies that drive the episodes: maxent-cand, "
            "ranker-cand, maxent, random, random-cand, heuristic, expert.",
        ),
    ] = "maxent-cand,maxent,random",
) -> None:
    """Run every policy on the same simulated scenes; write results.parquet, summary.json,
    report.md and PNG plots to --out (with --counterfactual: the counterfactual diagnostic)."""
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
    check_outputs(
        inputs={
            "--weights": weights,
            "--svm-weights": svm_weights,
            "--config": config,
            "--candidate-weights": candidate_weights,
            "--candidate-ranker": candidate_ranker,
        },
        dirs={"--out": out},
    )
    runner = make_executor(executor, jobs, ray_address)
    pipe = pipeline_config(config, sets)
    err = Console(stderr=True)
    if counterfactual:
        from interseg_cli.jobs.record import parse_objects

        if episodes < 1 or jobs < 1 or max_actions < 1:
            raise ConfigError("--episodes, --jobs and --max-actions must be >= 1")
        _counterfactual(
            out,
            drivers=drivers,
            episodes=episodes,
            seed=seed,
            objects=parse_objects(objects),
            max_actions=max_actions,
            executor=runner,
            weights=weights,
            candidate_weights=candidate_weights,
            candidate_ranker=candidate_ranker,
            pipeline=pipe,
            err=err,
            shift=shift,
        )
        return
    command = "interseg evaluate " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err,
    ) as progress:
        task = progress.add_task("episodes", total=None, visible=False)
        result = run_study(
            out,
            pipe,
            episodes=episodes,
            policies=policies,
            objects=objects,
            seed=seed,
            jobs=jobs,
            max_actions=max_actions,
            weights=weights,
            svm_weights=svm_weights,
            train_episodes=train_episodes,
            no_noise=no_noise,
            config_path=config,
            overrides=list(sets or []),
            fresh=fresh,
            allow_config_mismatch=allow_config_mismatch,
            command=command,
            executor=runner,
            log=lambda line: err.print(line, style="dim"),
            on_plan=lambda n: progress.update(task, total=n, visible=True),
            on_done=lambda job, row: progress.advance(task),
            candidate_weights=candidate_weights,
            dagger_rounds=dagger_rounds,
            dagger_episodes=dagger_episodes,
            dagger_learner=dagger_learner,
            shift=shift,
            carry_weights=carry_weights,
            candidate_ranker=candidate_ranker,
        )
    print_warnings(result.warnings)
    summary, names, wall = result.summary, result.policies, result.wall_s
    typer.echo(
        f"evaluate: {summary['episodes']} episodes, {summary['interactions']} interactions "
        f"in {wall / 60:.1f} min -> {out / 'report.md'}"
    )
    for p in names:
        s = summary["policies"][p]
        typer.echo(
            f"  {p:10s} actions {s['actions']['mean']:.2f}  overlap F after "
            f"{s['overlap_f_after']['mean']:.3f}  singulated {s['singulated_after']['mean']:.3f}"
        )


DRIVERS = {  # name -> (policy, action space of its choice, Gibbs mode override)
    "maxent-cand": ("maxent", "candidates", "greedy"),
    "ranker-cand": ("ranker", "candidates", "greedy"),
    "maxent": ("maxent", "max_degree_vertex", None),
    "random": ("random", "max_degree_vertex", None),
    "random-cand": ("random", "candidates", None),
    "heuristic": ("heuristic", "max_degree_vertex", None),
    "expert": ("expert", "candidates", None),
}


def _counterfactual(
    out: Path,
    *,
    drivers: str,
    episodes: int,
    seed: int,
    objects: tuple[int, int],
    max_actions: int,
    executor: Executor,
    weights: Path | None,
    candidate_weights: Path | None,
    pipeline: PipelineConfig,
    err: Console,
    candidate_ranker: Path | None = None,
    shift: str = "none",
) -> None:
    """``evaluate --counterfactual``: the diagnostic on the study's evaluation scenes (drawn
    under ``shift``)."""
    from dataclasses import replace

    from interseg_cli.jobs import study as ex
    from interseg_cli.jobs.counterfactual import run_diagnostic
    from interseg_cli.sim.shifts import apply_shift

    pipeline = replace(pipeline, sim=apply_shift(shift, pipeline.sim))

    names = [d.strip() for d in drivers.split(",") if d.strip()]
    bad = [d for d in names if d not in DRIVERS]
    if not names or bad:
        raise ConfigError(f"--drivers {drivers!r}: choose from {', '.join(DRIVERS)}")
    if "maxent-cand" in names and candidate_weights is None:
        raise ConfigError(
            "--drivers maxent-cand needs --candidate-weights W.json (from `interseg demonstrate`)"
        )
    if "ranker-cand" in names and candidate_ranker is None:
        raise ConfigError(
            "--drivers ranker-cand needs --candidate-ranker R.json (from `interseg demonstrate`)"
        )
    if "maxent" in names and weights is None:
        raise ConfigError("--drivers maxent needs --weights W.json (the paper-mode weights)")
    scenes = [ex.scene_seed(ex.EVAL_STREAM, seed, k) for k in range(episodes)]
    rep = run_diagnostic(
        out,
        drivers=[(d, *DRIVERS[d]) for d in names],
        scenes=scenes,
        objects=objects,
        max_actions=max_actions,
        candidate_weights=candidate_weights,
        candidate_ranker=candidate_ranker,
        paper_weights=weights,
        executor=executor,
        pipeline=pipeline,
        log=lambda s: err.print(s, style="dim"),
        shift=shift,
    )
    typer.echo(f"evaluate --counterfactual: {out / 'counterfactual.json'}")
    pooled = rep.get("pooled", {})
    for name in sorted(pooled):
        r = pooled[name]
        auc = r.get("within_state_auc")
        typer.echo(
            f"  {name:26s} good {r.get('good_share') or float('nan'):.3f}  touching "
            f"{r.get('touching_share') or float('nan'):.3f}  within-state AUC "
            f"{'-' if auc is None else f'{auc:.3f}'}  states {r.get('states')}"
        )


def register(app: typer.Typer) -> None:
    app.command("evaluate")(evaluate_cmd)
