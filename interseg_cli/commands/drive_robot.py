"""``interseg drive-robot``: run episodes on the simulated robot and record them.

``expert`` and ``random`` are the ground-truth demonstrators of :mod:`interseg_cli.robot.demonstrators`
(labels 1/0 from the ground-truth outcome); ``heuristic`` and ``maxent`` run the online loop of
:mod:`interseg_cli.jobs.drive`. Each episode goes to ``--record-dir/episode_<seed>_<k>.mcap`` or
all episodes to one ``--record`` file (``.mcap`` ROS2 or ``.bag`` ROS1).
"""

from __future__ import annotations

import contextlib

import json
import os
import re
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from interseg_cli.atomic import atomic_path
from interseg_cli.commands._common import ConfigOption, SetOption, pipeline_config, print_warnings, user_errors
from interseg_cli.errors import ConfigError
from interseg_cli.robot.errors import RobotError
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.jsonsafe import jsonable
from interseg_cli.seeds import derive_seed, derived_rng

POLICIES = ("expert", "random", "heuristic", "maxent", "svm")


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
    progress: Any = None,
    compression: str | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` episodes under ``pipeline`` and return the report (see
    docs/cli/drive-robot.md)."""

    from interseg_cli import __version__
    from interseg_cli.config import canonical_hash
    from interseg_cli.jobs.drive import drive_online
    from interseg_cli.robot.recording import RecordingRobot
    from interseg_cli.robot.sim_robot import SimRobot
    from interseg_cli.robot.demonstration import make_policy, run_demo_episode

    if policy not in POLICIES:
        raise ConfigError(f"--policy {policy!r} is not one of {', '.join(POLICIES)}")
    if episodes < 1 or max_actions < 0:
        raise ConfigError("--episodes must be >= 1 and --max-actions >= 0")
    if record is not None and record.suffix not in (".mcap", ".bag"):
        raise ConfigError(f"--record {record}: must end in .mcap or .bag")
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    online = policy in ("heuristic", "maxent", "svm")
    if policy in ("maxent", "svm") and weights is None:
        raise ConfigError(f"--policy {policy} needs --weights W.json (from `interseg train-maxent`)")
    if weights is not None and not weights.exists():
        raise ConfigError(f"--weights {weights}: file does not exist")
    cfg = pipeline.sim
    if not motion_frames:
        from dataclasses import replace

        cfg = replace(cfg, motion_frames=False)
    from interseg_cli.io.writer import RecordingWriter

    if compression is not None and (record is None or record.suffix != ".bag"):
        raise ConfigError("--compression applies to a .bag --record (.mcap files are zstd)")
    if compression not in (None, "none", "bz2", "lz4"):
        raise ConfigError(f"--compression {compression!r} is not one of none, bz2, lz4")

    def open_writer(path: Path) -> RecordingWriter:
        return RecordingWriter(path, compression=compression if path.suffix == ".bag" else None,
                               metadata={"pipeline_hash": pipeline.hash(),
                                         "pipeline": pipeline.to_toml()})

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
            ep_rrd = rrd if (rrd is None or episodes == 1) else rrd.with_name(f"{rrd.stem}_{k}{rrd.suffix}")
            step_task = progress.add_task(f"episode {k}", total=max_actions) if progress is not None else None
            try:
                if online:
                    rep = drive_online(robot, policy=policy, weights=weights, adapt=adapt,
                                       max_actions=max_actions, seed=s, episode=k, recorder=recorder,
                                       rrd=ep_rrd, pipeline=pipeline,
                                       allow_config_mismatch=allow_config_mismatch)
                else:
                    rng = derived_rng(seed, k, 1)
                    viz = None
                    if ep_rrd is not None:
                        from interseg_cli.viz.rerun_log import RerunLog

                        viz = RerunLog(ep_rrd, recording_id=f"{policy}-{seed}-{k}")
                    with viz if viz is not None else contextlib.nullcontext():
                        rep = run_demo_episode(
                            robot, make_policy(policy, cfg.table_center[2]), max_actions=max_actions, rng=rng,
                            episode=k, recorder=recorder, viz=viz,
                            on_step=(lambda i: progress.advance(step_task)) if progress is not None else None,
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
            if progress is not None:
                progress.remove_task(step_task)
                progress.advance(task)
    except BaseException:
        if shared is not None:
            shared.abort()
        raise
    if shared is not None:
        shared.close()
        files.append(str(record))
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
        "episodes": reports,
        "summary": {
            "episodes": len(reports),
            "actions": sum(len(r.get("actions", [])) for r in reports),
            "labels_good": sum(1 for lab in labels if lab == 1),
            "labels_bad": sum(1 for lab in labels if lab == 0),
            "outcomes": {o: sum(1 for r in reports if r.get("outcome") == o)
                         for o in sorted({str(r.get("outcome")) for r in reports})},
        },
    }


@user_errors
def drive_robot_cmd(
    robot: Annotated[str, typer.Option("--robot", help="Robot to drive (sim: the MuJoCo simulator).")] = "sim",
    policy: Annotated[str, typer.Option("--policy", help="expert | random (ground-truth demonstrators) | heuristic | maxent | svm (online loop)")] = "expert",
    episodes: Annotated[int, typer.Option("--episodes", help="Number of episodes.")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the run (scenes, policies, noise).")] = 0,
    objects: Annotated[Optional[str], typer.Option(
        "--objects", help="Objects per scene, MIN-MAX (default: the \\[sim] table, 3-8).")] = None,
    max_actions: Annotated[int, typer.Option("--max-actions", help="Actions per episode at most.")] = 10,
    record_dir: Annotated[Optional[Path], typer.Option(
        "--record-dir", help="Write episode_<seed>_<k>.mcap per episode here.")] = None,
    record: Annotated[Optional[Path], typer.Option(
        "--record", help="Write all episodes to one recording (.mcap ROS2 or .bag ROS1).")] = None,
    rrd: Annotated[Optional[Path], typer.Option("--rrd", help="Rerun .rrd log of the episode(s).")] = None,
    report: Annotated[Optional[Path], typer.Option("--report", help="JSON report to write.")] = None,
    weights: Annotated[Optional[Path], typer.Option("--weights", help="Weights JSON (maxent).")] = None,
    no_adapt: Annotated[bool, typer.Option("--no-adapt", help="maxent: no feature-gradient update.")] = False,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal depth (no sensor noise).")] = False,
    cloud: Annotated[bool, typer.Option("--cloud", help="Also record PointCloud2.")] = False,
    no_bumblebee: Annotated[bool, typer.Option("--no-bumblebee", help="Do not record the Bumblebee2.")] = False,
    no_motion_frames: Annotated[bool, typer.Option(
        "--no-motion-frames", help="Record only the settled views, no 10 Hz frames during primitives.")] = False,
    config: ConfigOption = None,
    sets: SetOption = None,
    allow_config_mismatch: Annotated[bool, typer.Option(
        "--allow-config-mismatch", help="Apply weights trained under another perception/features "
                                        "config (a warning instead of an error).")] = False,
    compression: Annotated[Optional[str], typer.Option(
        "--compression", help="Chunk compression of a .bag --record: none (default, like rosbag "
                              "record), bz2 or lz4.")] = None,
) -> None:
    """Run simulated episodes with a policy, record them, print a summary."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    if robot != "sim":
        raise RobotError(f"--robot {robot!r} is not available (only 'sim'; a lab's own robot plugs in "
                         "through interseg_cli.robot.protocol.Robot)")
    if record_dir is not None and record is not None:
        raise ConfigError("give either --record-dir DIR or --record OUT.mcap, not both")
    os.environ.setdefault("MUJOCO_GL", "egl")
    lo_hi = parse_objects(objects) if objects is not None else None
    err = Console(stderr=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err, transient=True, disable=not err.is_terminal) as progress:
        result = run_episodes(
            policy=policy, episodes=episodes, seed=seed, objects=lo_hi, max_actions=max_actions,
            record_dir=record_dir, record=record, rrd=rrd, weights=weights, adapt=not no_adapt,
            noise=not no_noise, cloud=cloud, bumblebee=not no_bumblebee, motion_frames=not no_motion_frames,
            pipeline=pipeline_config(config, sets), allow_config_mismatch=allow_config_mismatch,
            progress=progress, compression=compression,
        )
    print_warnings(result["warnings"])
    if report is not None:
        with atomic_path(report) as tmp:
            tmp.write_text(json.dumps(jsonable(result), indent=2, allow_nan=False))
            umask = os.umask(0)
            os.umask(umask)
            tmp.chmod(0o666 & ~umask)  # mkstemp makes 0600; a report is an ordinary file
    s = result["summary"]
    typer.echo(f"{s['episodes']} episode(s), {s['actions']} action(s), labels good/bad "
               f"{s['labels_good']}/{s['labels_bad']}, outcomes {s['outcomes']}")
    for f in result["recordings"]:
        typer.echo(f"recorded {f}")


def register(app: typer.Typer) -> None:
    app.command("drive-robot")(drive_robot_cmd)
