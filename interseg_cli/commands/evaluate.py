"""``interseg evaluate``: the experiment the paper planned, every policy on the same scenes."""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from interseg_cli.commands._common import (
    ConfigOption,
    SetOption,
    make_executor,
    pipeline_config,
    print_warnings,
    task_progress,
    user_errors,
)
from interseg_cli.errors import ConfigError


@user_errors
def evaluate_cmd(
    episodes: Annotated[int, typer.Option("--episodes", help="Scenes per policy.")] = 10,
    policies: Annotated[str, typer.Option(
        "--policies", help="Comma-separated: static,random,heuristic,svm,maxent,maxent-fg,maxent-cand")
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
    allow_config_mismatch: Annotated[bool, typer.Option(
        "--allow-config-mismatch", help="Apply --weights/--svm-weights trained under another "
                                        "perception/features config (a warning, not an error).")] = False,
    fresh: Annotated[bool, typer.Option(
        "--fresh", help="Start over: delete the episodes and training already in --out.")] = False,
    candidate_weights: Annotated[Optional[Path], typer.Option(
        "--candidate-weights", help="maxent-cand weights (default: DAgger rounds here first).")] = None,
    dagger_rounds: Annotated[int, typer.Option(
        "--dagger-rounds", help="DAgger rounds when training the maxent-cand weights here.")] = 3,
    dagger_episodes: Annotated[int, typer.Option(
        "--dagger-episodes", help="Counterfactual episodes per DAgger round.")] = 16,
    counterfactual: Annotated[bool, typer.Option(
        "--counterfactual", help="Instead of the study: judge the policies at the states the "
        "--drivers visit, every candidate labelled by simulation -> DIR/counterfactual.json.")] = False,
    drivers: Annotated[str, typer.Option(
        "--drivers", help="--counterfactual: policies that drive the episodes: maxent-cand, "
        "maxent, random, random-cand, heuristic, expert.")] = "maxent-cand,maxent,random",
) -> None:
    """Run every policy on the same simulated scenes; write results.parquet, summary.json,
    report.md and PNG plots to --out (with --counterfactual: the counterfactual diagnostic)."""
    from rich.console import Console

    from interseg_cli.commands.drive_robot import parse_objects
    from interseg_cli.jobs import study as ex
    from interseg_cli.jobs.drive import check_weights_config
    from interseg_cli.learning.weights import load_weights
    from interseg_cli.eval import report as rp

    if episodes < 1 or jobs < 1 or max_actions < 1:
        raise ConfigError("--episodes, --jobs and --max-actions must be >= 1")
    runner = make_executor(executor, jobs, ray_address)
    names = ex.parse_policies(policies)
    lo_hi = parse_objects(objects)
    for flag, path in (("--weights", weights), ("--svm-weights", svm_weights),
                       ("--config", config), ("--candidate-weights", candidate_weights)):
        if path is not None and not path.exists():
            raise ConfigError(f"{flag} {path}: file does not exist")
    pipe = pipeline_config(config, sets)
    for wp in (weights, svm_weights):
        if wp is not None:
            print_warnings(check_weights_config(load_weights(wp), pipe, str(wp), allow_config_mismatch))
    err = Console(stderr=True)
    if counterfactual:
        _counterfactual(out, drivers=drivers, episodes=episodes, seed=seed, objects=lo_hi,
                        max_actions=max_actions, jobs=jobs, weights=weights,
                        candidate_weights=candidate_weights, pipeline=pipe, err=err)
        return
    asked = ex.job_settings(episodes=episodes, policies=names, objects=lo_hi, seed=seed,
                            max_actions=max_actions, weights=str(weights) if weights else None,
                            svm_weights=str(svm_weights) if svm_weights else None,
                            noise=not no_noise, config=str(config) if config else None,
                            set=list(sets or []), train_episodes=train_episodes)
    if candidate_weights is not None:
        asked["candidate_weights"] = str(candidate_weights)
    elif any(p in ex.NEEDS_CANDIDATES for p in names):
        asked["dagger"] = {"rounds": dagger_rounds, "episodes": dagger_episodes}
    ex.claim_study_dir(out, ex.study_manifest(asked, pipe), fresh=fresh)
    t0 = time.perf_counter()
    if any(p in ex.NEEDS_CANDIDATES for p in names) and candidate_weights is None:
        err.print(f"evaluate: DAgger, {dagger_rounds} rounds of {dagger_episodes} counterfactual "
                  "episodes for the maxent-cand weights")
        candidate_weights = ex.train_candidate_weights(
            out, rounds=dagger_rounds, episodes=dagger_episodes, seed=seed, objects=lo_hi,
            max_actions=max_actions, jobs=jobs, pipeline=pipe,
            log=lambda s: err.print(s, style="dim"))
    need_me = any(p in ex.NEEDS_MAXENT for p in names) and weights is None
    need_svm = any(p in ex.NEEDS_SVM for p in names) and svm_weights is None
    if need_me or need_svm:
        err.print(f"evaluate: training weights on {train_episodes} demonstration episodes")
        me, sv = ex.train_weights(out, episodes=train_episodes, seed=seed, objects=lo_hi,
                                  max_actions=max_actions, pipeline=pipe,
                                  log=lambda s: err.print(s, style="dim"), executor=runner)
        weights = weights or me
        svm_weights = svm_weights or sv
    plan = ex.plan_jobs(names, episodes, seed=seed, objects=lo_hi, max_actions=max_actions,
                        weights=str(weights) if weights else None,
                        svm_weights=str(svm_weights) if svm_weights else None, noise=not no_noise,
                        pipeline=pipe, allow_config_mismatch=allow_config_mismatch,
                        candidate_weights=str(candidate_weights) if candidate_weights else None)
    with task_progress("episodes", len(plan)) as progress:
        task = progress.add_task("", total=len(plan))
        rows = ex.run_jobs(plan, out, executor=runner,
                           on_done=lambda job, row: progress.advance(task))
    settings = ex.job_settings(episodes=episodes, policies=names, objects=lo_hi, seed=seed,
                               max_actions=max_actions, weights=str(weights) if weights else None,
                               svm_weights=str(svm_weights) if svm_weights else None,
                               noise=not no_noise, config=str(config) if config else None,
                               set=list(sets or []), pipeline_hash=pipe.hash())
    rp.write_results(rows, out, settings)
    summary = rp.summarize(rows, names, max_actions=max_actions)
    rp.write_summary(out, summary, settings)
    plots = rp.write_plots(rows, names, out, max_actions=max_actions)
    command = "interseg evaluate " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    wall = time.perf_counter() - t0
    rp.write_report(out, summary, settings, command, wall, plots)
    typer.echo(f"evaluate: {summary['episodes']} episodes, {summary['interactions']} interactions "
               f"in {wall / 60:.1f} min -> {out / 'report.md'}")
    for p in names:
        s = summary["policies"][p]
        typer.echo(f"  {p:10s} actions {s['actions']['mean']:.2f}  overlap F after "
                   f"{s['overlap_f_after']['mean']:.3f}  singulated {s['singulated_after']['mean']:.3f}")


DRIVERS = {  # name -> (policy, action space of its choice, Gibbs mode override)
    "maxent-cand": ("maxent", "candidates", "greedy"),
    "maxent": ("maxent", "max_degree_vertex", None),
    "random": ("random", "max_degree_vertex", None),
    "random-cand": ("random", "candidates", None),
    "heuristic": ("heuristic", "max_degree_vertex", None),
    "expert": ("expert", "candidates", None),
}


def _counterfactual(out: Path, *, drivers: str, episodes: int, seed: int,
                    objects: tuple[int, int], max_actions: int, jobs: int, weights: Path | None,
                    candidate_weights: Path | None, pipeline: Any, err: Any) -> None:
    """``evaluate --counterfactual``: the diagnostic on the study's evaluation scenes."""
    from interseg_cli.jobs import study as ex
    from interseg_cli.jobs.counterfactual import run_diagnostic

    names = [d.strip() for d in drivers.split(",") if d.strip()]
    bad = [d for d in names if d not in DRIVERS]
    if not names or bad:
        raise ConfigError(f"--drivers {drivers!r}: choose from {', '.join(DRIVERS)}")
    if "maxent-cand" in names and candidate_weights is None:
        raise ConfigError("--drivers maxent-cand needs --candidate-weights W.json "
                          "(from `interseg demonstrate`)")
    if "maxent" in names and weights is None:
        raise ConfigError("--drivers maxent needs --weights W.json (the paper-mode weights)")
    scenes = [ex.scene_seed(ex.EVAL_STREAM, seed, k) for k in range(episodes)]
    rep = run_diagnostic(out, drivers=[(d, *DRIVERS[d]) for d in names], scenes=scenes,
                         objects=objects, max_actions=max_actions,
                         candidate_weights=candidate_weights, paper_weights=weights, jobs=jobs,
                         pipeline=pipeline, log=lambda s: err.print(s, style="dim"))
    typer.echo(f"evaluate --counterfactual: {out / 'counterfactual.json'}")
    pooled = rep.get("pooled", {})
    for name in sorted(pooled):
        r = pooled[name]
        auc = r.get("within_state_auc")
        typer.echo(f"  {name:26s} good {r.get('good_share') or float('nan'):.3f}  touching "
                   f"{r.get('touching_share') or float('nan'):.3f}  within-state AUC "
                   f"{'-' if auc is None else f'{auc:.3f}'}  states {r.get('states')}")


def register(app: typer.Typer) -> None:
    app.command("evaluate")(evaluate_cmd)
