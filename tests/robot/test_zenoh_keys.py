"""Conformance of the rmw_zenoh wire conventions (interseg_cli.robot.zenoh_keys).

Expected strings are the examples of the rmw_zenoh design document (ros2/rmw_zenoh docs/design.md:
"Topic and Service name mapping to Zenoh key expressions", "Graph Cache", "Publishers") and the
RIHS01 type hashes ROS 2 Jazzy reports (``ros2 topic info -v``) for the standard messages we use.
"""

from __future__ import annotations

import pytest

pytest.importorskip("zenoh")

from interseg_cli.robot import zenoh_keys as zk
from interseg_cli.robot.errors import RobotError

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"

# RIHS01 of the standard messages on the wire, as ROS 2 Jazzy computes them
JAZZY_HASHES = {
    "std_msgs/msg/String": STRING_HASH,
    "std_msgs/msg/Header": "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
    "builtin_interfaces/msg/Time": "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    "sensor_msgs/msg/Image": "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
    "sensor_msgs/msg/CameraInfo": "RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275",
    "sensor_msgs/msg/CompressedImage": "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a",
    "geometry_msgs/msg/TransformStamped": "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
    "tf2_msgs/msg/TFMessage": "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
}


def test_dds_type_names() -> None:
    assert zk.dds_type_name("sensor_msgs/msg/Image") == "sensor_msgs::msg::dds_::Image_"
    assert zk.dds_type_name("std_msgs/String") == "std_msgs::msg::dds_::String_"
    assert (
        zk.dds_type_name("interseg_msgs/msg/PrimitiveRequest")
        == "interseg_msgs::msg::dds_::PrimitiveRequest_"
    )


@pytest.mark.parametrize("msgtype,expected", sorted(JAZZY_HASHES.items()))
def test_type_hashes_are_those_of_jazzy(msgtype: str, expected: str) -> None:
    assert zk.ROS_DISTRO == "jazzy"
    assert zk.type_hash(msgtype) == expected


def test_our_messages_have_their_own_stable_hashes() -> None:
    req, res = (
        zk.type_hash("interseg_msgs/msg/PrimitiveRequest"),
        zk.type_hash("interseg_msgs/msg/PrimitiveResult"),
    )
    assert req.startswith("RIHS01_") and len(req) == 7 + 64 and req != res
    assert zk.type_hash("interseg_msgs/msg/PrimitiveRequest") == req  # deterministic


def test_topic_key_expressions_match_the_design_examples() -> None:
    assert zk.topic_keyexpr(0, "/chatter", "std_msgs/msg/String") == (
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    # a relative name joins the node namespace
    assert zk.topic_keyexpr(0, "chatter", "std_msgs/msg/String", namespace="/robot1") == (
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    assert zk.topic_keyexpr(3, "/camera/rgb/image_raw", "sensor_msgs/msg/Image") == (
        "3/camera/rgb/image_raw/sensor_msgs::msg::dds_::Image_/" + JAZZY_HASHES["sensor_msgs/msg/Image"]
    )


def test_liveliness_tokens_match_the_design_examples() -> None:
    assert zk.node_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener") == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    )
    assert zk.entity_token(
        2,
        "aac3178e146ba6f1fc6e6a4085e77f21",
        0,
        10,
        zk.SUBSCRIPTION,
        "listener",
        "/chatter",
        "std_msgs/msg/String",
        zk.Qos(depth=10),
    ) == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
        f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
    )
    assert zk.entity_token(
        2,
        "8b20917502ee955ac4476e0266340d5c",
        0,
        10,
        zk.PUBLISHER,
        "talker",
        "/chatter",
        "std_msgs/msg/String",
        zk.Qos(depth=7),
    ) == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
    )


def test_namespaces_are_mangled() -> None:
    tok = zk.entity_token(
        0,
        "ab",
        0,
        3,
        zk.PUBLISHER,
        "cam",
        "image_raw",
        "sensor_msgs/msg/Image",
        zk.SENSOR_DATA,
        namespace="/robot1/head",
    )
    parts = tok.split("/")
    assert parts[6:10] == ["%", "%robot1%head", "cam", "%robot1%head%image_raw"]
    assert zk.node_token(0, "ab", 0, "cam", namespace="/robot1").endswith("/NN/%/%robot1/cam")


def test_qos_strings_follow_the_rmw_zenoh_defaults() -> None:
    # defaults (reliable, volatile, keep last 42, infinite durations, automatic) stay empty
    assert zk.ZENOH_DEFAULT_QOS.keyexpr() == ":" * 2 + "," + ":,:,:,,"
    assert zk.SENSOR_DATA.keyexpr() == "2::,5:,:,:,,"  # best effort, keep last 5
    assert zk.TF_STATIC.keyexpr() == ":1:,1:,:,:,,"  # transient local, keep last 1
    assert zk.Qos(history=zk.KEEP_ALL, depth=42, deadline=(1, 500)).keyexpr() == "::2,:1,500:,:,,"


def test_tokens_parse_back() -> None:
    tok = zk.entity_token(
        0, "ab12", 0, 4, zk.SUBSCRIPTION, "interseg", "/tf_static", "tf2_msgs/msg/TFMessage", zk.TF_STATIC
    )
    e = zk.parse_token(tok)
    assert e is not None and e.kind == "MS" and e.topic == "/tf_static" and e.node == "interseg"
    assert e.dds_type == "tf2_msgs::msg::dds_::TFMessage_" and e.qos == ":1:,1:,:,:,,"
    assert e.type_hash == JAZZY_HASHES["tf2_msgs/msg/TFMessage"]
    node = zk.parse_token(zk.node_token(5, "ab12", 0, "interseg"))
    assert node is not None and node.kind == "NN" and node.domain == 5 and node.namespace == ""
    assert zk.parse_token("@ros2_lv/0/x") is None and zk.parse_token("0/chatter/a/b") is None


def test_gid_is_the_xxh3_128_of_the_token_low_half_first() -> None:
    import xxhash

    tok = zk.node_token(0, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener")
    g = zk.gid(tok)
    assert len(g) == 16
    # the canonical XXH3-128 digest is high64 then low64, big-endian; rmw_zenoh copies low64 then
    # high64 from memory on a little-endian host: exactly the reversed canonical bytes
    assert g == xxhash.xxh3_128_digest(tok.encode())[::-1]
    assert zk.gid(tok + "x") != g


def test_attachment_layout_is_the_design_documents() -> None:
    from zenoh import ext

    gid = bytes(range(16))
    att = zk.Attachment(7, 1_700_000_000_123_456_789, gid)
    data = att.encode()
    assert len(data) == 8 + 8 + 1 + 16
    assert data[:8] == (7).to_bytes(8, "little")
    assert data[8:16] == (1_700_000_000_123_456_789).to_bytes(8, "little")
    assert data[16] == 16 and data[17:] == gid
    # what zenoh's own serializer makes of (int64, int64, 16 bytes): zenoh-cpp's does the same
    assert data == ext.z_serialize((ext.Int64(7), ext.Int64(1_700_000_000_123_456_789), gid)).to_bytes()
    assert zk.Attachment.decode(data) == att
    with pytest.raises(RobotError, match="GID length"):
        zk.Attachment.decode(data[:16] + bytes([8]) + data[17:])
