"""Episodes on the simulated robot, recorded: the job of ``interseg drive-robot``.

``expert`` and ``random`` are the ground-truth demonstrators of
:mod:`interseg_cli.robot.demonstrators` (labels from :mod:`interseg_cli.groundtruth.outcome`);
``heuristic``, ``maxent`` and ``svm`` run the online loop (:func:`interseg_cli.jobs.drive.drive_online`).
Each episode goes to ``record_dir/episode_<seed>_<k>.mcap`` or all episodes to one ``record``
file (``.mcap`` ROS2 or ``.bag`` ROS1), with the pipeline config and its hash in the metadata.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from interseg_cli.errors import ConfigError
from interseg_cli.jobs.drive import drive_online
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.seeds import derive_seed, derived_rng

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID

    from interseg_cli.io.writer import RecordingWriter

POLICIES = ("expert", "random", "heuristic", "maxent", "svm", "ranker")


def _advancer(progress: Progress | None, task: TaskID | None) -> Callable[[int], None] | None:
    """A step callback advancing ``task`` of ``progress`` (None without a progress display)."""
    if progress is None or task is None:
        return None
    return lambda i: progress.advance(task)


def parse_objects(text: str) -> tuple[int, int]:
    """``"3-8"`` -> (3, 8); ``"5"`` -> (5, 5)."""
    m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", text)
    if not m:
        raise ConfigError(f"--objects {text!r}: expected MIN-MAX, e.g. 3-8")
    lo = int(m.group(1))
    hi = int(m.group(2)) if m.group(2) else lo
    if not 1 <= lo <= hi <= 20:
        raise ConfigError(f"--objects {text!r}: need 1 <= MIN <= MAX <= 20")
    return lo, hi


def episode_seed(seed: int, k: int) -> int:
    """Scene seed of episode ``k`` of a run seeded ``seed`` (independent streams per episode)."""
    return derive_seed(seed, k)


def episode_rrd(rrd: Path, k: int) -> Path:
    """The Rerun log of episode ``k`` of a run of several episodes: ``<stem>_<k>.rrd``."""
    return rrd.with_name(f"{rrd.stem}_{k}{rrd.suffix}")


def check_record_target(record: Path | None, compression: str | None) -> None:
    """Refuse a ``--record`` path that is not ``.mcap``/``.bag`` and a ``--compression`` that is
    unknown or given for anything but a ``.bag`` recording (ConfigError)."""
    if record is not None and record.suffix not in (".mcap", ".bag"):
        raise ConfigError(f"--record {record}: must end in .mcap or .bag")
    if compression is not None and (record is None or record.suffix != ".bag"):
        raise ConfigError("--compression applies to a .bag --record (.mcap files are zstd)")
    if compression not in (None, "none", "bz2", "lz4"):
        raise ConfigError(f"--compression {compression!r} is not one of none, bz2, lz4")


def open_recording_writer(path: Path, pipeline: PipelineConfig, compression: str | None) -> RecordingWriter:
    """A RecordingWriter for ``path`` whose metadata carries the pipeline and its hash
    (``compression`` applies to ``.bag`` files; ``.mcap`` chunks are zstd)."""
    from interseg_cli.io.writer import RecordingWriter

    return RecordingWriter(
        path,
        compression=compression if path.suffix == ".bag" else None,
        metadata={"pipeline_hash": pipeline.hash(), "pipeline": pipeline.to_toml()},
    )


def run_episodes(
    *,
    policy: str,
    episodes: int,
    seed: int,
    objects: tuple[int, int] | None,
    max_actions: int,
    record_dir: Path | None = None,
    record: Path | None = None,
    rrd: Path | None = None,
    weights: Path | None = None,
    adapt: bool = True,
    noise: bool = True,
    cloud: bool = False,
    bumblebee: bool = True,
    motion_frames: bool = True,
    pipeline: PipelineConfig | None = None,
    allow_config_mismatch: bool = False,
    progress: Progress | None = None,
    carry_weights: bool = False,
    weights_out: Path | None = None,
    compression: str | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` episodes under ``pipeline`` and return the report (see
    docs/cli/drive-robot.md). ``carry_weights``: one online session over all episodes (the
    adapted weights and the estimator's buffer carried from one episode to the next);
    ``weights_out``: where the session's final weights are written."""

    from interseg_cli import __version__
    from interseg_cli.config import canonical_hash
    from interseg_cli.robot.demonstration import make_policy, run_demo_episode
    from interseg_cli.robot.recording import RecordingRobot
    from interseg_cli.robot.sim_robot import SimRobot

    if policy not in POLICIES:
        raise ConfigError(f"--policy {policy!r} is not one of {', '.join(POLICIES)}")
    if episodes < 1 or max_actions < 0:
        raise ConfigError("--episodes must be >= 1 and --max-actions >= 0")
    check_record_target(record, compression)
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    online = policy in ("heuristic", "maxent", "svm", "ranker")
    if policy in ("maxent", "svm") and weights is None:
        raise ConfigError(f"--policy {policy} needs --weights W.json (from `interseg train-maxent`)")
    if policy == "ranker" and weights is None:
        raise ConfigError("--policy ranker needs --weights R.json (a ranker from `interseg demonstrate`)")
    if weights is not None and not weights.exists():
        raise ConfigError(f"--weights {weights}: file does not exist")
    if (carry_weights or weights_out is not None) and not (policy in ("maxent", "svm", "ranker") and adapt):
        raise ConfigError(
            "--carry-weights / --weights-out need the online update: --policy maxent or svm "
            "(no --no-adapt), or --policy ranker --adapt"
        )
    session = None
    if policy in ("maxent", "svm", "ranker") and adapt:
        from interseg_cli.learning.ranker import load_ranker
        from interseg_cli.learning.weights import load_weights
        from interseg_cli.online.session import Session

        assert weights is not None
        start = (
            load_ranker(weights).residual_weights(str(weights))
            if policy == "ranker"
            else load_weights(weights)
        )
        session = Session.start(start, pipeline.online, carry=carry_weights)
    cfg = pipeline.sim
    if not motion_frames:
        from dataclasses import replace

        cfg = replace(cfg, motion_frames=False)

    def open_writer(path: Path) -> RecordingWriter:
        return open_recording_writer(path, pipeline, compression)

    shared = open_writer(record) if record is not None else None
    reports: list[dict[str, Any]] = []
    files: list[str] = []
    task = progress.add_task("episodes", total=episodes) if progress is not None else None
    try:
        for k in range(episodes):
            s = episode_seed(seed, k)
            robot = SimRobot(s, objects=objects, config=cfg, noise=noise, episode=k)
            writer = shared
            path = None
            if record_dir is not None:
                path = record_dir / f"episode_{seed}_{k}.mcap"
                writer = open_writer(path)
            recorder = RecordingRobot(robot, writer, cloud=cloud, bumblebee=bumblebee) if writer else None
            ep_rrd = rrd if (rrd is None or episodes == 1) else episode_rrd(rrd, k)
            step_task = progress.add_task(f"episode {k}", total=max_actions) if progress is not None else None
            try:
                if online:
                    rep = drive_online(
                        robot,
                        policy=policy,
                        weights=weights,
                        adapt=adapt,
                        max_actions=max_actions,
                        seed=s,
                        episode=k,
                        recorder=recorder,
                        rrd=ep_rrd,
                        pipeline=pipeline,
                        allow_config_mismatch=allow_config_mismatch,
                        session=session,
                    )
                else:
                    rng = derived_rng(seed, k, 1)
                    viz = None
                    if ep_rrd is not None:
                        from interseg_cli.viz.rerun_log import RerunLog

                        viz = RerunLog(ep_rrd, recording_id=f"{policy}-{seed}-{k}")
                    with viz if viz is not None else contextlib.nullcontext():
                        rep = run_demo_episode(
                            robot,
                            make_policy(policy, cfg.table_center[2]),
                            max_actions=max_actions,
                            rng=rng,
                            episode=k,
                            recorder=recorder,
                            viz=viz,
                            on_step=_advancer(progress, step_task),
                        )
                    if viz is not None:
                        rep["rrd"] = str(ep_rrd)
            except BaseException:
                if writer is not None and writer is not shared:
                    writer.abort()
                raise
            finally:
                robot.close()
            if writer is not None and writer is not shared:
                writer.close()
                files.append(str(path))
            rep = dict(rep)
            rep.setdefault("episode", k)
            rep["scene_seed"] = s
            if path is not None:
                rep["recording"] = str(path)
            reports.append(rep)
            if progress is not None and step_task is not None and task is not None:
                progress.remove_task(step_task)
                progress.advance(task)
    except BaseException:
        if shared is not None:
            shared.abort()
        raise
    if shared is not None:
        shared.close()
        files.append(str(record))
    if weights_out is not None and session is not None:
        session.save(weights_out)
    labels = [lab for r in reports for lab in r.get("labels", [])]
    return {
        "interseg_version": __version__,
        "policy": policy,
        "seed": seed,
        "objects": list(objects if objects is not None else cfg.objects),
        "max_actions": max_actions,
        "noise": noise,
        "sim_config_hash": canonical_hash(cfg),
        "pipeline_hash": pipeline.hash(),
        "warnings": sorted({w for r in reports for w in r.get("warnings", [])}),
        "recordings": files,
        "carry_weights": bool(carry_weights),
        "weights_out": None if weights_out is None else str(weights_out),
        "episodes": reports,
        "summary": {
            "episodes": len(reports),
            "actions": sum(len(r.get("actions", [])) for r in reports),
            "labels_good": sum(1 for lab in labels if lab == 1),
            "labels_bad": sum(1 for lab in labels if lab == 0),
            "outcomes": {
                o: sum(1 for r in reports if r.get("outcome") == o)
                for o in sorted({str(r.get("outcome")) for r in reports})
            },
        },
    }
