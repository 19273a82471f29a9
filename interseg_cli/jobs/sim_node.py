"""``interseg sim-node``: the simulated robot served as a ROS 2 node over Zenoh.

:func:`serve_sim_node` builds the scene of ``drive-robot --robot sim --seed S`` episode 0, joins
(or, with ``router``, also is) the Zenoh router named by ``pipeline.ros2`` (``connect``/``domain``
overriding it) and runs :class:`~interseg_cli.robot.sim_node.SimNode` until ``stop`` is set or
``max_requests`` primitives have been served.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from interseg_cli.errors import ConfigError
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.jobs.record import episode_seed


def serve_sim_node(
    *,
    seed: int,
    stop: threading.Event,
    objects: tuple[int, int] | None = None,
    noise: bool = True,
    pipeline: PipelineConfig | None = None,
    connect: str | None = None,
    router: str | None = None,
    domain: int | None = None,
    node_name: str = "interseg_sim",
    idle_rate: float = 5.0,
    max_requests: int | None = None,
    on_ready: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Serve until ``stop`` (the primitive being executed is finished first) or ``max_requests``;
    ``on_ready`` receives one line naming the endpoint, domain and node token once the node is
    announced. Returns ``served`` (primitive requests) and ``views_published``."""
    from interseg_cli.io.profile import load_profile
    from interseg_cli.robot.ros2_node import ZenohNode, open_router
    from interseg_cli.robot.sim_node import SimNode
    from interseg_cli.robot.sim_robot import SimRobot

    if idle_rate <= 0:
        raise ConfigError(f"--idle-rate {idle_rate}: must be > 0")
    if max_requests is not None and max_requests < 0:
        raise ConfigError(f"--max-requests {max_requests}: must be >= 0")
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    cfg = pipeline.ros2
    if connect is not None or router is not None:
        cfg = replace(cfg, connect=connect or str(router))
    if domain is not None:
        cfg = replace(cfg, domain=int(domain))
    profile = load_profile(pipeline.profile)
    robot = SimRobot(episode_seed(seed, 0), objects=objects, config=pipeline.sim, noise=noise)
    router_session: Any = open_router(router) if router is not None else None
    try:
        node = ZenohNode(
            node_name,
            connect=cfg.connect,
            domain=cfg.domain,
            namespace=cfg.namespace,
            connect_timeout_s=cfg.connect_timeout_s,
        )
        sim = SimNode(robot, node, profile, cfg, idle_rate_hz=idle_rate)
        if on_ready is not None:
            on_ready(
                f"sim-node {node_name}: serving on {cfg.connect}, domain {cfg.domain} "
                f"(node token {node.node_token_keyexpr})"
            )
        try:
            sim.serve(stop, max_requests=max_requests)
        finally:
            sim.close()
        return {
            "served": sim.served,
            "views_published": sim.views_published,
            "zenoh_connect": cfg.connect,
            "domain": cfg.domain,
        }
    finally:
        robot.close()
        if router_session is not None:
            router_session.close()
