"""``interseg sim-node``: parse the options, run :func:`interseg_cli.jobs.sim_node.serve_sim_node`
until Ctrl-C / SIGTERM (finishing the primitive being executed) or ``--max-requests``; see
docs/cli/sim-node.md."""

from __future__ import annotations

import os
import threading
from typing import Annotated, Any

import typer

from interseg_cli.commands._common import (
    ConfigOption,
    SetOption,
    pipeline_config,
    user_errors,
)


@user_errors
def sim_node_cmd(
    seed: Annotated[
        int,
        typer.Option("--seed", help="Seed of the run: the scene is drive-robot's episode 0 of this seed."),
    ] = 0,
    objects: Annotated[
        str | None,
        typer.Option("--objects", help="Objects per scene, MIN-MAX (default: the \\[sim] table, 3-8)."),
    ] = None,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal depth (no sensor noise).")] = False,
    zenoh_connect: Annotated[
        str | None,
        typer.Option(
            "--zenoh-connect", help="Zenoh router endpoint (default: \\[ros2] connect, tcp/127.0.0.1:7447)."
        ),
    ] = None,
    router: Annotated[
        str | None,
        typer.Option(
            "--router",
            help="Also be the Zenoh router, listening on this endpoint (e.g. tcp/127.0.0.1:7447); "
            "then --zenoh-connect defaults to it.",
        ),
    ] = None,
    domain: Annotated[
        int | None, typer.Option("--domain", help="ROS_DOMAIN_ID (default: \\[ros2] domain, 0).")
    ] = None,
    node_name: Annotated[str, typer.Option("--node-name", help="Name of the node.")] = "interseg_sim",
    idle_rate: Annotated[
        float, typer.Option("--idle-rate", help="Hz at which the view at rest is republished.")
    ] = 5.0,
    max_requests: Annotated[
        int | None, typer.Option("--max-requests", help="Exit after serving this many primitive requests.")
    ] = None,
    config: ConfigOption = None,
    sets: SetOption = None,
) -> None:
    """Run the simulated robot as a ROS 2 node over Zenoh: sensor topics out, primitives in."""
    import signal

    from interseg_cli.jobs.record import parse_objects
    from interseg_cli.jobs.sim_node import serve_sim_node

    os.environ.setdefault("MUJOCO_GL", "egl")
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    result = serve_sim_node(
        seed=seed,
        stop=stop,
        objects=parse_objects(objects) if objects is not None else None,
        noise=not no_noise,
        pipeline=pipeline_config(config, sets),
        connect=zenoh_connect,
        router=router,
        domain=domain,
        node_name=node_name,
        idle_rate=idle_rate,
        max_requests=max_requests,
        on_ready=lambda line: typer.echo(line, err=True),
    )
    typer.echo(
        f"served {result['served']} primitive request(s), published {result['views_published']} view(s)"
    )


def register(app: typer.Typer) -> None:
    app.command("sim-node")(sim_node_cmd)
