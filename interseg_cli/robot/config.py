"""``[ros2]`` table of the pipeline TOML: how interseg joins a ROS 2 system over Zenoh
(``drive-robot --robot ros2``, ``sim-node``; used by :mod:`interseg_cli.robot.ros2_node`).

One frozen dataclass, validated in ``__post_init__`` so a bad value names its TOML key; it is a
part of :class:`~interseg_cli.jobs.pipeline.PipelineConfig` (``pipeline.ros2``).
"""

from __future__ import annotations

from dataclasses import dataclass

from interseg_cli.errors import ConfigError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


@dataclass(frozen=True)
class Ros2Config:
    """``[ros2]`` of the pipeline TOML: how interseg joins a ROS 2 system over Zenoh.

    connect: Zenoh router endpoint (``rmw_zenohd`` listens on ``tcp/[::]:7447``).
    domain: ROS_DOMAIN_ID. namespace: node namespace (relative topic names join it).
    node_name: our node's name. connect_timeout_s: how long to try to reach the router.
    observe_timeout_s: a required topic silent this long is an error.
    result_timeout_s: a PrimitiveResult not received this long after its request ends the episode
      (``stopped_because: robot_timeout``).
    settle_timeout_s: after the result, how long to wait for the settled view (first frame
      stamped at or after the result's end_stamp).
    optional_wait_ms: how long a view waits for per-frame optional streams (ground truth) once its
      colour, depth and camera info are in.
    request_topic / result_topic: the executor node's PrimitiveRequest / PrimitiveResult topics.
    push_distance: how far the robot's pushes move (metres), written into ActionEvents.
    """

    connect: str = DEFAULT_ENDPOINT
    domain: int = 0
    namespace: str = ""
    node_name: str = "interseg"
    connect_timeout_s: float = 3.0
    observe_timeout_s: float = 10.0
    result_timeout_s: float = 120.0
    settle_timeout_s: float = 10.0
    optional_wait_ms: float = 1000.0
    request_topic: str = "/interseg/primitive_request"
    result_topic: str = "/interseg/primitive_result"
    push_distance: float = 0.08

    def __post_init__(self) -> None:
        if not 0 <= self.domain <= 232:
            raise ConfigError(f"config key 'ros2.domain': ROS_DOMAIN_ID must be in 0..232, got {self.domain}")
        for key in ("connect_timeout_s", "observe_timeout_s", "result_timeout_s", "settle_timeout_s"):
            if not getattr(self, key) > 0:
                raise ConfigError(f"config key 'ros2.{key}': must be > 0, got {getattr(self, key)}")
        if self.optional_wait_ms < 0:
            raise ConfigError(
                f"config key 'ros2.optional_wait_ms': must be >= 0, got {self.optional_wait_ms}"
            )
        if "/" not in self.connect:
            raise ConfigError(
                f"config key 'ros2.connect': {self.connect!r} is not a Zenoh endpoint like tcp/HOST:7447"
            )
        if not self.node_name or "/" in self.node_name:
            raise ConfigError(f"config key 'ros2.node_name': {self.node_name!r} is not a node name")
