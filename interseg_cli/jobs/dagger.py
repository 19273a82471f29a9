"""DAgger rounds of counterfactual demonstrations -> candidate-space max-ent weights and the
candidate ranker.

Round 0 is driven by the counterfactual expert mixed with uniform reachable choices; round r > 0
by the learned policy trained on rounds 0..r-1 (``learner``: the candidate ranker, default, or the
max-ent policy; sampled, so it visits the states it would visit itself, mistakes included).
After every round the per-primitive L1 max-ent models are refitted on all rows collected so far
(reachable candidates only: the policies never choose the others), and the ranker too when it
drives the next round. Each round's rows are kept in ``DIR/round<r>.parquet``, its weights in
``DIR/weights_round<r>.json`` and its ranker in ``DIR/ranker_round<r>.json``, so an interrupted
run resumes at the first missing file; the last weights are copied to
``DIR/weights_candidates.json`` and the ranker fitted on every round to
``DIR/ranker_candidates.json``. Scene seeds come from their own stream, disjoint from the study's
training and evaluation scenes.
"""

from __future__ import annotations

import functools
import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from interseg_cli.errors import ConfigError
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.ranker import RankerParams
from interseg_cli.learning.table import reachable_rows

if TYPE_CHECKING:
    from interseg_cli.executor import Executor

DEMO_STREAM = 0xCF13
LEARNERS = ("maxent", "ranker")
WEIGHTS_FILE = "weights_candidates.json"
RANKER_FILE = "ranker_candidates.json"


def demo_seed(seed: int, k: int) -> int:
    """Scene seed of counterfactual demonstration episode ``k`` of run ``seed``."""
    return int(np.random.SeedSequence([DEMO_STREAM, int(seed), int(k)]).generate_state(1)[0])


def collect_round(
    path: Path,
    *,
    driver: str,
    weights: Path | None,
    episodes: int,
    first: int,
    seed: int,
    objects: tuple[int, int],
    max_actions: int,
    executor: Executor | None,
    round_: int,
    pipeline: PipelineConfig,
    layout: list[dict[str, Any]],
    explore: float = 0.0,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run ``episodes`` counterfactual episodes (scene indices ``first..``) and write the rows."""
    from interseg_cli.jobs.demonstrate import DemoJob, run_demo_jobs
    from interseg_cli.learning.table import write_table
    from interseg_cli.online.demonstrate import rows_table

    plan = [
        DemoJob(
            episode=first + k,
            scene_seed=demo_seed(seed, first + k),
            driver=driver,
            objects=(int(objects[0]), int(objects[1])),
            max_actions=max_actions,
            weights=str(weights) if weights else None,
            round=round_,
            pipeline=pipeline,
            explore=explore if driver == "expert" else 0.0,
        )
        for k in range(episodes)
    ]
    t0 = time.perf_counter()
    done = [0]

    def progress(job: DemoJob, summary: dict[str, Any]) -> None:
        done[0] += 1
        log(
            f"round {round_} ({driver}): episode {done[0]}/{episodes}, {summary['rows']} rows, "
            f"chosen good {summary['chosen_good']}"
        )

    rows, summaries = run_demo_jobs(plan, executor=executor, on_done=progress)
    write_table(
        rows_table(
            rows,
            layout,
            {"round": round_, "driver": driver, "seed": seed, "feature_config_hash": pipeline.feature_hash()},
        ),
        path,
    )
    chosen = [g for s in summaries for g in s["chosen_good"] if g >= 0]
    return {
        "round": round_,
        "driver": driver,
        "episodes": episodes,
        "rows": len(rows),
        "states": len(chosen),
        "chosen_good_share": float(np.mean(chosen)) if chosen else None,
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def dagger(
    out: Path,
    *,
    rounds: int,
    episodes: int,
    seed: int,
    objects: tuple[int, int],
    max_actions: int,
    executor: Executor | None = None,
    lam: float | None = None,
    cv: int | None = None,
    pipeline: PipelineConfig | None = None,
    explore: float = 0.5,
    learner: str = "ranker",
    ranker: RankerParams | None = None,
    log: Callable[[str], None] = print,
) -> Path:
    """Run the rounds (``episodes`` per round, on ``executor``; default: this process) and
    return the final weights path (the ranker is beside it, :data:`RANKER_FILE`). Round 0's
    expert takes a uniform reachable candidate with probability ``explore``; ``learner`` drives
    the later rounds; ``ranker``: the ranker's hyper-parameters (default :class:`RankerParams`
    with the run's seed). Neither ``lam`` nor ``cv``: lambda by 4-fold CV grouped by episode
    (the 151-d candidate models need more regularisation than the config lambda of the paper's
    112-d ones)."""
    from interseg_cli.features.vector import candidate_layout
    from interseg_cli.learning.table import read_table
    from interseg_cli.learning.train import train

    if learner not in LEARNERS:
        raise ConfigError(f"DAgger learner {learner!r}: choose {' or '.join(LEARNERS)}")
    if lam is None and cv is None:
        cv = 4
    ranker = ranker if ranker is not None else RankerParams(seed=seed)
    out.mkdir(parents=True, exist_ok=True)
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    layout = candidate_layout(pipeline.features).to_list()
    cfg = pipeline.learning
    history: list[dict[str, Any]] = []
    weights: Path | None = None
    driving: Path | None = None  # the model file of the learned driver
    provenance = {"pipeline_hash": pipeline.hash(), "feature_config_hash": pipeline.feature_hash()}

    @functools.lru_cache(maxsize=1)  # the weights and the ranker of a round read the same rows
    def all_rows(r: int) -> pa.Table:
        tables = [read_table(out / f"round{i}.parquet") for i in range(r + 1)]
        return reachable_rows(pa.concat_tables(tables, promote_options="default"))

    for r in range(rounds):
        rows_path = out / f"round{r}.parquet"
        if not rows_path.exists():
            history.append(
                collect_round(
                    rows_path,
                    driver="expert" if r == 0 else learner,
                    weights=driving,
                    episodes=episodes,
                    first=r * episodes,
                    seed=seed,
                    objects=objects,
                    max_actions=max_actions,
                    executor=executor,
                    round_=r,
                    pipeline=pipeline,
                    layout=layout,
                    explore=explore,
                    log=log,
                )
            )
        w_path = out / f"weights_round{r}.json"
        if not w_path.exists():
            table = all_rows(r)
            w = train(
                table,
                lam=lam,
                cv=cv,
                seed=seed,
                config=cfg,
                groups="episode",
                provenance=provenance,
            )
            w.training["dagger_round"] = r
            w.save(w_path)
            log(f"round {r}: trained on {table.num_rows} reachable candidates -> {w_path}")
        weights = driving = w_path
        if learner == "ranker" and r < rounds - 1:  # it drives the next round
            driving = fit_round_ranker(out, r, all_rows, ranker, provenance, log)
    assert weights is not None
    final = out / WEIGHTS_FILE
    shutil.copyfile(weights, final)
    last = rounds - 1
    ranked = out / RANKER_FILE
    ranked.unlink(missing_ok=True)
    try:
        shutil.copyfile(fit_round_ranker(out, last, all_rows, ranker, provenance, log), ranked)
    except LearningError as err:
        # too few states with an order to rank (tiny runs): the weights still stand
        log(f"round {last}: no ranker ({err})")
    if history:
        (out / "dagger.json").write_text(json.dumps(history, indent=1) + "\n")
    return final


def fit_round_ranker(
    out: Path,
    r: int,
    rows: Callable[[int], pa.Table],
    params: RankerParams,
    provenance: dict[str, Any],
    log: Callable[[str], None],
) -> Path:
    """``DIR/ranker_round<r>.json``: the ranker fitted on rounds 0..r (kept when it exists)."""
    from interseg_cli.learning.ranker import fit_ranker

    path = out / f"ranker_round{r}.json"
    if not path.exists():
        table = rows(r)
        model = fit_ranker(table, params, provenance=provenance)
        model.training["dagger_round"] = r
        model.save(path)
        log(f"round {r}: ranker on {model.training['states']} ordered states -> {path}")
    return path


def read_rows(paths: list[Path]) -> pa.Table:
    """All rounds' rows in one table."""
    return pa.concat_tables([pq.read_table(p) for p in paths], promote_options="default")
