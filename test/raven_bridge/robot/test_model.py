"""URDF location/loading, joint facts and the jaw ↔ grasp-yaw mapping."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from raven_bridge.robot import joints
from raven_bridge.robot.model import load_arm_model, load_robot_model, urdf_path, urdf_xml


def test_urdf_found_and_loads() -> None:
    assert urdf_path().is_file()
    robot = load_robot_model()
    for arm in joints.ARMS:
        for name in joints.joint_names(arm):
            assert robot.existJointName(name)
        for link in ("base", "tool", "needle_grasp", "jaw1_link", "jaw2_link"):
            assert robot.existFrame(f"{arm}_{link}")
    assert robot.existFrame("raven_base")


def test_urdf_limits_match_the_facts_sheet() -> None:
    root = ET.parse(urdf_path()).getroot()
    for arm in joints.ARMS:
        for name, lower, upper, velocity in zip(
            joints.joint_names(arm), joints.LOWER, joints.UPPER, joints.VELOCITY_LIMIT, strict=True
        ):
            limit = root.find(f"joint[@name='{name}']/limit")
            assert float(limit.get("lower")) == pytest.approx(lower, abs=1e-12)
            assert float(limit.get("upper")) == pytest.approx(upper, abs=1e-12)
            assert float(limit.get("velocity")) == pytest.approx(velocity)
    assert np.rad2deg(joints.UPPER[[0, 1, 3, 4, 5]]).round(6).tolist() == [90, 135, 182, 70, 105]
    assert joints.LOWER[2] == 0.23 and joints.UPPER[2] == 0.56


def test_every_link_has_an_inertial() -> None:
    root = ET.parse(urdf_path()).getroot()
    assert all(link.find("inertial") is not None for link in root.iter("link"))


def test_urdf_xml_overrides_the_base_placement() -> None:
    base = pin.SE3(
        pin.utils.rotate("y", 0.3) @ pin.utils.rotate("x", np.pi), np.array([0.1, 0.2, -0.3])
    )
    robot = pin.buildModelFromXML(urdf_xml({"right": base.homogeneous}))
    data = robot.createData()
    pin.framesForwardKinematics(robot, data, pin.neutral(robot))
    placed = data.oMf[robot.getFrameId("right_base")].homogeneous
    np.testing.assert_allclose(placed, base.homogeneous, atol=1e-12)
    with pytest.raises(ValueError):
        urdf_xml({"centre": np.eye(4)})


def test_arm_model_is_the_six_dof_chain_in_the_arm_base() -> None:
    chain = load_arm_model("left")
    assert list(chain.model.names[1:]) == [
        "left_shoulder", "left_elbow", "left_ins", "left_roll", "left_wrist", "left_grasp_yaw_b",
    ]  # fmt: skip
    data = chain.model.createData()
    pin.framesForwardKinematics(chain.model, data, pin.neutral(chain.model))
    np.testing.assert_allclose(
        data.oMf[chain.model.getFrameId("left_base")].homogeneous, np.eye(4), atol=1e-15
    )


def test_jaw_mapping_round_trip() -> None:
    rng = np.random.default_rng(0)
    for yaw, opening in rng.uniform(-1.0, 1.0, size=(20, 2)):
        jaw1, jaw2 = joints.jaws(yaw, opening)
        assert joints.grasp_yaw(jaw1, jaw2) == pytest.approx(yaw)
        assert joints.grasp_opening(jaw1, jaw2) == pytest.approx(opening)


def test_yaw_limit_keeps_both_jaws_in_range() -> None:
    for opening in np.deg2rad([0.0, 60.0, 90.0, 150.0]):
        limit = joints.yaw_limit(opening)
        for yaw in (-limit, limit):
            assert np.all(np.abs(joints.jaws(yaw, opening)) <= joints.JAW_LIMIT + 1e-12)
        assert np.max(np.abs(joints.jaws(limit + 0.01, opening))) > joints.JAW_LIMIT
    assert joints.yaw_limit(np.deg2rad(90.0)) == pytest.approx(np.deg2rad(60.0))


def test_unknown_arm_raises() -> None:
    with pytest.raises(ValueError):
        joints.joint_names("gold")


def test_the_source_tree_urdf_is_found_without_an_install(monkeypatch) -> None:
    """Outside a colcon install (no AMENT_PREFIX_PATH) the URDF comes from the source tree."""
    from raven_bridge.robot import model

    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    path = model.urdf_path()
    assert path.is_file(), path
    assert path.parent.name == "urdf" and path.name == model.URDF_NAME
