"""rmw_zenoh's wire conventions: key expressions, liveliness tokens, QoS strings, GIDs, attachments.

Everything here is a pure function of names and numbers, following the ``rmw_zenoh`` design
document (``docs/design.md`` of ``ros2/rmw_zenoh``: "Topic and Service name mapping to Zenoh key
expressions", "Graph Cache", "Publishers") and its ``liveliness_utils.cpp`` / ``qos.cpp``:

- data key expression ``<domain_id>/<fully qualified topic without leading slash>/<dds type>/<hash>``
- node token ``@ros2_lv/<domain>/<zid>/<node_id>/<node_id>/NN/<enclave>/<namespace>/<node>``
- entity token ``@ros2_lv/<domain>/<zid>/<node_id>/<entity_id>/<MP|MS>/<enclave>/<namespace>/<node>/
  <topic>/<dds type>/<hash>/<qos>`` with every ``/`` inside a name mangled to ``%``
- QoS ``<rel>:<dur>:<hist>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>``
  where a value equal to rmw_zenoh's default is left empty
- GID: XXH3-128 of the entity's liveliness key expression, low 64 bits then high 64 bits
- attachment: int64 sequence number LE, int64 source timestamp (ns since the UNIX epoch) LE,
  one byte GID length (16), the 16 GID bytes

The message types travel as their DDS names (``sensor_msgs::msg::dds_::Image_``) with RIHS01 type
hashes (REP-2016) computed by rosbags from the type definitions of :data:`ROS_DISTRO`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, replace
from functools import cache

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from interseg_cli.io.typestore import our_types, ros2_name
from interseg_cli.robot.errors import RobotError

ROS_DISTRO = "jazzy"
"""ROS 2 distribution whose standard message definitions (and so RIHS01 hashes) are used."""

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION = "NN", "MP", "MS"
GID_SIZE = 16
_ATTACHMENT = struct.Struct("<qqB16s")

# rmw/types.h enum values
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
LIVELINESS_AUTOMATIC = 1
INFINITE_S = 9223372036  # RMW_DURATION_INFINITE: sec part
INFINITE_NS = 854775807  # RMW_DURATION_INFINITE: nsec part


@cache
def wire_store() -> Typestore:
    """Standard types of :data:`ROS_DISTRO` plus ``interseg_msgs`` (CDR and type hashes)."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(our_types())
    return ts


def dds_type_name(msgtype: str) -> str:
    """``pkg/msg/Name`` (or ``pkg/Name``) -> ``pkg::msg::dds_::Name_``, the DDS name of its CDR."""
    pkg, kind, name = ros2_name(msgtype).split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def type_hash(msgtype: str, store: Typestore | None = None) -> str:
    """``RIHS01_<64 hex>`` of ``msgtype`` (REP-2016 hash of its type description)."""
    return (store or wire_store()).hash_rihs01(ros2_name(msgtype))


def fully_qualified(topic: str, namespace: str = "") -> str:
    """The fully qualified name of ``topic``: absolute names stay, relative ones join the node
    namespace (``""`` or ``"/"`` is the root)."""
    if topic.startswith("/"):
        return topic
    ns = namespace.strip("/")
    return f"/{ns}/{topic}" if ns else f"/{topic}"


def mangle(name: str) -> str:
    """Every ``/`` of ``name`` replaced by ``%``; the empty name is ``%`` (tokens have no empty
    chunks)."""
    return name.replace("/", "%") if name else "%"


def topic_keyexpr(
    domain: int, topic: str, msgtype: str, *, namespace: str = "", store: Typestore | None = None
) -> str:
    """Data key expression of ``topic`` carrying ``msgtype`` in ``domain``."""
    fq = fully_qualified(topic, namespace).strip("/")
    return f"{int(domain)}/{fq}/{dds_type_name(msgtype)}/{type_hash(msgtype, store)}"


@dataclass(frozen=True)
class Qos:
    """The QoS fields rmw_zenoh encodes in a liveliness token (durations as (sec, nsec))."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 10
    deadline: tuple[int, int] = (INFINITE_S, INFINITE_NS)
    lifespan: tuple[int, int] = (INFINITE_S, INFINITE_NS)
    liveliness: int = LIVELINESS_AUTOMATIC
    lease: tuple[int, int] = (INFINITE_S, INFINITE_NS)

    @property
    def best_effort(self) -> bool:
        return self.reliability == BEST_EFFORT

    @property
    def transient_local(self) -> bool:
        return self.durability == TRANSIENT_LOCAL

    def keyexpr(self) -> str:
        """The compact form of rmw_zenoh's ``qos_to_keyexpr`` (defaults left empty)."""
        d = ZENOH_DEFAULT_QOS

        def f(value: int, default: int) -> str:
            return "" if value == default else str(value)

        return ":".join(
            [
                f(self.reliability, d.reliability),
                f(self.durability, d.durability),
                f"{f(self.history, d.history)},{f(self.depth, d.depth)}",
                f"{f(self.deadline[0], d.deadline[0])},{f(self.deadline[1], d.deadline[1])}",
                f"{f(self.lifespan[0], d.lifespan[0])},{f(self.lifespan[1], d.lifespan[1])}",
                (
                    f"{f(self.liveliness, d.liveliness)},{f(self.lease[0], d.lease[0])},"
                    f"{f(self.lease[1], d.lease[1])}"
                ),
            ]
        )


ZENOH_DEFAULT_QOS = Qos(depth=42)
"""rmw_zenoh's defaults (qos.cpp): reliable, volatile, keep last 42, infinite durations."""
SENSOR_DATA = Qos(reliability=BEST_EFFORT, depth=5)
"""rmw_qos_profile_sensor_data: best effort, volatile, keep last 5."""
DEFAULT = Qos(depth=10)
"""rmw_qos_profile_default: reliable, volatile, keep last 10."""
TF_STATIC = Qos(durability=TRANSIENT_LOCAL, depth=1)
"""tf2_ros static broadcaster: reliable, transient local, keep last 1."""


def _token_head(
    domain: int, zid: str, node_id: int, entity_id: int, kind: str, node: str, namespace: str, enclave: str
) -> list[str]:
    """The fields every liveliness token starts with: admin space, domain, zid, node and entity
    ids, kind, then the enclave, namespace and node name (mangled)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return [
        ADMIN_SPACE,
        str(int(domain)),
        zid,
        str(node_id),
        str(entity_id),
        kind,
        mangle(enclave),
        mangle(ns),
        mangle(node),
    ]


def node_token(
    domain: int, zid: str, node_id: int, name: str, *, namespace: str = "", enclave: str = ""
) -> str:
    """Liveliness key expression announcing a node."""
    return "/".join(_token_head(domain, zid, node_id, node_id, NODE, name, namespace, enclave))


def entity_token(
    domain: int,
    zid: str,
    node_id: int,
    entity_id: int,
    kind: str,
    node: str,
    topic: str,
    msgtype: str,
    qos: Qos,
    *,
    namespace: str = "",
    enclave: str = "",
    store: Typestore | None = None,
) -> str:
    """Liveliness key expression announcing a publisher (``MP``) or subscription (``MS``)."""
    if kind not in (PUBLISHER, SUBSCRIPTION):
        raise RobotError(f"entity kind {kind!r}: expected {PUBLISHER} or {SUBSCRIPTION}")
    return "/".join(
        [
            *_token_head(domain, zid, node_id, entity_id, kind, node, namespace, enclave),
            mangle(fully_qualified(topic, namespace)),
            dds_type_name(msgtype),
            type_hash(msgtype, store),
            qos.keyexpr(),
        ]
    )


@dataclass(frozen=True)
class Entity:
    """A parsed liveliness token (node, publisher or subscription)."""

    domain: int
    zid: str
    node_id: str
    entity_id: str
    kind: str
    enclave: str
    namespace: str
    node: str
    topic: str = ""
    dds_type: str = ""
    type_hash: str = ""
    qos: str = ""


def parse_token(keyexpr: str) -> Entity | None:
    """The entity a liveliness key expression announces, or None when it is not rmw_zenoh's."""
    parts = str(keyexpr).split("/")
    if len(parts) < 9 or parts[0] != ADMIN_SPACE or not parts[1].isdigit():
        return None

    def demangle(s: str) -> str:
        return "" if s == "%" else s.replace("%", "/")

    node = Entity(
        domain=int(parts[1]),
        zid=parts[2],
        node_id=parts[3],
        entity_id=parts[4],
        kind=parts[5],
        enclave=demangle(parts[6]),
        namespace=demangle(parts[7]),
        node=demangle(parts[8]),
    )
    if parts[5] == NODE:
        return node
    if len(parts) < 13:
        return None
    return replace(node, topic=demangle(parts[9]), dds_type=parts[10], type_hash=parts[11], qos=parts[12])


def gid(token: str) -> bytes:
    """16-byte GID of the entity announced by ``token``: XXH3-128 of it, low then high 64 bits
    (each in the byte order of the little-endian hosts rmw_zenoh runs on)."""
    import xxhash

    h = xxhash.xxh3_128_intdigest(token.encode())
    return struct.pack("<QQ", h & 0xFFFFFFFFFFFFFFFF, h >> 64)


@dataclass(frozen=True)
class Attachment:
    """What rmw_zenoh attaches to every published sample."""

    sequence: int
    source_timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        if len(self.gid) != GID_SIZE:
            raise RobotError(f"GID must be {GID_SIZE} bytes, got {len(self.gid)}")
        return _ATTACHMENT.pack(int(self.sequence), int(self.source_timestamp_ns), GID_SIZE, bytes(self.gid))

    @staticmethod
    def decode(data: bytes) -> Attachment:
        if len(data) != _ATTACHMENT.size:
            raise RobotError(f"attachment of {len(data)} bytes, expected {_ATTACHMENT.size}")
        seq, ts, n, g = _ATTACHMENT.unpack(data)
        if n != GID_SIZE:
            raise RobotError(f"attachment GID length {n}, expected {GID_SIZE}")
        return Attachment(seq, ts, g)
