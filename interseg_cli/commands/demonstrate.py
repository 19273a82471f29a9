"""``interseg demonstrate --out DIR``: counterfactual demonstrations in DAgger rounds, then the
candidate-space max-ent weights (DIR/weights_candidates.json) and the candidate ranker
(DIR/ranker_candidates.json)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from interseg_cli.commands._common import (
    ConfigOption,
    EpisodeJobsOption,
    ExecutorOption,
    RayAddressOption,
    SetOption,
    make_executor,
    pipeline_config,
    user_errors,
)
from interseg_cli.errors import ConfigError


@user_errors
def demonstrate_cmd(
    out: Annotated[Path, typer.Option("--out", help="Output folder (resumable).")],
    episodes: Annotated[int, typer.Option("--episodes", help="Episodes per round.")] = 16,
    rounds: Annotated[
        int, typer.Option("--rounds", help="DAgger rounds (round 0: expert; then the policy trained so far).")
    ] = 3,
    seed: Annotated[int, typer.Option("--seed", help="Seed (scene seeds derive from it).")] = 0,
    objects: Annotated[str, typer.Option("--objects", help="Objects per scene, MIN-MAX.")] = "3-8",
    max_actions: Annotated[int, typer.Option("--max-actions", help="Actions per episode at most.")] = 8,
    jobs: EpisodeJobsOption = 1,
    executor: ExecutorOption = "process",
    ray_address: RayAddressOption = None,
    explore: Annotated[
        float,
        typer.Option("--explore", help="Round 0: share of uniform reachable choices mixed into the expert."),
    ] = 0.5,
    lam: Annotated[
        float | None, typer.Option("--lambda", help="L1 weight (default \\[learning] lam).")
    ] = None,
    cv: Annotated[
        int | None,
        typer.Option(
            "--cv", help="Choose lambda by K-fold CV, folds grouped by episode (default: 4 unless --lambda)."
        ),
    ] = None,
    learner: Annotated[
        str,
        typer.Option(
            "--learner", help="Policy that drives rounds 1..: ranker (the candidate ranker) | maxent."
        ),
    ] = "ranker",
    config: ConfigOption = None,
    sets: SetOption = None,
) -> None:
    """Drive simulated episodes, try every candidate at every visited state on a copy of the
    physics, label it, retrain after each round; print a summary per round."""
    from rich.console import Console

    from interseg_cli.jobs.dagger import LEARNERS, RANKER_FILE, dagger
    from interseg_cli.jobs.record import parse_objects

    if episodes < 1 or rounds < 1 or jobs < 1 or max_actions < 1:
        raise ConfigError("--episodes, --rounds, --jobs and --max-actions must be >= 1")
    if not 0.0 <= explore <= 1.0:
        raise ConfigError(f"--explore {explore}: must be in [0, 1]")
    if learner not in LEARNERS:
        raise ConfigError(f"--learner {learner!r}: choose {' or '.join(LEARNERS)}")
    if lam is not None and cv is not None:
        raise ConfigError("give either --lambda or --cv, not both")
    runner = make_executor(executor, jobs, ray_address)
    pipe = pipeline_config(config, sets)
    err = Console(stderr=True)
    weights = dagger(
        out,
        rounds=rounds,
        episodes=episodes,
        seed=seed,
        objects=parse_objects(objects),
        max_actions=max_actions,
        executor=runner,
        lam=lam,
        cv=cv,
        pipeline=pipe,
        explore=explore,
        learner=learner,
        log=lambda s: err.print(s, style="dim"),
    )
    hist = out / "dagger.json"
    if hist.exists():
        for r in json.loads(hist.read_text()):
            typer.echo(
                f"round {r['round']} ({r['driver']}): {r['episodes']} episodes, "
                f"{r['states']} states, {r['rows']} rows, chosen good "
                f"{r['chosen_good_share']:.3f}, {r['wall_s']:.0f} s"
            )
    typer.echo(f"demonstrate: weights -> {weights}, ranker -> {weights.parent / RANKER_FILE}")


def register(app: typer.Typer) -> None:
    app.command("demonstrate")(demonstrate_cmd)
