"""``interseg drive-robot``: parse the options, run :func:`interseg_cli.jobs.record.run_episodes`
(``--robot sim``) or :func:`interseg_cli.jobs.drive_ros2.drive_ros2` (``--robot ros2``), write the
report, print the summary."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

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

if TYPE_CHECKING:
    from interseg_cli.robot.ros2_zenoh import Ros2Robot


@user_errors
def drive_robot_cmd(
    robot: Annotated[
        str,
        typer.Option(
            "--robot",
            help="Robot to drive: sim (the MuJoCo simulator in this process) | ros2 (a ROS 2 robot over Zenoh).",
        ),
    ] = "sim",
    policy: Annotated[
        str,
        typer.Option(
            "--policy",
            help="expert | random (ground-truth demonstrators) | heuristic | maxent | svm | ranker (online loop; "
            "ranker: the candidate ranker of `interseg demonstrate`, in the candidate action space)",
        ),
    ] = "expert",
    episodes: Annotated[int, typer.Option("--episodes", help="Number of episodes.")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the run (scenes, policies, noise).")] = 0,
    objects: Annotated[
        Optional[str],
        typer.Option("--objects", help="Objects per scene, MIN-MAX (default: the \\[sim] table, 3-8)."),
    ] = None,
    max_actions: Annotated[int, typer.Option("--max-actions", help="Actions per episode at most.")] = 10,
    record_dir: Annotated[
        Optional[Path], typer.Option("--record-dir", help="Write episode_<seed>_<k>.mcap per episode here.")
    ] = None,
    record: Annotated[
        Optional[Path],
        typer.Option("--record", help="Write all episodes to one recording (.mcap ROS2 or .bag ROS1)."),
    ] = None,
    rrd: Annotated[Optional[Path], typer.Option("--rrd", help="Rerun .rrd log of the episode(s).")] = None,
    report: Annotated[Optional[Path], typer.Option("--report", help="JSON report to write.")] = None,
    weights: Annotated[
        Optional[Path], typer.Option("--weights", help="Weights JSON (maxent, svm) or ranker JSON (ranker).")
    ] = None,
    no_adapt: Annotated[bool, typer.Option("--no-adapt", help="maxent: no feature-gradient update.")] = False,
    adapt_ranker: Annotated[
        bool,
        typer.Option(
            "--adapt", help="ranker: adapt a linear residual on the ranker's score online (off by default)."
        ),
    ] = False,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal depth (no sensor noise).")] = False,
    cloud: Annotated[bool, typer.Option("--cloud", help="Also record PointCloud2.")] = False,
    no_bumblebee: Annotated[
        bool, typer.Option("--no-bumblebee", help="Do not record the Bumblebee2.")
    ] = False,
    no_motion_frames: Annotated[
        bool,
        typer.Option(
            "--no-motion-frames", help="Record only the settled views, no 10 Hz frames during primitives."
        ),
    ] = False,
    config: ConfigOption = None,
    sets: SetOption = None,
    allow_config_mismatch: AllowMismatchOption = False,
    carry_weights: Annotated[
        bool,
        typer.Option(
            "--carry-weights",
            help="maxent/svm: keep the adapted weights (and the estimator's buffer) "
            "from one episode to the next (a session).",
        ),
    ] = False,
    weights_out: Annotated[
        Optional[Path],
        typer.Option(
            "--weights-out", help="Write the adapted weights at the end, with the trajectory of updates."
        ),
    ] = None,
    compression: Annotated[
        Optional[str],
        typer.Option(
            "--compression",
            help="Chunk compression of a .bag --record: none (default, like rosbag record), bz2 or lz4.",
        ),
    ] = None,
    zenoh_connect: Annotated[
        Optional[str],
        typer.Option(
            "--zenoh-connect",
            help="--robot ros2: Zenoh router endpoint (default: \\[ros2] connect, tcp/127.0.0.1:7447).",
        ),
    ] = None,
    domain: Annotated[
        Optional[int],
        typer.Option("--domain", help="--robot ros2: ROS_DOMAIN_ID (default: \\[ros2] domain, 0)."),
    ] = None,
) -> None:
    """Run simulated episodes with a policy, record them, print a summary."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from interseg_cli.jobs.record import episode_rrd, parse_objects, run_episodes

    if robot not in ("sim", "ros2"):
        raise RobotError(
            f"--robot {robot!r} is not available (sim or ros2; a lab's own robot plugs in "
            "through interseg_cli.robot.protocol.Robot)"
        )
    if record_dir is not None and record is not None:
        raise ConfigError("give either --record-dir DIR or --record OUT.mcap, not both")
    check_seed(seed)
    if adapt_ranker and policy != "ranker":
        raise ConfigError("--adapt applies to --policy ranker (maxent and svm adapt unless --no-adapt)")
    adapt = adapt_ranker if policy == "ranker" else not no_adapt
    if rrd is not None and rrd.suffix != ".rrd":
        raise ConfigError(f"--rrd {rrd}: the file name must end in .rrd")
    rrds = None
    if rrd is not None:
        rrds = [rrd] if episodes == 1 else [episode_rrd(rrd, k) for k in range(max(episodes, 0))]
    check_outputs(
        inputs={"--weights": weights, "--config": config},
        files={"--record": record, "--report": report, "--rrd": rrds, "--weights-out": weights_out},
        dirs={"--record-dir": record_dir},
    )
    if robot == "ros2":
        if objects is not None or no_noise or no_motion_frames:
            raise ConfigError("--objects, --no-noise and --no-motion-frames apply to --robot sim only")
        if carry_weights or weights_out is not None:
            raise ConfigError(
                "--carry-weights and --weights-out apply to --robot sim only (a ROS 2 run is one episode)"
            )
        result = _drive_ros2(
            policy=policy,
            episodes=episodes,
            seed=seed,
            max_actions=max_actions,
            record_dir=record_dir,
            record=record,
            rrd=rrd,
            weights=weights,
            adapt=adapt,
            cloud=cloud,
            bumblebee=not no_bumblebee,
            pipeline=pipeline_config(config, sets),
            allow_config_mismatch=allow_config_mismatch,
            compression=compression,
            connect=zenoh_connect,
            domain=domain,
        )
        _finish(result, report)
        return
    if zenoh_connect is not None or domain is not None:
        raise ConfigError("--zenoh-connect and --domain apply to --robot ros2 only")
    os.environ.setdefault("MUJOCO_GL", "egl")
    lo_hi = parse_objects(objects) if objects is not None else None
    err = Console(stderr=True)
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err,
        transient=True,
        disable=not err.is_terminal,
    ) as progress:
        result = run_episodes(
            policy=policy,
            episodes=episodes,
            seed=seed,
            objects=lo_hi,
            max_actions=max_actions,
            record_dir=record_dir,
            record=record,
            rrd=rrd,
            weights=weights,
            adapt=adapt,
            noise=not no_noise,
            cloud=cloud,
            bumblebee=not no_bumblebee,
            motion_frames=not no_motion_frames,
            pipeline=pipeline_config(config, sets),
            allow_config_mismatch=allow_config_mismatch,
            progress=progress,
            carry_weights=carry_weights,
            weights_out=weights_out,
            compression=compression,
        )
    _finish(result, report)


def _finish(result: dict[str, Any], report: Path | None) -> None:
    """Print the warnings, write the JSON report (atomically) and print the summary."""
    print_warnings(result["warnings"])
    if report is not None:
        with atomic_path(report) as tmp:
            tmp.write_text(json.dumps(jsonable(result), indent=2, allow_nan=False))
            umask = os.umask(0)
            os.umask(umask)
            tmp.chmod(0o666 & ~umask)  # mkstemp makes 0600; a report is an ordinary file
    s = result["summary"]
    typer.echo(
        f"{s['episodes']} episode(s), {s['actions']} action(s), labels good/bad "
        f"{s['labels_good']}/{s['labels_bad']}, outcomes {s['outcomes']}"
    )
    for f in result["recordings"]:
        typer.echo(f"recorded {f}")


def _drive_ros2(*, episodes: int, record_dir: Path | None, seed: int, **kw: Any) -> dict[str, Any]:
    """One episode on a ROS 2 robot; the first Ctrl-C stops it after the current primitive."""
    import signal

    from interseg_cli.jobs.drive_ros2 import drive_ros2
    from interseg_cli.jobs.record import episode_seed

    if episodes != 1:
        raise ConfigError(
            "--robot ros2 runs one episode (the lab resets the scene between runs): --episodes 1"
        )
    if record_dir is not None:
        raise ConfigError("--robot ros2 records with --record OUT.mcap (one episode), not --record-dir")
    previous = signal.getsignal(signal.SIGINT)

    def on_robot(robot: Ros2Robot) -> None:
        def stop(signum: int, frame: Any) -> None:
            if robot.stop_requested:  # a second Ctrl-C aborts at once
                signal.signal(signal.SIGINT, previous)
                raise KeyboardInterrupt
            robot.stop_requested = True
            typer.echo("stopping after the current primitive (Ctrl-C again to abort)", err=True)

        signal.signal(signal.SIGINT, stop)

    try:
        return drive_ros2(seed=seed, loop_seed=episode_seed(seed, 0), on_robot=on_robot, **kw)
    finally:
        signal.signal(signal.SIGINT, previous)


def register(app: typer.Typer) -> None:
    app.command("drive-robot")(drive_robot_cmd)
