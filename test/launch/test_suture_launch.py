"""launch/suture.launch.py cannot run here (launch is not on PyPI): it compiles, and what it
names (arguments, nodes, parameter files, driver parameters) exists in the contract and the
package."""

from __future__ import annotations

import ast
from pathlib import Path

from suture_planner.ros import contract

ROOT = Path(__file__).resolve().parents[2]
LAUNCH_FILE = ROOT / "launch" / "suture.launch.py"


def _tree() -> ast.Module:
    return ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))


def _constant(name: str):
    for node in _tree().body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == name
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"{LAUNCH_FILE.name} defines no {name}")


def test_the_launch_file_compiles_and_declares_the_contract_arguments():
    compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), "exec")
    source = LAUNCH_FILE.read_text()
    assert "DeclareLaunchArgument(name" in source and "LAUNCH_ARGUMENTS.items()" in source
    assert {"composed", "planner_params", "ik_params", "driver_params", "driver_arm",
            "robot_state_publisher"} <= set(contract.LAUNCH_ARGUMENTS)


def test_its_nodes_and_parameter_files_are_the_contract_ones():
    nodes = dict(_constant("NODES"))
    assert set(nodes) == set(contract.NODE_PARAMETERS)
    for node, argument in nodes.items():
        default, _ = contract.LAUNCH_ARGUMENTS[argument]
        assert default == contract.PARAMETER_FILES[node]
        assert (ROOT / "config" / default).is_file()
    entry_points = (ROOT / "setup.py").read_text()
    for executable in (*nodes, "suture_bringup"):
        assert f'"{executable} = ' in entry_points, executable


def test_the_driver_error_arguments_set_real_driver_parameters():
    for argument, parameter in contract.DRIVER_ERROR_ARGUMENTS.items():
        assert argument in contract.LAUNCH_ARGUMENTS
        assert parameter in contract.MOCK_RAVEN_PARAMETERS, parameter
    assert {"noise_std", "latency", "left_joint_offset", "right_joint_offset"} <= set(
        contract.DRIVER_ERROR_ARGUMENTS)


def test_robot_state_publisher_is_only_used_when_installed():
    source = LAUNCH_FILE.read_text()
    assert "PackageNotFoundError" in source and '"robot_state_publisher"' in source
    assert "<exec_depend>robot_state_publisher</exec_depend>" in (ROOT / "package.xml").read_text()
