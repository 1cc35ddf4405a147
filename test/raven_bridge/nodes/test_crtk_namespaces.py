"""The namespaces of the mock arms' CRTK topics: the arm names, or a preset such as the Raven II
crtk branch's arm1 / arm2 with its grasp1 device."""

from __future__ import annotations

import pytest

from raven_bridge.nodes.driver_commands import crtk_namespaces, grasp_namespace


def test_the_default_is_the_arm_names():
    assert crtk_namespaces({"arms": ["left", "right"], "crtk_namespaces": [""]}) == {
        "left": "left", "right": "right"}


def test_the_raven_preset_names_each_arm():
    assert crtk_namespaces({"arms": ["left", "right"], "crtk_namespaces": ["arm1", "arm2"]}) == {
        "left": "arm1", "right": "arm2"}


@pytest.mark.parametrize("names", [["arm1"], ["arm1", "arm1"], ["arm 1", "arm2"], ["1a", "b"]])
def test_a_bad_list_is_refused_naming_the_parameter(names):
    with pytest.raises(ValueError, match="crtk_namespaces"):
        crtk_namespaces({"arms": ["left", "right"], "crtk_namespaces": names})


@pytest.mark.parametrize("name", ["", "grasp 1", "1grasp", "jaw/x"])
def test_a_bad_grasp_namespace_is_refused_naming_the_parameter(name):
    with pytest.raises(ValueError, match="grasp_namespace"):
        grasp_namespace({"grasp_namespace": name})


def test_the_arm_answers_under_its_namespace(start_process, ros):
    from suture_planner.ros.crtk_client import CrtkArmClient

    driver = start_process("mock_raven_node", "--ros-args", "-p", "arms:=['right']",
                           "-p", "crtk_namespaces:=[arm2]", "-p", "grasp_namespace:=grasp1")
    arm = CrtkArmClient(ros.node, "/arm2", lambda done, seconds: ros.spin_until(done, seconds))
    assert arm.connected(20.0), driver.output()
    assert arm.enable(10.0).ok and arm.home(20.0).ok
    assert arm.joint_names[0] == "right_shoulder"
    assert ros.node.count_publishers("/right/measured_js") == 0
    assert ros.spin_until(lambda: ros.node.count_publishers("/arm2/grasp1/measured_js") == 1,
                          10.0)
