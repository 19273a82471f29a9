"""``interseg sim-node``: the MuJoCo robot as a ROS 2-style node over Zenoh.

Serves :class:`interseg_cli.robot.sim_node.SimNode` until Ctrl-C / SIGTERM (finishing the
primitive being executed) or ``--max-requests``; see docs/cli/sim-node.md.
"""

from __future__ import annotations

import os
import threading
from dataclasses import replace
from typing import Annotated, Any

import typer

from interseg_cli.commands._common import (
    ConfigOption,
    SetOption,
    pipeline_config,
    user_errors,
)
from interseg_cli.errors import ConfigError


@user_errors
def sim_node_cmd(
    seed: Annotated[int, typer.Option("--seed", help="Seed of the run: the scene is drive-robot's episode 0 of this seed.")] = 0,
    objects: Annotated[str | None, typer.Option(
        "--objects", help="Objects per scene, MIN-MAX (default: the \\[sim] table, 3-8).")] = None,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal depth (no sensor noise).")] = False,
    zenoh_connect: Annotated[str | None, typer.Option(
        "--zenoh-connect", help="Zenoh router endpoint (default: \\[ros2] connect, tcp/127.0.0.1:7447).")] = None,
    router: Annotated[str | None, typer.Option(
        "--router", help="Also be the Zenoh router, listening on this endpoint (e.g. tcp/127.0.0.1:7447); "
                         "then --zenoh-connect defaults to it.")] = None,
    domain: Annotated[int | None, typer.Option("--domain", help="ROS_DOMAIN_ID (default: \\[ros2] domain, 0).")] = None,
    node_name: Annotated[str, typer.Option("--node-name", help="Name of the node.")] = "interseg_sim",
    idle_rate: Annotated[float, typer.Option("--idle-rate", help="Hz at which the view at rest is republished.")] = 5.0,
    max_requests: Annotated[int | None, typer.Option(
        "--max-requests", help="Exit after serving this many primitive requests.")] = None,
    config: ConfigOption = None,
    sets: SetOption = None,
) -> None:
    """Run the simulated robot as a ROS 2 node over Zenoh: sensor topics out, primitives in."""
    import signal

    from interseg_cli.commands.drive_robot import parse_objects
    from interseg_cli.io.profile import load_profile
    from interseg_cli.robot.ros2_node import ZenohNode, open_router
    from interseg_cli.robot.sim_node import SimNode
    from interseg_cli.robot.sim_robot import SimRobot
    from interseg_cli.seeds import derive_seed

    if idle_rate <= 0:
        raise ConfigError(f"--idle-rate {idle_rate}: must be > 0")
    if max_requests is not None and max_requests < 0:
        raise ConfigError(f"--max-requests {max_requests}: must be >= 0")
    os.environ.setdefault("MUJOCO_GL", "egl")
    pipeline = pipeline_config(config, sets)  # its [sim], [ros2] tables and profile
    cfg = pipeline.ros2
    if zenoh_connect is not None or router is not None:
        cfg = replace(cfg, connect=zenoh_connect or str(router))
    if domain is not None:
        cfg = replace(cfg, domain=int(domain))
    lo_hi = parse_objects(objects) if objects is not None else None
    profile = load_profile(pipeline.profile)
    robot = SimRobot(derive_seed(seed, 0), objects=lo_hi, config=pipeline.sim, noise=not no_noise)
    router_session: Any = open_router(router) if router is not None else None
    try:
        node = ZenohNode(node_name, connect=cfg.connect, domain=cfg.domain, namespace=cfg.namespace,
                         connect_timeout_s=cfg.connect_timeout_s)
        sim = SimNode(robot, node, profile, cfg, idle_rate_hz=idle_rate)
        stop = threading.Event()

        def on_signal(signum: int, frame: Any) -> None:
            stop.set()

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, on_signal)
        typer.echo(f"sim-node {node_name}: serving on {cfg.connect}, domain {cfg.domain} "
                   f"(node token {node.node_token_keyexpr})", err=True)
        try:
            sim.serve(stop, max_requests=max_requests)
        finally:
            sim.close()
        typer.echo(f"served {sim.served} primitive request(s), published {sim.views_published} view(s)")
    finally:
        robot.close()
        if router_session is not None:
            router_session.close()


def register(app: typer.Typer) -> None:
    app.command("sim-node")(sim_node_cmd)
