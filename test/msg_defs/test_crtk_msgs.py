"""Our crtk_msgs is the release's: the same type hashes (RIHS01) as crtk_msgs 1.3.0.

The hashes below were computed by rosidl on Jazzy from the release's files
(collaborative-robotics/crtk_msgs 1.3.0). A type with the same names, fields and types has the
same hash, and only then do DDS peers built against the release match ours. When a crtk_msgs
was already installed (tools/setup_env.sh then uses it), this checks that one.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

RELEASE_HASHES = {
    "crtk_msgs/msg/OperatingState":
        "RIHS01_5cc57eea589b217fe5194bf2735b91d4a7f2dd5ac1245ae657f7ea7590c2c80e",
    "crtk_msgs/msg/StringStamped":
        "RIHS01_83efb802e6596e03f69ac322e3231037329946f2bd13ed48874d97f5b8f5db1d",
    "crtk_msgs/srv/QueryForwardKinematics":
        "RIHS01_5906fc58a120dbfa461f62abf0cd0d6e57d0967fa79ea4838b2d342e06d65323",
    "crtk_msgs/srv/QueryInverseKinematics":
        "RIHS01_a2ead2f28d548d1b8589033207d18095262a0a07cf3eb290cb4af77b679960be",
    "crtk_msgs/srv/TriggerOperatingState":
        "RIHS01_364ceef23563859e687f916bb77ba0c376c081cccce83eb6c576e14a6f8f8372",
}


@pytest.mark.parametrize("type_name", list(RELEASE_HASHES))
def test_the_built_type_description_has_the_release_hash(type_name):
    """rosidl's type description of each interface, as installed (share/crtk_msgs/.../X.json)."""
    from ament_index_python.packages import get_package_share_directory

    package, kind, name = type_name.split("/")
    described = json.loads((Path(get_package_share_directory(package)) / kind /
                            f"{name}.json").read_text())
    hashes = {entry["type_name"]: entry["hash_string"] for entry in described["type_hashes"]}
    assert hashes[type_name] == RELEASE_HASHES[type_name]


@pytest.mark.parametrize("type_name", ["crtk_msgs/msg/OperatingState",
                                       "crtk_msgs/msg/StringStamped"])
def test_the_hash_on_the_wire_is_the_release_hash(ros, type_name):
    """What rmw announces to peers for a publisher of the type (the generated type support)."""
    import importlib

    _, _, name = type_name.split("/")
    message = getattr(importlib.import_module("crtk_msgs.msg"), name)
    topic = f"/crtk_hash_check_{name.lower()}"
    ros.node.create_publisher(message, topic, 10)
    info = ros.node.get_publishers_info_by_topic(topic)
    assert len(info) == 1
    assert str(info[0].topic_type_hash) == RELEASE_HASHES[type_name]


def test_operating_state_has_the_release_fields():
    from crtk_msgs.msg import OperatingState

    assert OperatingState.get_fields_and_field_types() == {
        "header": "std_msgs/Header", "state": "string", "is_homed": "boolean",
        "is_busy": "boolean"}
