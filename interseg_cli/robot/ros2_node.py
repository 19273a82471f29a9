"""A ROS 2 node over Zenoh as ``rmw_zenoh_cpp`` makes one, without ROS installed.

:class:`ZenohNode` is one Zenoh session (one ROS 2 context) holding one node: it announces the
node, each publisher and each subscription with rmw_zenoh's liveliness tokens, publishes CDR
payloads on rmw_zenoh's key expressions with its attachment (sequence number, source timestamp,
GID), and decodes what it receives (see :mod:`interseg_cli.robot.zenoh_keys`). Transient-local
topics (``/tf_static``) use Zenoh's advanced publisher cache / history query, as rmw_zenoh does.

The session is a Zenoh *peer* connecting to a router (``rmw_zenohd`` on a robot, or
:func:`open_router` in tests), with multicast scouting off, like rmw_zenoh's default session.
Requires the optional extra ``interseg[ros2]`` (``eclipse-zenoh``, ``xxhash``).
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Callable
from typing import Any, Self

from interseg_cli.robot import zenoh_keys as zk
from interseg_cli.robot.config import DEFAULT_ENDPOINT
from interseg_cli.robot.errors import RobotError


def _zenoh() -> Any:
    try:
        import zenoh
    except ImportError as err:
        raise RobotError(
            f"--robot ros2 needs the optional extra: pip install 'interseg[ros2]' (eclipse-zenoh): {err}"
        ) from err
    return zenoh


def session_config(
    mode: str, *, connect: str | None = None, listen: str | None = None, connect_timeout_s: float = 3.0
) -> Any:
    """A zenoh.Config: ``mode`` peer (connecting to ``connect``; fails when it is unreachable
    after ``connect_timeout_s``) or router (listening on ``listen``); multicast scouting off."""
    zenoh = _zenoh()
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("connect/endpoints", json.dumps([connect] if connect else []))
    c.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
    c.insert_json5("timestamping/enabled", "true")  # advanced publishers (transient local) need it
    if mode == "peer":
        c.insert_json5("connect/timeout_ms", str(int(connect_timeout_s * 1000)))
        c.insert_json5("connect/exit_on_failure", "true")
    return c


def open_router(listen: str) -> Any:
    """A Zenoh router session listening on ``listen`` (stands in for ``rmw_zenohd``)."""
    zenoh = _zenoh()
    try:
        return zenoh.open(session_config("router", listen=listen))
    except zenoh.ZError as err:
        raise RobotError(f"cannot start a Zenoh router on {listen}: {err}") from err


class Publisher:
    """One ROS 2 publisher: CDR payload + rmw_zenoh attachment on the topic's key expression."""

    def __init__(
        self, node: ZenohNode, topic: str, msgtype: str, qos: zk.Qos, entity_id: int, *, block: bool = False
    ) -> None:
        zenoh = _zenoh()
        self.topic = topic
        self.msgtype = msgtype
        self.keyexpr, self.token_keyexpr = node.entity_keys(topic, msgtype, qos, entity_id, zk.PUBLISHER)
        self.gid = zk.gid(self.token_keyexpr)
        self._store = node.store
        self._seq = 1  # rmw_zenoh starts sequence numbers at 1
        self._lock = threading.Lock()
        reliability = zenoh.Reliability.BEST_EFFORT if qos.best_effort else zenoh.Reliability.RELIABLE
        # rmw_zenoh blocks only reliable keep-all publishers; ``block`` asks for it regardless
        congestion = (
            zenoh.CongestionControl.BLOCK
            if block or (not qos.best_effort and qos.history == zk.KEEP_ALL)
            else zenoh.CongestionControl.DROP
        )
        if qos.transient_local:
            from zenoh import ext

            self._pub: Any = ext.declare_advanced_publisher(
                node.session,
                self.keyexpr,
                reliability=reliability,
                congestion_control=congestion,
                cache=ext.CacheConfig(max_samples=max(qos.depth, 1)),
                publisher_detection=True,
            )
        else:
            self._pub = node.session.declare_publisher(
                self.keyexpr, reliability=reliability, congestion_control=congestion
            )
        self._token = node.session.liveliness().declare_token(self.token_keyexpr)

    def matched(self) -> bool | None:
        """True when a subscription matches our key expression (None: this Zenoh cannot tell)."""
        status = getattr(self._pub, "matching_status", None)
        return None if status is None else bool(status.matching)

    def publish(self, msg: object) -> int:
        """Serialise ``msg`` (a rosbags object of ``msgtype``) and put it; returns the number of
        payload bytes."""
        data = self._store.serialize_cdr(msg, self.msgtype)
        with self._lock:
            att = zk.Attachment(self._seq, time.time_ns(), self.gid).encode()
            self._seq += 1
            self._pub.put(bytes(data), attachment=att)
        return len(data)

    def close(self) -> None:
        for ent in (self._token, self._pub):
            with contextlib.suppress(Exception):  # the session may already be closed
                ent.undeclare()


class Subscription:
    """One ROS 2 subscription: decodes each CDR sample and hands (message, attachment) to
    ``callback`` (on a Zenoh thread)."""

    def __init__(
        self,
        node: ZenohNode,
        topic: str,
        msgtype: str,
        qos: zk.Qos,
        entity_id: int,
        callback: Callable[[object, zk.Attachment | None], None],
    ) -> None:
        self.topic = topic
        self.msgtype = msgtype
        self.keyexpr, self.token_keyexpr = node.entity_keys(topic, msgtype, qos, entity_id, zk.SUBSCRIPTION)
        self.received = 0
        self.errors: list[str] = []
        store = node.store

        def on_sample(sample: Any) -> None:
            try:
                msg = store.deserialize_cdr(sample.payload.to_bytes(), msgtype)
                att = sample.attachment
                attachment = zk.Attachment.decode(att.to_bytes()) if att is not None else None
            except Exception as err:  # noqa: BLE001 - a malformed sample must not kill the session
                self.errors.append(f"{topic}: cannot decode {msgtype} from {self.keyexpr}: {err}")
                return
            self.received += 1
            callback(msg, attachment)

        if qos.transient_local:
            from zenoh import ext

            self._sub: Any = ext.declare_advanced_subscriber(
                node.session,
                self.keyexpr,
                on_sample,
                history=ext.HistoryConfig(detect_late_publishers=True, max_samples=max(qos.depth, 1)),
            )
        else:
            self._sub = node.session.declare_subscriber(self.keyexpr, on_sample)
        self._token = node.session.liveliness().declare_token(self.token_keyexpr)

    def close(self) -> None:
        for ent in (self._token, self._sub):
            with contextlib.suppress(Exception):  # the session may already be closed
                ent.undeclare()


class ZenohNode:
    """One Zenoh peer session carrying one ROS 2 node named ``name``."""

    def __init__(
        self,
        name: str,
        *,
        connect: str = DEFAULT_ENDPOINT,
        domain: int = 0,
        namespace: str = "",
        connect_timeout_s: float = 3.0,
    ) -> None:
        zenoh = _zenoh()
        self.name = name
        self.domain = int(domain)
        self.namespace = namespace
        self.endpoint = connect
        self.store = zk.wire_store()
        try:
            self.session = zenoh.open(
                session_config(
                    "peer",
                    connect=connect,
                    listen="tcp/127.0.0.1:0" if _is_local(connect) else None,
                    connect_timeout_s=connect_timeout_s,
                )
            )
        except zenoh.ZError as err:
            raise RobotError(
                f"no Zenoh router reachable at {connect} (start one with "
                f"`ros2 run rmw_zenoh_cpp rmw_zenohd` or give --zenoh-connect): {err}"
            ) from err
        self.zid = str(self.session.zid())
        self.node_id = 0
        self._next_id = 1
        self.node_token_keyexpr = zk.node_token(
            self.domain, self.zid, self.node_id, name, namespace=namespace
        )
        self._entities: list[Publisher | Subscription] = []
        self._closed = False
        # the graph cache: every rmw_zenoh entity of the domain, kept by a liveliness subscriber
        # (history: the tokens alive when we join, then their comings and goings)
        self._graph: dict[str, zk.Entity] = {}
        self._graph_lock = threading.Lock()
        self._graph_sub = self.session.liveliness().declare_subscriber(
            f"{zk.ADMIN_SPACE}/{self.domain}/**", self._on_token, history=True
        )
        self._node_token = self.session.liveliness().declare_token(self.node_token_keyexpr)

    def entity_keys(
        self, topic: str, msgtype: str, qos: zk.Qos, entity_id: int, kind: str
    ) -> tuple[str, str]:
        """(data key expression, liveliness token) of this node's publisher or subscription
        (``kind``) ``entity_id`` on ``topic``."""
        keyexpr = zk.topic_keyexpr(self.domain, topic, msgtype, namespace=self.namespace)
        token = zk.entity_token(
            self.domain,
            self.zid,
            self.node_id,
            entity_id,
            kind,
            self.name,
            topic,
            msgtype,
            qos,
            namespace=self.namespace,
        )
        return keyexpr, token

    def _entity_id(self) -> int:
        eid = self._next_id
        self._next_id += 1
        return eid

    def publisher(
        self, topic: str, msgtype: str, qos: zk.Qos = zk.DEFAULT, *, block: bool = False
    ) -> Publisher:
        """A publisher; ``block``: wait when the network is congested instead of dropping samples."""
        pub = Publisher(self, topic, msgtype, qos, self._entity_id(), block=block)
        self._entities.append(pub)
        return pub

    def subscription(
        self,
        topic: str,
        msgtype: str,
        callback: Callable[[object, zk.Attachment | None], None],
        qos: zk.Qos = zk.DEFAULT,
    ) -> Subscription:
        sub = Subscription(self, topic, msgtype, qos, self._entity_id(), callback)
        self._entities.append(sub)
        return sub

    def _on_token(self, sample: Any) -> None:
        key = str(sample.key_expr)
        ent = zk.parse_token(key)
        if ent is None:
            return
        with self._graph_lock:
            if sample.kind == _zenoh().SampleKind.DELETE:
                self._graph.pop(key, None)
            else:
                self._graph[key] = ent

    def graph(self) -> list[zk.Entity]:
        """Every rmw_zenoh entity alive in our domain, as the graph cache knows it now."""
        with self._graph_lock:
            return list(self._graph.values())

    def wait_graph(self, predicate: Callable[[list[zk.Entity]], bool], timeout_s: float) -> bool:
        """Wait until ``predicate(graph())`` holds (True) or ``timeout_s`` passes (False)."""
        deadline = time.monotonic() + timeout_s
        while not predicate(self.graph()):
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return True

    def publishes(self, topic: str) -> bool:
        """True when the graph holds a publisher of ``topic`` (a fully qualified name)."""
        return any(e.kind == zk.PUBLISHER and e.topic == topic for e in self.graph())

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for ent in reversed(self._entities):
            ent.close()
        with contextlib.suppress(Exception):
            self._node_token.undeclare()
        with contextlib.suppress(Exception):
            self._graph_sub.undeclare()
        self.session.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _is_local(endpoint: str) -> bool:
    """True for a router on this host: then our peer listens on the loopback only."""
    host = endpoint.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")
