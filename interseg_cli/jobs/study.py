"""The job of ``interseg evaluate``, the experiment of the paper's Section VI-B in simulation:
every policy on the same scenes.

One job = one (policy, scene) episode on a fresh :class:`~interseg_cli.robot.sim_robot.SimRobot`,
run through the online loop (``static`` only perceives the first view), as a task of an
:class:`~interseg_cli.executor.Executor` (process pool or Ray). Each finished job is written to
``DIR/episodes/<policy>/<k>.json`` at once (by the calling process), so an interrupted study
resumes where it stopped; ``results.parquet`` is assembled from those files in a fixed order, so
the same seed gives the same table whatever ``--jobs`` or ``--executor`` is.

With ``carry`` (``evaluate --carry-weights``), the adapting policies' episodes form one session
each: episode k starts from the weights and estimator state episode k - 1 ended with, so a
session is one task that runs its episodes in order; its state after each episode is
``DIR/episodes/<policy>/session.json`` (the adapted weights with the trajectory of updates),
from which an interrupted (or retried) session resumes. ``shift`` names the test scenes'
distribution (:mod:`interseg_cli.sim.shifts`); the weights are always trained on the default one.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from interseg_cli.atomic import atomic_path
from interseg_cli.errors import ConfigError
from interseg_cli.eval.errors import EvalError
from interseg_cli.executor import Executor, run_tasks
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.seeds import derive_seed

if TYPE_CHECKING:
    from interseg_cli.learning.weights import Weights
    from interseg_cli.online.config import OnlineConfig
    from interseg_cli.online.session import Session
    from interseg_cli.sim.config import SimConfig

POLICIES: tuple[str, ...] = (
    "static",
    "random",
    "heuristic",
    "svm",
    "maxent",
    "maxent-fg",
    "maxent-cand",
    "maxent-cand-fg",
    "ranker-cand",
    "ranker-cand-fg",
)
NEEDS_MAXENT = {"maxent", "maxent-fg"}
NEEDS_SVM = {"svm"}
NEEDS_CANDIDATE_WEIGHTS = {"maxent-cand", "maxent-cand-fg"}
NEEDS_RANKER = {"ranker-cand", "ranker-cand-fg"}
NEEDS_CANDIDATES = NEEDS_CANDIDATE_WEIGHTS | NEEDS_RANKER  # the candidate action space
# the online update on (ranker-cand-fg: a linear residual on the ranker's score); sessions with
# --carry-weights
ADAPTING = {"maxent-fg", "maxent-cand-fg", "ranker-cand-fg"}
ADAPTED = {
    "maxent-fg": "maxent",
    "maxent-cand": "maxent",
    "maxent-cand-fg": "maxent",
    "ranker-cand": "ranker",
    "ranker-cand-fg": "ranker",
}
CANDIDATE_MODE = "greedy"  # maxent-cand, ranker-cand: the highest-scoring reachable candidate (paper: argmax)
# Scene seeds of training and evaluation come from disjoint SeedSequence streams.
TRAIN_STREAM = 0x7EA1
EVAL_STREAM = 0xE7A1

SEG_KEYS = (
    "overlap_p",
    "overlap_r",
    "overlap_f",
    "boundary_p",
    "boundary_r",
    "boundary_f",
    "f75",
    "singulated",
)


def scene_seed(stream: int, seed: int, k: int) -> int:
    """Scene seed of episode ``k`` in ``stream`` (TRAIN_STREAM or EVAL_STREAM) of run ``seed``."""
    return derive_seed(stream, seed, k)


def parse_policies(text: str) -> list[str]:
    """``"static,random"`` -> ["static", "random"], validated against :data:`POLICIES`."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    bad = [p for p in names if p not in POLICIES]
    if not names or bad:
        raise ConfigError(f"--policies {text!r}: choose from {', '.join(POLICIES)}")
    return list(dict.fromkeys(names))


@dataclass(frozen=True)
class EpisodeJob:
    """One episode of the study (picklable for the process pool)."""

    policy: str
    episode: int
    scene_seed: int
    objects: tuple[int, int]
    max_actions: int
    weights: str | None
    noise: bool = True
    pipeline: PipelineConfig = field(default_factory=PipelineConfig)
    allow_config_mismatch: bool = False
    shift: str = "none"
    carry: bool = False  # part of a session: weights carried from the previous episode

    def path(self, out: Path) -> Path:
        return out / "episodes" / self.policy / f"{self.episode:04d}.json"


def session_path(out: Path, policy: str) -> Path:
    """Where the session of ``policy`` (carried weights) keeps its state."""
    return out / "episodes" / policy / "session.json"


def _online_config(job: EpisodeJob) -> OnlineConfig:
    """The ``[online]`` table of the job: the candidate action space (greedy) for maxent-cand,
    maxent-cand-fg and ranker-cand, else the pipeline's."""
    from interseg_cli.online.config import ActionSpace, PolicyMode

    cfg = job.pipeline.online
    if job.policy in NEEDS_CANDIDATES:
        cfg = replace(cfg, action_space=ActionSpace.CANDIDATES, mode=PolicyMode(CANDIDATE_MODE))
    return cfg


def _sim_config(job: EpisodeJob) -> SimConfig:
    """The job's ``[sim]`` table under its shift."""
    from interseg_cli.sim.shifts import apply_shift

    return apply_shift(job.shift, job.pipeline.sim)


def _seg(d: dict[str, Any] | None, key: str) -> float:
    if not d or d.get(key) is None:
        return float("nan")
    return float(d[key])


def _static_episode(job: EpisodeJob) -> dict[str, Any]:
    """No action at all: the segmentation of the first view."""
    from interseg_cli.eval.metrics import segmentation_against_truth
    from interseg_cli.jobs.drive import as_recorded, perception_backend
    from interseg_cli.robot.sim_robot import SimRobot

    backend = perception_backend(job.pipeline, with_features=False)
    with SimRobot(
        job.scene_seed, objects=job.objects, config=_sim_config(job), noise=job.noise, bumblebee=False
    ) as robot:
        # the view as the online policies perceive it (depth quantised as recorded), so every
        # policy's first-view segmentation of a scene is the same
        obs = as_recorded(robot.observe(bumblebee=False))
        n_objects = robot.n_objects
    scene = backend.perceive(obs)
    seg = segmentation_against_truth(scene, obs)
    return {
        "n_objects": n_objects,
        "steps": [],
        "stopped_because": "static",
        "segmentation": {"before": seg, "after": seg},
    }


def _online_episode(job: EpisodeJob, session: Session | None = None) -> dict[str, Any]:
    from interseg_cli.jobs.drive import drive_online
    from interseg_cli.robot.sim_robot import SimRobot

    policy = ADAPTED.get(job.policy, job.policy)
    pipeline = replace(job.pipeline, online=_online_config(job))
    # perception reads the Xtion only: the Bumblebee2 is never rendered in the study
    with SimRobot(
        job.scene_seed, objects=job.objects, config=_sim_config(job), noise=job.noise, bumblebee=False
    ) as robot:
        rep = drive_online(
            robot,
            policy=policy,
            weights=Path(job.weights) if job.weights else None,
            adapt=job.policy in ADAPTING,
            max_actions=job.max_actions,
            seed=job.scene_seed,
            episode=job.episode,
            recorder=None,
            rrd=None,
            pipeline=pipeline,
            allow_config_mismatch=job.allow_config_mismatch,
            session=session,
        )
        rep["n_objects"] = robot.n_objects
    return rep


def _rate(values: Sequence[Any]) -> float:
    v = [float(x) for x in values if x is not None]
    return sum(v) / len(v) if v else float("nan")


def run_episode(job: EpisodeJob, session: Session | None = None) -> dict[str, Any]:
    """Run one job (``session``: the carried weights of a maxent-fg session) and return its
    flat result row (plus per-step traces)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    t0 = time.perf_counter()
    rep = _static_episode(job) if job.policy == "static" else _online_episode(job, session)
    return episode_row(job, rep, time.perf_counter() - t0)


def episode_row(job: EpisodeJob, rep: dict[str, Any], wall: float) -> dict[str, Any]:
    """The flat result row (plus per-step traces) of one episode's report ``rep``."""
    seg = rep.get("segmentation") or {}
    before, after = seg.get("before"), seg.get("after")
    steps = rep.get("steps", [])
    row: dict[str, Any] = {
        "policy": job.policy,
        "episode": job.episode,
        "scene_seed": job.scene_seed,
        "n_objects": int(rep.get("n_objects", 0)),
        "actions": len(steps),
        "stopped_because": str(rep.get("stopped_because")),
        "shift": job.shift,
        "carry": bool(job.carry),
        "wall_s": wall,
    }
    for k in SEG_KEYS:
        row[f"{k}_before"] = _seg(before, k)
        row[f"{k}_after"] = _seg(after, k)
    for k in ("edge_rigid_precision", "edges_between_objects", "edges"):
        row[f"{k}_before"] = _seg(before, k)
        row[f"{k}_after"] = _seg(after, k)
    row["all_singulated"] = bool(after.get("all_singulated", False)) if after else False
    row["action_efficiency"] = (
        row["n_objects"] / row["actions"] if row["all_singulated"] and row["actions"] > 0 else float("nan")
    )
    # Per-step traces: segmentation F after each action, rewards, weight changes.
    row["overlap_f_trace"] = [_seg(before, "overlap_f")] + [
        _seg(s.get("segmentation"), "overlap_f") for s in steps
    ]
    row["singulated_trace"] = [_seg(before, "singulated")] + [
        _seg(s.get("segmentation"), "singulated") for s in steps
    ]
    row["reward_trace"] = [float((s.get("reward") or {}).get("observed") or 0.0) for s in steps]
    row["delta_norm_trace"] = [float((s.get("reward") or {}).get("delta_norm") or 0.0) for s in steps]
    row["weight_change_trace"] = [float(s.get("weight_change") or 0.0) for s in steps]
    row["primitives"] = [str(s.get("executed")) for s in steps]
    # ground-truth label of each executed action (-1: unknown) and every reward reading
    labels = [int(a.get("label", -1)) for a in rep.get("actions", [])]
    row["label_trace"] = [float(x) for x in (labels + [-1] * len(steps))[: len(steps)]]
    from interseg_cli.online.progress import READINGS

    for name in READINGS:
        row[f"reading_{name}_trace"] = [float((s.get("readings") or {}).get(name) or 0.0) for s in steps]
    row["reading_paper_trace"] = [float((s.get("reward") or {}).get("observed") or 0.0) for s in steps]
    diag = [s.get("diagnostics") or {} for s in steps]
    row["decision_changed_trace"] = [
        float(d["decision_changed"]) if "decision_changed" in d else float("nan") for d in diag
    ]
    row["policy_tv_trace"] = [float(d.get("policy_tv", float("nan"))) for d in diag]
    cosines = [(s.get("update") or {}).get("label_cosine") for s in steps]
    row["label_cosine_trace"] = [float("nan") if c is None else float(c) for c in cosines]
    row["decision_changed_share"] = _rate([d.get("decision_changed") for d in diag])
    first = next(
        (i + 1 for i, s in enumerate(steps) if (s.get("segmentation") or {}).get("all_singulated")), None
    )
    if before and before.get("all_singulated"):
        first = 0
    row["actions_to_singulate"] = float(first) if first is not None else float("nan")
    return row


def save_row(job: EpisodeJob, out: Path, row: dict[str, Any]) -> None:
    """Write one finished episode's row to ``out/episodes/<policy>/<k>.json`` (atomically)."""
    with atomic_path(job.path(out), suffix=".json") as tmp:
        tmp.write_text(json.dumps(row, default=float) + "\n")


def plan_jobs(
    policies: Sequence[str],
    episodes: int,
    *,
    seed: int,
    objects: tuple[int, int],
    max_actions: int,
    weights: str | None,
    svm_weights: str | None,
    noise: bool = True,
    pipeline: PipelineConfig | None = None,
    allow_config_mismatch: bool = False,
    candidate_weights: str | None = None,
    shift: str = "none",
    carry: bool = False,
    candidate_ranker: str | None = None,
) -> list[EpisodeJob]:
    """Every (policy, scene) job, scenes shared by all policies; ``carry``: the adapting
    policies' (maxent-fg, maxent-cand-fg) episodes form one session each (weights carried in
    episode order)."""
    jobs = []
    for k in range(episodes):
        s = scene_seed(EVAL_STREAM, seed, k)
        for p in policies:
            w = (
                weights
                if p in NEEDS_MAXENT
                else svm_weights
                if p in NEEDS_SVM
                else candidate_weights
                if p in NEEDS_CANDIDATE_WEIGHTS
                else candidate_ranker
                if p in NEEDS_RANKER
                else None
            )
            jobs.append(
                EpisodeJob(
                    p,
                    k,
                    s,
                    (objects[0], objects[1]),
                    max_actions,
                    w,
                    noise,
                    pipeline if pipeline is not None else PipelineConfig(),
                    allow_config_mismatch,
                    shift,
                    carry and p in ADAPTING,
                )
            )
    return jobs


@dataclass(frozen=True)
class SessionTask:
    """One session's episodes (in episode order) as one task of the executor."""

    jobs: tuple[EpisodeJob, ...]
    out: str


def run_task(task: EpisodeJob | SessionTask) -> dict[str, Any] | list[dict[str, Any]]:
    """An executor task: one episode's row, or a session's rows (saved as it goes)."""
    if isinstance(task, SessionTask):
        return _run_session(list(task.jobs), task.out)
    return run_episode(task)


def adapted_weights(job: EpisodeJob) -> Weights:
    """The offline weights an adapting job starts from: its weights file, or for the ranker's
    policies the ranker's zero residual (:meth:`~interseg_cli.learning.ranker.Ranker.residual_weights`)."""
    from interseg_cli.learning.ranker import load_ranker
    from interseg_cli.learning.weights import load_weights

    assert job.weights is not None
    if job.policy in NEEDS_RANKER:
        return load_ranker(job.weights).residual_weights(job.weights)
    return load_weights(job.weights)


def _run_session(jobs: Sequence[EpisodeJob], out: str) -> list[dict[str, Any]]:
    """Run one session's jobs in episode order, carrying the weights; resumes from the session
    state of the last finished episode. Returns the rows in the order of ``jobs``."""
    from interseg_cli.online.session import Session

    outp = Path(out)
    first = jobs[0]
    cfg = _online_config(first)
    state = session_path(outp, first.policy)
    if state.exists():
        session = Session.resume(state, cfg)
    else:
        assert first.weights is not None
        session = Session.start(adapted_weights(first), cfg, carry=True)
    done = set(session.episodes)
    rows = []
    for job in sorted(jobs, key=lambda j: j.episode):
        p = job.path(outp)
        if job.episode in done and p.exists():
            rows.append(json.loads(p.read_text()))
            continue
        row = run_episode(job, session)
        save_row(job, outp, row)
        session.save(state)
        rows.append(row)
        print(
            f"session {job.policy}: episode {job.episode} done ({len(rows)}/{len(jobs)})",
            file=sys.stderr,
            flush=True,
        )
    by_episode = {r["episode"]: r for r in rows}
    return [by_episode[j.episode] for j in jobs]


def run_jobs(
    jobs: Sequence[EpisodeJob],
    out: Path,
    *,
    n_jobs: int = 1,
    executor: Executor | None = None,
    on_done: Callable[[EpisodeJob, dict[str, Any] | None], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the jobs not yet in ``out`` (resumable) on ``executor`` (default: a local pool of
    ``n_jobs`` processes) and return all rows in job order.

    Each episode's row is saved by this process as soon as its task finishes, so an interrupted
    study resumes where it stopped, whichever executor ran it. An episode that fails twice is
    reported by name (EvalError) after the others ran; its row is missing, so rerunning the
    command retries only the failed ones.
    """
    rows: dict[int, dict[str, Any]] = {}
    todo: list[tuple[int, EpisodeJob]] = []
    sessions: dict[str, list[tuple[int, EpisodeJob]]] = {}
    for i, job in enumerate(jobs):
        if job.carry:  # a session: its own resume rule, run in order in one worker
            sessions.setdefault(job.policy, []).append((i, job))
            continue
        p = job.path(out)
        if p.exists():
            try:
                rows[i] = json.loads(p.read_text())
                if on_done:
                    on_done(job, None)
                continue
            except json.JSONDecodeError:
                p.unlink()
        todo.append((i, job))
    members = list(sessions.values())

    def done(k: int, result: Any) -> None:
        if k < len(members):  # a session: it saved its own rows, in order
            for (i, job), row in zip(members[k], result):
                rows[i] = row
                if on_done:
                    on_done(job, row)
            return
        i, job = todo[k - len(members)]
        save_row(job, out, result)
        rows[i] = result
        if on_done:
            on_done(job, result)

    tasks: list[EpisodeJob | SessionTask] = [SessionTask(tuple(j for _, j in m), str(out)) for m in members]
    tasks += [job for _, job in todo]
    names = [f"{m[0][1].policy} session ({len(m)} episodes)" for m in members]
    names += [f"{job.policy} episode {job.episode} (scene {job.scene_seed})" for _, job in todo]
    runner = executor or Executor("process", max(1, n_jobs))
    report = run_tasks(run_task, tasks, names=names, executor=runner, on_done=done)
    if report.failures:
        raise EvalError(report.failure_summary("episode") + "; rerun to retry them")
    return [rows[i] for i in range(len(jobs))]


def train_weights(
    out: Path,
    *,
    episodes: int,
    seed: int,
    objects: tuple[int, int],
    max_actions: int,
    pipeline: PipelineConfig | None = None,
    log: Callable[[str], None] = print,
    families: Sequence[str] | None = None,
    executor: Executor | None = None,
) -> tuple[Path, Path]:
    """Train max-ent and SVM weights from expert demonstrations on training scenes (disjoint
    from the evaluation scenes): the record, extract, label and train jobs, in this process,
    under ``pipeline`` (written to ``train/pipeline.toml``); returns (maxent, svm) paths.
    ``families``: the object families of the training scenes (default: the pipeline's
    ``[sim]`` ones)."""
    from interseg_cli.jobs.extract import extract_features
    from interseg_cli.jobs.label import label_table
    from interseg_cli.jobs.record import run_episodes
    from interseg_cli.jobs.train import train_weights_file

    pipeline = pipeline if pipeline is not None else PipelineConfig()
    if families:
        pipeline = replace(pipeline, sim=replace(pipeline.sim, families=tuple(families)))
    train = out / "train"
    maxent, svm = train / "weights_maxent.json", train / "weights_svm.json"
    if maxent.exists() and svm.exists():
        return maxent, svm
    demos = train / "demos"
    with atomic_path(train / "pipeline.toml") as tmp:
        tmp.write_text(pipeline.to_toml())
    train_seed = scene_seed(TRAIN_STREAM, seed, 0) % 1_000_000
    for policy, n in (("expert", episodes - episodes // 3), ("random", episodes // 3)):
        # a resumed study reuses the demonstrations of a policy that has all of them
        if n > 0 and len(list((demos / policy).glob("episode_*.mcap"))) < n:
            log(f"training: {n} {policy} demonstration episode(s)")
            # features need the settled views only; with the Bumblebee2, whose image the
            # online episodes' colour features come from too
            run_episodes(
                policy=policy,
                episodes=n,
                seed=train_seed + (policy == "random"),
                objects=objects,
                max_actions=max_actions,
                record_dir=demos / policy,
                motion_frames=False,
                pipeline=pipeline,
            )
    recs = sorted(str(p) for p in demos.glob("*/*.mcap"))
    log(f"training: features of {len(recs)} recording(s)")
    extract_features(recs, train / "features.parquet", pipeline, executor=executor or Executor("process", 2))
    label_table(
        train / "features.parquet", train / "labeled.parquet", pipeline, mode="ground-truth", overwrite=True
    )
    # The config lambda, not --cv: on demonstration sets this small, 3-fold CV picks a lambda
    # that zeroes every max-ent weight (a bias-only policy); see docs/cli/train-maxent.md.
    log("training: max-ent and SVM weights")
    train_weights_file(train / "labeled.parquet", maxent, pipeline, seed=seed)
    train_weights_file(train / "labeled.parquet", svm, pipeline, learner="svm", seed=seed)
    return maxent, svm


@dataclass
class StudyResult:
    """What :func:`run_study` wrote: the summary (see :func:`interseg_cli.eval.report.summarize`),
    the wall time in seconds and the warnings to print."""

    summary: dict[str, Any]
    policies: list[str]
    wall_s: float
    warnings: list[str]


def run_study(
    out: Path,
    pipe: PipelineConfig,
    *,
    episodes: int,
    policies: str,
    objects: str,
    seed: int,
    jobs: int,
    max_actions: int,
    weights: Path | None,
    svm_weights: Path | None,
    train_episodes: int,
    no_noise: bool,
    config_path: Path | None,
    overrides: Sequence[str],
    fresh: bool,
    allow_config_mismatch: bool,
    command: str,
    executor: Executor | None = None,
    log: Callable[[str], None] = print,
    on_plan: Callable[[int], None] | None = None,
    on_done: Callable[[EpisodeJob, dict[str, Any] | None], None] | None = None,
    candidate_weights: Path | None = None,
    dagger_rounds: int = 3,
    dagger_episodes: int = 16,
    shift: str = "none",
    carry_weights: bool = False,
    candidate_ranker: Path | None = None,
    dagger_learner: str = "ranker",
) -> StudyResult:
    """Every policy on the same simulated scenes under ``pipe``: claim ``out`` (resume or
    refuse another study), train the weights when none are given, run the episodes (``jobs``
    worker processes), then write results.parquet, summary.json, the PNG plots and report.md.
    ``config_path``/``overrides`` are recorded with the settings; ``command`` in the report.
    ``shift``: the test scenes' distribution (:mod:`interseg_cli.sim.shifts`; the weights are
    trained on its training families); ``carry_weights``: the adapting policies run as one
    session each; ``candidate_weights``: the maxent-cand weights and ``candidate_ranker`` the
    ranker-cand ranker (default: from ``dagger_rounds`` DAgger rounds of ``dagger_episodes``
    counterfactual episodes, run here first; ``dagger_learner`` drives their rounds 1..)."""
    from interseg_cli.eval import report as rp
    from interseg_cli.jobs.drive import check_weights_config
    from interseg_cli.jobs.record import parse_objects
    from interseg_cli.learning.weights import load_weights
    from interseg_cli.sim.shifts import get_shift

    if episodes < 1 or jobs < 1 or max_actions < 1:
        raise ConfigError("--episodes, --jobs and --max-actions must be >= 1")
    names = parse_policies(policies)
    from interseg_cli.jobs.dagger import LEARNERS

    if dagger_learner not in LEARNERS:
        raise ConfigError(f"--dagger-learner {dagger_learner!r}: choose {' or '.join(LEARNERS)}")
    shifted = get_shift(shift)
    lo_hi = parse_objects(objects)
    for flag, p in (
        ("--weights", weights),
        ("--svm-weights", svm_weights),
        ("--config", config_path),
        ("--candidate-weights", candidate_weights),
        ("--candidate-ranker", candidate_ranker),
    ):
        if p is not None and not p.exists():
            raise ConfigError(f"{flag} {p}: file does not exist")
    warnings: list[str] = []
    for p in (weights, svm_weights):
        if p is not None:
            warnings += check_weights_config(load_weights(p), pipe, str(p), allow_config_mismatch)
    # recorded only when not the default, so a default study's manifest (and resume) is unchanged
    variant: dict[str, Any] = {}
    if shift != "none":
        variant["shift"] = shift
    if carry_weights:
        variant["carry_weights"] = True

    def settings_of(weights: Path | None, svm_weights: Path | None, **more: Any) -> dict[str, Any]:
        """The study's settings with these weights: what the manifest records as asked and
        summary.json as run."""
        return job_settings(
            episodes=episodes,
            policies=names,
            objects=lo_hi,
            seed=seed,
            max_actions=max_actions,
            weights=str(weights) if weights else None,
            svm_weights=str(svm_weights) if svm_weights else None,
            noise=not no_noise,
            config=str(config_path) if config_path else None,
            set=list(overrides),
            **more,
        )

    asked = settings_of(weights, svm_weights, train_episodes=train_episodes, **variant)
    need_cw = any(p in NEEDS_CANDIDATE_WEIGHTS for p in names) and candidate_weights is None
    need_rk = any(p in NEEDS_RANKER for p in names) and candidate_ranker is None
    if candidate_weights is not None:
        asked["candidate_weights"] = str(candidate_weights)
    if candidate_ranker is not None:
        asked["candidate_ranker"] = str(candidate_ranker)
    if need_cw or need_rk:
        asked["dagger"] = {"rounds": dagger_rounds, "episodes": dagger_episodes}
        asked["dagger"]["learner"] = dagger_learner
    claim_study_dir(out, study_manifest(asked, pipe), fresh=fresh)
    t0 = time.perf_counter()
    # the training scenes of every learner leave out the shift's held-out families
    train_pipe = (
        replace(pipe, sim=replace(pipe.sim, families=tuple(shifted.train_families)))
        if shifted.train_families
        else pipe
    )
    if need_cw or need_rk:
        log(
            f"evaluate: DAgger, {dagger_rounds} rounds of {dagger_episodes} counterfactual "
            "episodes for the candidate-space weights and ranker"
        )
        from interseg_cli.jobs.dagger import RANKER_FILE, dagger

        # candidate-space max-ent weights and ranker from DAgger rounds of counterfactual
        # demonstrations on their own scene stream (disjoint from the evaluation scenes)
        dagger_weights = dagger(
            out / "train" / "dagger",
            rounds=dagger_rounds,
            episodes=dagger_episodes,
            seed=seed,
            objects=lo_hi,
            max_actions=max_actions,
            executor=executor if executor is not None else Executor(workers=jobs),
            pipeline=train_pipe,
            learner=dagger_learner,
            log=log,
        )
        candidate_weights = candidate_weights if candidate_weights is not None else dagger_weights
        if candidate_ranker is None:
            candidate_ranker = dagger_weights.parent / RANKER_FILE
            if need_rk and not candidate_ranker.exists():
                raise EvalError(
                    f"{candidate_ranker.parent}: the DAgger rows hold too few states with both a good "
                    "and a bad candidate to fit the ranker of ranker-cand; raise --dagger-episodes"
                )
    need_me = any(p in NEEDS_MAXENT for p in names) and weights is None
    need_svm = any(p in NEEDS_SVM for p in names) and svm_weights is None
    if need_me or need_svm:
        log(f"evaluate: training weights on {train_episodes} demonstration episodes")
        me, sv = train_weights(
            out,
            episodes=train_episodes,
            seed=seed,
            objects=lo_hi,
            max_actions=max_actions,
            pipeline=pipe,
            log=log,
            executor=executor,
            families=shifted.train_families,
        )
        weights = weights or me
        svm_weights = svm_weights or sv
    plan = plan_jobs(
        names,
        episodes,
        seed=seed,
        objects=lo_hi,
        max_actions=max_actions,
        weights=str(weights) if weights else None,
        svm_weights=str(svm_weights) if svm_weights else None,
        noise=not no_noise,
        pipeline=pipe,
        allow_config_mismatch=allow_config_mismatch,
        shift=shift,
        carry=carry_weights,
        candidate_weights=str(candidate_weights) if candidate_weights else None,
        candidate_ranker=str(candidate_ranker) if candidate_ranker else None,
    )
    if on_plan is not None:
        on_plan(len(plan))
    rows = run_jobs(plan, out, executor=executor, n_jobs=jobs, on_done=on_done)
    settings = settings_of(weights, svm_weights, pipeline_hash=pipe.hash(), **variant)
    rp.write_results(rows, out, settings)
    summary = rp.summarize(rows, names, max_actions=max_actions)
    rp.write_summary(out, summary, settings)
    plots = rp.write_plots(rows, names, out, max_actions=max_actions)
    wall = time.perf_counter() - t0
    rp.write_report(out, summary, settings, command, wall, plots)
    return StudyResult(summary, names, wall, warnings)


def job_settings(**kwargs: Any) -> dict[str, Any]:
    """The settings recorded in summary.json (so the study can be rerun exactly)."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in kwargs.items()}


MANIFEST = "study.json"


def study_manifest(settings: dict[str, Any], pipeline: PipelineConfig) -> dict[str, Any]:
    """What a study's results depend on: its settings (without ``jobs``) and the hash of the
    effective pipeline config it runs with (``--config`` plus ``--set``), so a resumed study
    never mixes episodes of two pipelines."""
    return {
        "settings": {k: v for k, v in settings.items() if k != "jobs"},
        "pipeline_hash": pipeline.hash(),
    }


def claim_study_dir(out: Path, manifest: dict[str, Any], *, fresh: bool = False) -> None:
    """Make ``out`` the folder of the study ``manifest`` describes: a new folder, or one left
    by the same study (resume). A folder holding another study is refused (one-line error)
    unless ``fresh``, which deletes its episodes, training and results first."""
    import shutil

    from interseg_cli.errors import ConfigError

    path = out / MANIFEST
    if path.exists() and not fresh:
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError:
            old = None
        if old != manifest:
            what = (
                "pipeline config"
                if old and old.get("settings") == manifest["settings"]
                else "settings or pipeline config"
            )
            raise ConfigError(
                f"{out}: holds a study run with different {what}; resuming would mix "
                f"the two (pass --fresh to start it over, or choose another --out)"
            )
    elif not path.exists() and not fresh and (out / "episodes").exists():
        raise ConfigError(
            f"{out}: holds episodes of an unrecorded study; pass --fresh to start it "
            f"over, or choose another --out"
        )
    if fresh:
        for sub in ("episodes", "train"):
            shutil.rmtree(out / sub, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))
    tmp.replace(path)


__all__ = [
    "POLICIES",
    "study_manifest",
    "claim_study_dir",
    "MANIFEST",
    "EpisodeJob",
    "plan_jobs",
    "run_jobs",
    "run_episode",
    "train_weights",
    "parse_policies",
    "scene_seed",
    "job_settings",
]
