"""``drive-robot --robot ros2``: one episode of the online loop on a ROS 2 robot reached over Zenoh.

:func:`drive_ros2` connects a :class:`~interseg_cli.robot.ros2_zenoh.Ros2Robot` (router endpoint,
domain, namespace, QoS and timeouts from the run's ``pipeline.ros2``, ``connect``/``domain``
overriding it; topic profile and sync from ``pipeline``), optionally records every view and
ActionEvent, runs
:func:`~interseg_cli.jobs.drive.drive_online` and returns the drive-robot report. The recording is
closed (valid) whenever the loop returns, including an episode ended by ``stop_requested``
(Ctrl-C) or by a primitive result that did not come.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from interseg_cli.errors import ConfigError
from interseg_cli.jobs.pipeline import PipelineConfig

if TYPE_CHECKING:
    from interseg_cli.robot.ros2_zenoh import Ros2Robot

ONLINE_POLICIES = ("heuristic", "maxent", "svm", "ranker")


def drive_ros2(
    *,
    policy: str,
    seed: int,
    max_actions: int,
    record: Path | None = None,
    rrd: Path | None = None,
    weights: Path | None = None,
    adapt: bool = True,
    cloud: bool = False,
    bumblebee: bool = True,
    pipeline: PipelineConfig | None = None,
    allow_config_mismatch: bool = False,
    compression: str | None = None,
    connect: str | None = None,
    domain: int | None = None,
    on_robot: Callable[[Ros2Robot], None] | None = None,
    loop_seed: int | None = None,
) -> dict[str, Any]:
    """Run one episode (see the module docstring). ``on_robot`` receives the connected robot
    before the loop starts (the CLI uses it to turn Ctrl-C into ``robot.stop_requested``);
    ``loop_seed`` seeds the loop's choices (default ``seed``); ``pipeline``: the run's
    configuration (default: the shipped one); ``allow_config_mismatch``: apply weights trained
    under another perception/features config (a warning in the report); ``compression``: of a
    ``.bag`` ``record`` (none, bz2, lz4; default none), ``.mcap`` files are zstd."""
    from interseg_cli import __version__
    from interseg_cli.config import canonical_hash
    from interseg_cli.io.profile import load_profile
    from interseg_cli.jobs.drive import drive_online
    from interseg_cli.jobs.record import check_record_target, open_recording_writer
    from interseg_cli.robot.recording import RecordingRobot
    from interseg_cli.robot.ros2_zenoh import Ros2Robot

    if policy not in ONLINE_POLICIES:
        raise ConfigError(
            f"--robot ros2 runs the online loop: --policy must be one of "
            f"{', '.join(ONLINE_POLICIES)}, got {policy!r}"
        )
    check_record_target(record, compression)
    if weights is not None and not weights.exists():
        raise ConfigError(f"--weights {weights}: file does not exist")
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    cfg = pipeline.ros2
    if connect is not None:
        cfg = replace(cfg, connect=connect)
    if domain is not None:
        cfg = replace(cfg, domain=int(domain))
    pipeline = replace(pipeline, ros2=cfg)  # the effective configuration, as recorded
    profile = load_profile(pipeline.profile)
    robot = Ros2Robot(cfg, profile, pipeline.sync)
    writer = None
    try:
        if on_robot is not None:
            on_robot(robot)
        if record is not None:
            writer = open_recording_writer(record, pipeline, compression)
        recorder = RecordingRobot(robot, writer, cloud=cloud, bumblebee=bumblebee) if writer else None
        rep = drive_online(
            robot,
            policy=policy,
            weights=weights,
            adapt=adapt,
            max_actions=max_actions,
            seed=seed if loop_seed is None else loop_seed,
            episode=0,
            recorder=recorder,
            rrd=rrd,
            pipeline=pipeline,
            allow_config_mismatch=allow_config_mismatch,
        )
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    finally:
        robot.close()
    if writer is not None:
        writer.close()
    rep = dict(rep)
    if record is not None:
        rep["recording"] = str(record)
    labels = rep.get("labels", [])
    return {
        "interseg_version": __version__,
        "robot": "ros2",
        "policy": policy,
        "seed": seed,
        "zenoh_connect": cfg.connect,
        "domain": cfg.domain,
        "max_actions": max_actions,
        "ros2_config_hash": canonical_hash(cfg),
        "pipeline_hash": pipeline.hash(),
        "warnings": sorted(set(rep.get("warnings", []))),
        "recordings": [str(record)] if record is not None else [],
        "episodes": [rep],
        "summary": {
            "episodes": 1,
            "actions": len(rep.get("actions", [])),
            "labels_good": sum(1 for lab in labels if lab == 1),
            "labels_bad": sum(1 for lab in labels if lab == 0),
            "outcomes": {str(rep.get("outcome")): 1},
        },
    }
