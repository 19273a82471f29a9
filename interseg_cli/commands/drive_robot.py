"""``interseg drive-robot``: parse the options, run :func:`interseg_cli.jobs.record.run_episodes`,
write the report, print the summary."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated, Optional

import typer

from interseg_cli.atomic import atomic_path
from interseg_cli.commands._common import (
    AllowMismatchOption,
    ConfigOption,
    SetOption,
    pipeline_config,
    print_warnings,
    user_errors,
)
from interseg_cli.errors import ConfigError
from interseg_cli.jsonsafe import jsonable
from interseg_cli.outputs import check_outputs
from interseg_cli.robot.errors import RobotError
from interseg_cli.seeds import check_seed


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
    allow_config_mismatch: AllowMismatchOption = False,
    compression: Annotated[Optional[str], typer.Option(
        "--compression", help="Chunk compression of a .bag --record: none (default, like rosbag "
                              "record), bz2 or lz4.")] = None,
) -> None:
    """Run simulated episodes with a policy, record them, print a summary."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from interseg_cli.jobs.record import episode_rrd, parse_objects, run_episodes

    if robot != "sim":
        raise RobotError(f"--robot {robot!r} is not available (only 'sim'; a lab's own robot plugs in "
                         "through interseg_cli.robot.protocol.Robot)")
    if record_dir is not None and record is not None:
        raise ConfigError("give either --record-dir DIR or --record OUT.mcap, not both")
    check_seed(seed)
    if rrd is not None and rrd.suffix != ".rrd":
        raise ConfigError(f"--rrd {rrd}: the file name must end in .rrd")
    rrds = None
    if rrd is not None:
        rrds = [rrd] if episodes == 1 else [episode_rrd(rrd, k) for k in range(max(episodes, 0))]
    check_outputs(inputs={"--weights": weights, "--config": config},
                  files={"--record": record, "--report": report, "--rrd": rrds},
                  dirs={"--record-dir": record_dir})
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
