"""Planner, Raven II IK and mock driver on a full ROS 2 Jazzy install.

`ros2 launch suture_planner suture.launch.py [composed:=true] [driver_arm:=left]
[planner_params:=my_planner.yaml] [noise_std:="[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"] ...`
(`ros2 launch suture_planner suture.launch.py --show-args` lists them all). The arguments and
their defaults are in suture_planner/ros/contract.py (LAUNCH_ARGUMENTS); the same nodes run
without launch through `suture_bringup [--separate]`.
"""

import os

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from suture_planner.ros.contract import DRIVER_ERROR_ARGUMENTS, LAUNCH_ARGUMENTS

PACKAGE = "suture_planner"
NODES = (("planner_node", "planner_params"), ("raven_ik_node", "ik_params"),
         ("mock_raven_node", "driver_params"))


def _argument(context, name):
    return LaunchConfiguration(name).perform(context).strip()


def _parameter_file(context, name):
    """A parameter file argument: a name in the package's config/, or a path."""
    value = _argument(context, name)
    if os.sep in value or os.path.isabs(value):
        return value
    return os.path.join(get_package_share_directory(PACKAGE), "config", value)


def _overrides(context):
    """Node name -> parameters set by launch arguments (only the arguments given)."""
    driver = {parameter: yaml.safe_load(_argument(context, argument))
              for argument, parameter in DRIVER_ERROR_ARGUMENTS.items()
              if _argument(context, argument)}
    ik = {"driver_arm": _argument(context, "driver_arm")} if _argument(context,
                                                                         "driver_arm") else {}
    return {"planner_node": {}, "raven_ik_node": ik, "mock_raven_node": driver}


def _robot_state_publisher(context):
    """robot_state_publisher on the Raven II URDF, if asked for and installed."""
    wanted = _argument(context, "robot_state_publisher").lower()
    if wanted == "false":
        return []
    try:
        get_package_share_directory("robot_state_publisher")
    except PackageNotFoundError:
        if wanted == "true":
            raise RuntimeError("robot_state_publisher:=true, but robot_state_publisher is not "
                               "installed (apt install ros-jazzy-robot-state-publisher)") from None
        return []
    urdf = os.path.join(get_package_share_directory(PACKAGE), "urdf", "raven_ii.urdf")
    with open(urdf, encoding="utf-8") as file:
        description = file.read()
    return [Node(package="robot_state_publisher", executable="robot_state_publisher",
                 output="screen", parameters=[{"robot_description": description}])]


def _nodes(context):
    files = {node: _parameter_file(context, argument) for node, argument in NODES}
    overrides = _overrides(context)
    if _argument(context, "composed").lower() == "true":
        # One process: each file's section names its node; the overrides apply to all three,
        # and each node takes only the parameters it declares.
        merged = {k: v for node in overrides for k, v in overrides[node].items()}
        nodes = [Node(package=PACKAGE, executable="suture_bringup", output="screen",
                      parameters=[*files.values(), *([merged] if merged else [])])]
    else:
        nodes = [Node(package=PACKAGE, executable=node, output="screen",
                      parameters=[files[node], *([overrides[node]] if overrides[node] else [])])
                 for node, _ in NODES]
    return nodes + _robot_state_publisher(context)


def generate_launch_description():
    discovery = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "LOCALHOST"
    return LaunchDescription([
        # DDS stays on this machine unless the caller's environment says otherwise.
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", discovery),
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, description) in LAUNCH_ARGUMENTS.items()),
        OpaqueFunction(function=_nodes),
    ])
