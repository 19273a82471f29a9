"""SimNode: the MuJoCo robot as a ROS 2-style node over Zenoh (what ``interseg sim-node`` runs).

It is the worked example of the executor node a lab provides next to its robot:

- publishes the sensor topics of the topic profile with rmw_zenoh's key expressions, CDR and
  liveliness (Xtion ``rgb8`` colour, ``16UC1`` millimetre depth, camera info; Bumblebee2 image and
  info on the settled views; ``/tf`` with the hand at every frame; ``/tf_static`` once, transient
  local; the simulator's ground truth: instance image and ObjectContacts);
- while at rest, republishes the current view (same stamp: the simulated scene does not change)
  at ``idle_rate_hz``, like a camera streaming a still scene;
- runs every ``interseg_msgs/msg/PrimitiveRequest`` on :class:`~.sim_robot.SimRobot`, publishing
  each 10 Hz frame as the simulation renders it, then the ``PrimitiveResult`` (same id, success,
  start/end stamps of the motion).

Requests run on the serving thread (MuJoCo renders on the thread that made the context), in
arrival order.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

import numpy as np

from interseg_cli.io import encode
from interseg_cli.io.profile import TopicProfile
from interseg_cli.io.types import PRIMITIVES, CameraInfo, Image, Observation
from interseg_cli.io.writer import depth_to_mm
from interseg_cli.robot import zenoh_keys as zk
from interseg_cli.robot.config import Ros2Config
from interseg_cli.robot.ros2_node import ZenohNode
from interseg_cli.robot.ros2_zenoh import REQUEST, RESULT, STREAMS, TF, TF_QOS
from interseg_cli.robot.sim_robot import SimRobot

SIM_SENSOR_QOS = zk.Qos(depth=5)
"""The simulator's sensor topics: reliable, volatile, keep last 5."""


class SimNode:
    """Serve ``robot`` (a SimRobot) on ``node`` with the topics of ``profile``."""

    def __init__(
        self,
        robot: SimRobot,
        node: ZenohNode,
        profile: TopicProfile,
        config: Ros2Config,
        *,
        idle_rate_hz: float = 5.0,
    ) -> None:
        self.robot = robot
        self.node = node
        self.profile = profile
        self.idle_period_s = 1.0 / idle_rate_hz if idle_rate_hz > 0 else float("inf")
        self.ts = node.store
        # reliable and blocking: the simulator must not lose a frame (a camera driver's sensor
        # data QoS is best effort; frames it drops are then simply missing from the views)
        self.pubs = {
            role: node.publisher(profile.topic(role), msgtype, SIM_SENSOR_QOS, block=True)
            for role, (msgtype, _) in STREAMS.items()
            if role in profile.candidates
        }
        self.tf_pub = node.publisher(profile.topic("tf"), TF, TF_QOS, block=True)
        self.tf_static_pub = node.publisher(profile.topic("tf_static"), TF, zk.TF_STATIC)
        self.results = node.publisher(config.result_topic, RESULT)
        self._requests: queue.Queue[Any] = queue.Queue()
        self.requests_sub = node.subscription(
            config.request_topic, REQUEST, lambda msg, att: self._requests.put(msg)
        )
        self.served = 0
        self.views_published = 0
        self.last_publish_ns = 0  # wall clock when the last view's colour image was put

    # -- publishing ----------------------------------------------------------------------------
    def publish_view(self, obs: Observation) -> None:
        """Every stream of ``obs`` at its stamp; the colour image last (it completes a view)."""
        ts, t = self.ts, int(obs.stamp_ns)
        frame = obs.camera_info.frame_id

        def put(role: str, msg: object) -> None:
            if role in self.pubs:
                self.pubs[role].publish(msg)

        if obs.bumblebee is not None:
            put("bumblebee_image", encode.image_msg(ts, obs.bumblebee))
            if obs.bumblebee_info is not None:
                put("bumblebee_info", encode.camera_info_msg(ts, obs.bumblebee_info))
        put("xtion_depth", encode.image_msg(ts, Image(t, frame, "16UC1", depth_to_mm(obs.depth))))
        i = obs.camera_info
        put(
            "xtion_info",
            encode.camera_info_msg(
                ts, CameraInfo(t, frame, i.width, i.height, i.distortion_model, i.K, i.D, i.R, i.P)
            ),
        )
        if obs.instances is not None:
            put(
                "gt_instances",
                encode.image_msg(ts, Image(t, frame, "mono16", np.asarray(obs.instances, np.uint16))),
            )
        if obs.contacts is not None:
            put("gt_contacts", encode.contacts_msg(ts, obs.contacts))
        dynamic = self.robot.transforms(False)
        if dynamic:
            self.tf_pub.publish(encode.tf_msg(ts, dynamic))
        put("xtion_rgb", encode.image_msg(ts, Image(t, frame, "rgb8", np.asarray(obs.rgb, np.uint8))))
        self.last_publish_ns = time.time_ns()
        self.views_published += 1

    def _result(self, rid: int, success: bool, start: int, end: int, message: str) -> None:
        ts: Any = self.ts
        msg = ts.types[RESULT](
            header=encode.header(ts, end, self.profile.base_frame),
            id=rid,
            success=success,
            start_stamp=encode.time_msg(ts, start),
            end_stamp=encode.time_msg(ts, end),
            message=message,
        )
        self.results.publish(msg)

    # -- serving -------------------------------------------------------------------------------
    def run_request(self, req: Any) -> Observation | None:
        """Execute one PrimitiveRequest, publishing its frames and then its result; returns the
        settled view (None when the request was refused without moving)."""
        rid, primitive = int(req.id), str(req.primitive)
        if primitive not in PRIMITIVES:
            now = self.robot.stamp_ns()
            self._result(rid, False, now, now, f"unknown primitive {primitive!r}")
            return None
        target = np.array([req.target.x, req.target.y, req.target.z], np.float64)
        res = self.robot.execute(primitive, target, on_frame=self.publish_view)
        self._result(rid, bool(res.success), int(res.start_stamp_ns), int(res.end_stamp_ns), str(res.message))
        self.served += 1
        return res.frames[-1] if res.frames else None

    def serve(self, stop: threading.Event, *, max_requests: int | None = None) -> None:
        """Publish static TF and the first view, then serve requests until ``stop`` is set (or
        ``max_requests`` have been served); a request being executed when ``stop`` is set is
        finished first. Closes the robot on the way out (its renderers belong to this thread)."""
        try:
            self.tf_static_pub.publish(encode.tf_msg(self.ts, self.robot.transforms(True)))
            current = self.robot.observe()
            self.publish_view(current)
            last = time.monotonic()
            while not stop.is_set() and (max_requests is None or self.served < max_requests):
                try:
                    req = self._requests.get(timeout=min(self.idle_period_s, 0.05))
                except queue.Empty:
                    if time.monotonic() - last >= self.idle_period_s:
                        self.publish_view(current)
                        last = time.monotonic()
                    continue
                settled = self.run_request(req)
                if settled is not None:
                    current = settled
                last = time.monotonic()
        finally:
            self.robot.close()  # the renderers belong to this thread

    def close(self) -> None:
        self.node.close()


__all__ = ["SimNode"]
