"""ros/interseg_msgs is a ROS package whose messages are the ones recordings embed."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PKG = REPO / "ros" / "interseg_msgs"
EMBEDDED = REPO / "interseg_cli" / "msg"


def test_msg_files_are_the_embedded_definitions() -> None:
    ours = {p.name: p.read_text() for p in EMBEDDED.glob("*.msg")}
    pkg = {p.name: p.read_text() for p in (PKG / "msg").glob("*.msg")}
    assert ours and pkg == ours


def test_cmake_and_package_xml_name_every_message_and_dependency() -> None:
    cmake = (PKG / "CMakeLists.txt").read_text()
    listed = re.search(r"set\(MSG_FILES ([^)]*)\)", cmake).group(1).split()  # type: ignore[union-attr]
    assert sorted(listed) == sorted(p.name for p in (PKG / "msg").glob("*.msg"))
    assert "rosidl_generate_interfaces(" in cmake and "add_message_files(" in cmake
    root = ET.parse(PKG / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "interseg_msgs"
    deps = {e.text for e in root if e.tag.endswith("depend")}
    used = set()
    for p in (PKG / "msg").glob("*.msg"):
        for line in p.read_text().splitlines():
            m = re.match(r"\s*([a-z_]+)/\w+", line)
            if m:
                used.add(m.group(1))
    assert used == {"std_msgs", "geometry_msgs", "builtin_interfaces"}
    assert used <= deps
    assert {"ament_cmake", "rosidl_default_generators", "catkin", "message_generation"} <= deps
    assert "rosidl_interface_packages" in {e.text for e in root.iter("member_of_group")}


@pytest.mark.parametrize("name", ["ActionEvent", "ObjectContacts"])
def test_the_ros1_build_gives_the_definition_and_md5_our_bags_carry(tmp_path: Path, name: str) -> None:
    """The CMakeLists' ROS 1 rewrite (builtin_interfaces/Time -> time) compiled as genmsg would
    (rosbags computes the same definition text and MD5) matches the connection of a .bag."""
    import numpy as np
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from interseg_cli.io.types import ActionEvent, ObjectContacts
    from interseg_cli.io.writer import RecordingWriter

    text = (PKG / "msg" / f"{name}.msg").read_text().replace("builtin_interfaces/Time", "time")
    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg(text, f"interseg_msgs/msg/{name}"))
    msgdef, md5 = ts.generate_msgdef(f"interseg_msgs/msg/{name}", ros_version=1)
    bag = tmp_path / "t.bag"
    with RecordingWriter(bag) as w:
        if name == "ActionEvent":
            w.write_action(
                ActionEvent(
                    1,
                    2,
                    "base_link",
                    "grasp",
                    np.zeros(3),
                    0.0,
                    "expert",
                    0,
                    0,
                    np.full(5, 0.2),
                    1,
                    True,
                    1,
                    "",
                )
            )
        else:
            w.write_contacts(
                ObjectContacts(
                    1, "base_link", np.array([1, 2]), np.array([[1, 2]]), np.zeros(0), np.zeros((2, 7))
                )
            )
    with Reader(bag) as r:
        (conn,) = r.connections
    assert conn.msgtype == f"interseg_msgs/msg/{name}"
    assert (conn.digest, conn.msgdef.data) == (md5, msgdef)
