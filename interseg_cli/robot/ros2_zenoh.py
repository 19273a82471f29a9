"""Ros2Robot: the Robot protocol over Zenoh, speaking rmw_zenoh's conventions to a ROS 2 robot.

It joins the robot's ROS 2 system as the node ``interseg`` (:class:`~.ros2_node.ZenohNode`),
subscribes to the topic profile's roles (Xtion colour, depth and camera info; the Bumblebee2 image
and info, ``/tf``, ``/tf_static`` and the simulator's ground truth when published), groups them into
synchronised :class:`~interseg_cli.io.types.Observation` s by stamp with the same rule as
:func:`interseg_cli.io.sync.match_nearest`, and runs a primitive by publishing an
``interseg_msgs/msg/PrimitiveRequest`` and waiting for the ``interseg_msgs/msg/PrimitiveResult`` with
its id. The frames seen while the primitive runs come from the subscribed streams: every view
stamped after the request, up to the first one stamped at or after the result's ``end_stamp``
(the settled view).

Sensor topics use the sensor-data QoS (best effort, keep last 5); ``/tf_static`` is transient
local, so the static frames published before we joined still arrive.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from interseg_cli.io.decode import decode_camera_info, decode_contacts, decode_tf
from interseg_cli.io.images import decode_image, depth_to_metres
from interseg_cli.io.profile import TopicProfile
from interseg_cli.io.sync import SyncConfig, match_nearest
from interseg_cli.io.tf import TfBuffer
from interseg_cli.io.types import (
    PRIMITIVES,
    CameraInfo,
    Image,
    ObjectContacts,
    Observation,
    Transform,
)
from interseg_cli.io.typestore import stamp_to_ns
from interseg_cli.robot import zenoh_keys as zk
from interseg_cli.robot.config import Ros2Config
from interseg_cli.robot.errors import RobotError, RobotTimeout
from interseg_cli.robot.protocol import ExecutionResult
from interseg_cli.robot.ros2_node import ZenohNode

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF = "tf2_msgs/msg/TFMessage"
CONTACTS = "interseg_msgs/msg/ObjectContacts"
REQUEST = "interseg_msgs/msg/PrimitiveRequest"
RESULT = "interseg_msgs/msg/PrimitiveResult"

STREAMS: dict[str, tuple[str, zk.Qos]] = {
    "xtion_rgb": (IMAGE, zk.SENSOR_DATA),
    "xtion_depth": (IMAGE, zk.SENSOR_DATA),
    "xtion_info": (CAMERA_INFO, zk.SENSOR_DATA),
    "bumblebee_image": (IMAGE, zk.SENSOR_DATA),
    "bumblebee_info": (CAMERA_INFO, zk.SENSOR_DATA),
    "gt_instances": (IMAGE, zk.SENSOR_DATA),
    "gt_contacts": (CONTACTS, zk.DEFAULT),
}
"""Role -> (message type, QoS) of every per-frame stream a Ros2Robot subscribes to."""
REQUIRED = ("xtion_rgb", "xtion_depth", "xtion_info")
PER_FRAME_OPTIONAL = ("gt_instances", "gt_contacts")
"""Optional streams published with every frame when published at all: a view waits for them."""
TF_QOS = zk.Qos(depth=100)  # tf2_ros listener: reliable, volatile, keep last 100
# longest wait of transforms() for TF to catch up with the last delivered view, seconds
TF_CATCH_UP_S = 0.2
# once a Bumblebee2 image has been received, how long a view waits for one at its stamp, seconds:
# it travels on its own topic, so it can arrive after the Xtion colour image that completes the
# view; views without one (motion frames, an unsynchronised camera) are delivered after the wait
BUMBLEBEE_GRACE_S = 0.05
KEEP = 64  # unmatched messages kept per stream


@dataclass
class _Pending:
    image: Image
    arrived: float  # time.monotonic() at arrival
    published_ns: int  # the sample's source timestamp (rmw_zenoh attachment), 0 when absent


class Ros2Robot:
    """A robot reached over Zenoh (see the module docstring). ``profile``: which topic serves
    which role (first candidate of each role); ``sync``: the stamp tolerance of one view."""

    def __init__(
        self,
        config: Ros2Config,
        profile: TopicProfile,
        sync: SyncConfig | None = None,
        *,
        node: ZenohNode | None = None,
    ) -> None:
        self.config = config
        self.profile = profile
        self.tolerance_ns = (sync or SyncConfig()).tolerance_ns
        self.base_frame = profile.base_frame
        self.stop_requested = False
        self.last_latency_ns: int | None = None  # rgb publish -> Observation, of the last view
        self._cv = threading.Condition()
        self._rgb: list[_Pending] = []
        self._streams: dict[str, list[Any]] = {r: [] for r in STREAMS if r != "xtion_rgb"}
        self._seen: set[str] = set()
        self._ready: list[tuple[float, Observation]] = []
        self._tf = TfBuffer()
        self._tf_static: list[Transform] = []
        self._tf_latest: dict[tuple[str, str], list[Transform]] = {}
        self._results: dict[int, Any] = {}
        self._last_stamp = -1
        self._views = 0
        self._next_id = 1
        self._closed = False
        self._failure: RobotError | None = None
        self._accepting = False  # colour images are taken once the static TF is in
        self.node = node or ZenohNode(
            config.node_name,
            connect=config.connect,
            domain=config.domain,
            namespace=config.namespace,
            connect_timeout_s=config.connect_timeout_s,
        )
        try:
            self._subscribe()
            self._wait_ready()
        except BaseException:
            self.node.close()
            raise

    # -- wiring --------------------------------------------------------------------------------
    def topic(self, role: str) -> str:
        return self.profile.topic(role)

    def keyexpr(self, role: str) -> str:
        """The data key expression we listen on for ``role``."""
        msgtype = TF if role in ("tf", "tf_static") else STREAMS[role][0]
        return zk.topic_keyexpr(
            self.config.domain, self.topic(role), msgtype, namespace=self.config.namespace
        )

    def _subscribe(self) -> None:
        """Every subscription, the colour image last: a view is only assembled from a colour image
        whose companions could already be received."""
        self.subscriptions = {}
        if "tf_static" in self.profile.candidates:
            self.subscriptions["tf_static"] = self.node.subscription(
                self.topic("tf_static"), TF, self._on_tf(True), zk.TF_STATIC
            )
        if "tf" in self.profile.candidates:
            self.subscriptions["tf"] = self.node.subscription(
                self.topic("tf"), TF, self._on_tf(False), TF_QOS
            )
        for role, (msgtype, qos) in reversed(STREAMS.items()):
            if role in self.profile.candidates:
                self.subscriptions[role] = self.node.subscription(
                    self.topic(role), msgtype, self._on_stream(role), qos
                )
        self.results_sub = self.node.subscription(self.config.result_topic, RESULT, self._on_result)
        self.requests = self.node.publisher(self.config.request_topic, REQUEST)

    def _on_stream(self, role: str) -> Callable[[object, zk.Attachment | None], None]:
        where = self.topic(role)

        def on(msg: object, att: zk.Attachment | None) -> None:
            if role.endswith("_info"):
                item: Any = decode_camera_info(msg, where)
            elif role == "gt_contacts":
                item = decode_contacts(msg)
            else:
                item = decode_image(msg, where)
            with self._cv:
                self._seen.add(role)
                if role == "xtion_rgb":
                    if not self._accepting:
                        return
                    self._rgb.append(_Pending(item, time.monotonic(), att.source_timestamp_ns if att else 0))
                    del self._rgb[:-KEEP]
                else:
                    buf = self._streams[role]
                    buf.append(item)
                    del buf[:-KEEP]
                self._assemble()
                self._cv.notify_all()

        return on

    def _on_tf(self, static: bool) -> Callable[[object, zk.Attachment | None], None]:
        def on(msg: object, att: zk.Attachment | None) -> None:
            transforms = decode_tf(msg, static=static)
            with self._cv:
                self._seen.add("tf_static" if static else "tf")
                if static:
                    known = {(t.parent, t.child) for t in transforms}
                    self._tf_static = [t for t in self._tf_static if (t.parent, t.child) not in known]
                    self._tf_static += transforms
                else:
                    for t in transforms:
                        hist = self._tf_latest.setdefault((t.parent, t.child), [])
                        hist.append(t)
                        del hist[:-KEEP]
                self._tf.add(transforms)
                self._assemble()
                self._cv.notify_all()

        return on

    def _on_result(self, msg: object, att: zk.Attachment | None) -> None:
        with self._cv:
            self._results[int(msg.id)] = msg  # type: ignore[attr-defined]
            self._cv.notify_all()

    # -- assembling views (called with the lock held) ------------------------------------------
    def _nearest(self, role: str, t: int) -> int:
        """Index of the message of ``role`` nearest to stamp ``t`` within the tolerance, or -1
        (:func:`interseg_cli.io.sync.match_nearest` for one anchor; used messages are removed)."""
        buf = self._streams.get(role, [])
        if not buf:
            return -1
        stamps = np.fromiter((int(x.stamp_ns) for x in buf), np.int64, len(buf))
        return int(match_nearest(np.array([t], np.int64), stamps, self.tolerance_ns, exclusive=False)[0])

    def _assemble(self) -> None:
        """Turn every complete pending colour image (oldest first) into an Observation. Runs on
        Zenoh threads too: a failure is kept and raised by the next wait."""
        try:
            self._assemble_pending()
        except RobotError as err:
            self._failure = err

    def _raise_failure(self) -> None:
        if self._failure is not None:
            raise self._failure

    def _assemble_pending(self) -> None:
        self._rgb.sort(key=lambda p: p.image.stamp_ns)
        now = time.monotonic()
        wait_s = self.config.optional_wait_ms / 1000.0
        while self._rgb:
            p = self._rgb[0]
            t = int(p.image.stamp_ns)
            j = self._nearest("xtion_depth", t)
            k = self._nearest("xtion_info", t)
            if j < 0 or k < 0:
                later = [q for q in self._rgb[1:] if self._nearest("xtion_depth", int(q.image.stamp_ns)) >= 0]
                if later:  # its depth or info never came while a later view is complete: drop it
                    self._rgb.pop(0)
                    continue
                return
            opt = {r: self._nearest(r, t) for r in STREAMS if r not in REQUIRED}
            waiting = [r for r in PER_FRAME_OPTIONAL if r in self._seen and opt[r] < 0]
            if waiting and now - p.arrived < wait_s:
                return
            if "bumblebee_image" in self._seen and opt.get("bumblebee_image", -1) < 0:
                if now - p.arrived < min(BUMBLEBEE_GRACE_S, wait_s):
                    return
            if not self._camera_pose_known(p.image, k) and now - p.arrived < wait_s:
                return
            self._rgb.pop(0)
            depth_img = self._streams["xtion_depth"].pop(j)
            obs = self._observation(p.image, depth_img, self._streams["xtion_info"][k], opt)
            self.last_latency_ns = time.time_ns() - p.published_ns if p.published_ns else None
            self._ready.append((p.arrived, obs))
            del self._ready[:-KEEP]
            self._drop_older_than(t - self.tolerance_ns)

    def _camera_pose_known(self, rgb: Image, k: int) -> bool:
        info = self._streams["xtion_info"][k]
        frame = info.frame_id or rgb.frame_id
        return len(self._tf) == 0 or self._tf.can_transform(self.base_frame, frame, int(rgb.stamp_ns))

    def _drop_older_than(self, t: int) -> None:
        for role, buf in self._streams.items():
            if role.endswith("_info"):  # intrinsics: keep the latest even when old
                buf[:] = buf[-1:] + [x for x in buf[:-1] if x.stamp_ns >= t] if buf else []
                buf.sort(key=lambda x: x.stamp_ns)
            else:
                buf[:] = [x for x in buf if x.stamp_ns >= t]

    def _observation(
        self, rgb: Image, depth_img: Image, info: CameraInfo, opt: dict[str, int]
    ) -> Observation:
        t = int(rgb.stamp_ns)
        frame = info.frame_id or rgb.frame_id
        base_T_cam, base = self._pose(frame, t)
        bb = (
            self._streams["bumblebee_image"][opt["bumblebee_image"]]
            if opt.get("bumblebee_image", -1) >= 0
            else None
        )
        bb_info = None
        base_T_bb = None
        if bb is not None:
            infos = self._streams["bumblebee_info"]
            bb_info = (
                infos[opt["bumblebee_info"]]
                if opt.get("bumblebee_info", -1) >= 0
                else (infos[-1] if infos else None)
            )
            if len(self._tf) and self._tf.can_transform(base, bb.frame_id, t):
                base_T_bb = self._tf.lookup(base, bb.frame_id, t)
        inst = (
            self._streams["gt_instances"][opt["gt_instances"]].array
            if opt.get("gt_instances", -1) >= 0
            else None
        )
        cont: ObjectContacts | None = (
            self._streams["gt_contacts"][opt["gt_contacts"]] if opt.get("gt_contacts", -1) >= 0 else None
        )
        obs = Observation(
            stamp_ns=t,
            rgb=_colour(rgb),
            depth=depth_to_metres(depth_img),
            camera_info=info,
            base_T_camera=base_T_cam,
            base_frame=base,
            bumblebee=bb,
            bumblebee_info=bb_info,
            base_T_bumblebee=base_T_bb,
            instances=inst,
            contacts=cont,
            index=self._views,
        )
        self._views += 1
        return obs

    def _pose(self, frame: str, t: int) -> tuple[np.ndarray, str]:
        if len(self._tf) == 0:
            return np.eye(4), frame  # no TF at all: the camera frame is the base
        if not self._tf.can_transform(self.base_frame, frame, t):
            raise RobotError(
                f"no TF from {self.base_frame} to {frame} at {t} ns on "
                f"{self.topic('tf')} / {self.topic('tf_static')}"
            )
        return self._tf.lookup(self.base_frame, frame, t), self.base_frame

    # -- waiting -------------------------------------------------------------------------------
    def _silent(self, waited_s: float) -> RobotError:
        """The error for a view that did not come: names the first silent required topic."""
        for role in REQUIRED:
            if role not in self._seen:
                sub = self.subscriptions[role]
                return RobotError(
                    f"no message on {sub.topic} for {waited_s:g} s (listening on key "
                    f"expression {sub.keyexpr}; is the robot's camera driver running "
                    f"in ROS_DOMAIN_ID {self.config.domain}?)"
                )
        errors = [e for s in self.subscriptions.values() for e in s.errors]
        if errors:
            return RobotError(errors[-1])
        return RobotError(
            f"no synchronised view of {', '.join(self.topic(r) for r in REQUIRED)} "
            f"within {waited_s:g} s (stamps further apart than {self.tolerance_ns / 1e6:g} ms, "
            f"or no TF from {self.base_frame} to the camera)"
        )

    def _wait_ready(self) -> None:
        """Wait for the first synchronised view and, when a /tf_static publisher is announced,
        for the static transforms; and for the executor node's request subscription."""
        timeout = self.config.observe_timeout_s
        deadline = time.monotonic() + timeout
        fq = {r: zk.fully_qualified(self.topic(r), self.config.namespace) for r in self.subscriptions}
        if "tf_static" in self.subscriptions and self.node.wait_graph(
            lambda g: any(e.kind == zk.PUBLISHER and e.topic == fq["tf_static"] for e in g), 1.0
        ):
            with self._cv:
                while "tf_static" not in self._seen:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        sub = self.subscriptions["tf_static"]
                        raise RobotError(
                            f"a publisher of {sub.topic} is announced but nothing came on "
                            f"{sub.keyexpr} within {timeout:g} s"
                        )
                    self._cv.wait(min(left, 0.05))
        with self._cv:
            self._accepting = True
        bumblebee_until: float | None = None
        while True:
            with self._cv:
                while not self._ready:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise self._silent(timeout)
                    self._cv.wait(min(left, 0.05))
                    self._assemble()
                    self._raise_failure()
                # the camera's data flows, so its companions' tokens are known by now: per-frame
                # optional streams with a publisher are waited for; the first view has them all
                self._seen |= {r for r in PER_FRAME_OPTIONAL if r in fq and self.node.publishes(fq[r])}
                # a Bumblebee2 with a publisher: views wait briefly for its image (the robot at
                # rest publishes one with each view), and the first view waits for one at most
                # optional_wait_ms
                bumblebee = "bumblebee_image" in fq and self.node.publishes(fq["bumblebee_image"])
                if bumblebee:
                    self._seen.add("bumblebee_image")
                last = self._ready[-1][1]
                if all(r not in self._seen or _has(last, r) for r in PER_FRAME_OPTIONAL):
                    if not bumblebee or last.bumblebee is not None:
                        break
                    now = time.monotonic()
                    if bumblebee_until is None:
                        bumblebee_until = now + self.config.optional_wait_ms / 1000.0
                    elif now >= bumblebee_until:
                        break  # the Bumblebee2 publishes nothing with the rest views: go without
                self._ready.clear()
        while self.requests.matched() is False:
            if time.monotonic() > deadline:
                raise RobotError(
                    f"no executor node subscribed to {self.config.request_topic} (key "
                    f"expression {self.requests.keyexpr}) within {timeout:g} s"
                )
            time.sleep(0.02)

    def _take_ready(self, after_stamp: int, arrived_after: float | None = None) -> list[Observation]:
        """Ready views stamped after ``after_stamp`` (and arrived after ``arrived_after``), in
        stamp order, one per stamp; older ones are dropped."""
        out: dict[int, Observation] = {}
        for arrived, obs in self._ready:
            if obs.stamp_ns > after_stamp and (arrived_after is None or arrived >= arrived_after):
                out.setdefault(obs.stamp_ns, obs)
        self._ready.clear()
        return [out[k] for k in sorted(out)]

    # -- protocol ------------------------------------------------------------------------------
    def observe(self) -> Observation:
        """The next synchronised view to arrive (robot at rest: a view of the current scene)."""
        timeout = self.config.observe_timeout_s
        start = time.monotonic()
        with self._cv:
            # a view assembled before the call counts when nothing newer has come since
            fresh = [o for _, o in self._ready]
            got = self._take_ready(-1, start) or fresh[-1:]
            while not got:
                left = start + timeout - time.monotonic()
                if left <= 0:
                    raise self._silent(timeout)
                self._cv.wait(min(left, 0.05))
                self._assemble()
                self._raise_failure()
                got = self._take_ready(-1, start)
            obs = got[-1]
            self._last_stamp = obs.stamp_ns
            return obs

    def execute(
        self, primitive: str, target: np.ndarray, *, on_frame: Callable[[Observation], None] | None = None
    ) -> ExecutionResult:
        """Publish a PrimitiveRequest and collect the views until the settled one after its
        PrimitiveResult. Raises :class:`RobotTimeout` when the result does not come within
        ``result_timeout_s``."""
        if primitive not in PRIMITIVES:
            raise RobotError(f"unknown primitive {primitive!r}; expected one of {', '.join(PRIMITIVES)}")
        rid = self._next_id
        self._next_id += 1
        tgt = np.asarray(target, np.float64).reshape(3)
        ts: Any = self.node.store
        from interseg_cli.io import encode

        with self._cv:
            self._take_ready(self._last_stamp)  # rest views republished before the request
            since = self._last_stamp
        req = ts.types[REQUEST](
            header=encode.header(ts, max(since, 0), self.base_frame),
            id=rid,
            primitive=primitive,
            target=ts.types["geometry_msgs/msg/Point"](x=tgt[0], y=tgt[1], z=tgt[2]),
        )
        self.requests.publish(req)
        frames: list[Observation] = []
        deadline = time.monotonic() + self.config.result_timeout_s
        result = None
        while True:
            with self._cv:
                self._assemble()
                self._raise_failure()
                if result is None and rid in self._results:
                    result = self._results.pop(rid)
                    deadline = time.monotonic() + self.config.settle_timeout_s
                if result is not None and frames and frames[-1].stamp_ns >= stamp_to_ns(result.end_stamp):
                    break
                new = self._take_ready(frames[-1].stamp_ns if frames else since)
                if not new:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    self._cv.wait(min(left, 0.05))
                    continue
            for obs in new:  # outside the lock: the caller may record or perceive
                if result is not None and frames and frames[-1].stamp_ns >= stamp_to_ns(result.end_stamp):
                    break
                frames.append(obs)
                with self._cv:
                    self._last_stamp = obs.stamp_ns
                if on_frame is not None:
                    on_frame(obs)
        if result is None:
            raise RobotTimeout(
                f"no PrimitiveResult for request {rid} ({primitive}) on "
                f"{self.config.result_topic} (key expression {self.results_sub.keyexpr}) "
                f"within {self.config.result_timeout_s:g} s"
            )
        end = stamp_to_ns(result.end_stamp)
        if not frames or frames[-1].stamp_ns < end:
            raise RobotError(
                f"no view stamped at or after the end of {primitive} ({end} ns) on "
                f"{self.topic('xtion_rgb')} within {self.config.settle_timeout_s:g} s "
                f"of its PrimitiveResult"
            )
        return ExecutionResult(
            bool(result.success), stamp_to_ns(result.start_stamp), end, frames, str(result.message)
        )

    def transforms(self, static: bool) -> list[Transform]:
        """TF as received: the static transforms, or the latest dynamic transform of each edge
        stamped at or before the last view delivered. TF travels on its own topic, so an edge
        may still lag behind that view: the call waits (at most ``TF_CATCH_UP_S``) until every
        edge has a sample at or after it, then answers with what it has."""
        with self._cv:
            if static:
                return list(self._tf_static)
            deadline = time.monotonic() + TF_CATCH_UP_S
            while any(h and h[-1].stamp_ns < self._last_stamp for h in self._tf_latest.values()):
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cv.wait(left)
            out = []
            for hist in self._tf_latest.values():
                upto = [t for t in hist if t.stamp_ns <= self._last_stamp]
                if upto:
                    out.append(upto[-1])
            return out

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.node.close()


def _has(obs: Observation, role: str) -> bool:
    """Whether ``obs`` carries the per-frame optional stream ``role``."""
    return (obs.instances if role == "gt_instances" else obs.contacts) is not None


def _colour(img: Image) -> np.ndarray:
    """(H, W, 3) uint8 of a colour or mono image (grey replicated, like the reader does)."""
    a = img.array
    if a.ndim == 2:
        a = np.repeat(
            (a >> 8).astype(np.uint8)[..., None] if a.dtype == np.uint16 else a[..., None], 3, axis=2
        )
    return a


__all__ = ["STREAMS", "RobotTimeout", "Ros2Robot"]
