"""Regenerate docs/ros2_reference.md from suture_planner/ros/contract.py: names, frames, QoS,
every node's parameters and the launch arguments.

Run from the repository root: `python -m docs.make_ros_reference`.
test/docs/test_make_ros_reference.py fails when the page and the contract differ.
"""

from __future__ import annotations

import math
from pathlib import Path

from suture_planner.ros import contract

OUTPUT = Path(__file__).resolve().parent / "ros2_reference.md"


def _value(value) -> str:
    if isinstance(value, float):  # a double shows as one: 1.0, not 1
        text = f"{value:.6g}"
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return repr(value) if value == "" else str(value)


def _range(spec: contract.ParameterSpec) -> str:
    if spec.range is None:
        return ""
    low, high = spec.range
    return f"[{_value(float(low))}, {_value(float(high))}]".replace(f"{math.pi / 4:.6g}", "pi/4")


def _parameters(node: str, parameters: dict[str, contract.ParameterSpec], source: str
                ) -> list[str]:
    lines = [f"### {node} ({source})", "",
             "| parameter | default | range | what (unit) |", "|---|---|---|---|"]
    for name, spec in parameters.items():
        fixed = " Read-only: set at start." if spec.read_only else ""
        lines.append(f"| `{name}` | `{_value(spec.default)}` | {_range(spec)} | "
                     f"{spec.description}.{fixed} |")
    return [*lines, ""]


def _names() -> list[str]:
    arm = "<arm>"
    rows = [
        ("service", contract.PLAN_SUTURE_SERVICE, "suture_msgs/srv/PlanSuture"),
        ("service", contract.SOLVE_IK_SERVICE, "suture_msgs/srv/SolveTrajectoryIK"),
        ("service", contract.ESTOP_SERVICE, "std_srvs/srv/Trigger: stop and hold both arms"),
        ("service", contract.ESTOP_RESET_SERVICE, "std_srvs/srv/Trigger: allow motion again"),
        ("action", contract.execute_trajectory_action(arm), "suture_msgs/action/ExecuteTrajectory"),
        ("topic", contract.TIP_PATH_TOPIC, "nav_msgs/Path, latched (transient local, depth 1)"),
        ("topic", contract.PLAN_MARKERS_TOPIC, "visualization_msgs/MarkerArray, latched"),
        ("topic", contract.JOINT_STATES_TOPIC, "sensor_msgs/JointState, both arms"),
        *(("topic", contract.arm_topic(arm, t), "CRTK-style state of one arm")
          for t in contract.ARM_STATE_TOPICS),
        ("topic", contract.arm_topic(arm, contract.SERVO_TOPIC), "sensor_msgs/JointState command"),
    ]
    return ["| kind | name | type, meaning |", "|---|---|---|",
            *(f"| {kind} | `{name}` | {what} |" for kind, name, what in rows), ""]


def render() -> str:
    """The whole page."""
    frames = ", ".join(f"`{f}`" for f in contract.ARM_BASE_FRAMES.values())
    lines = [
        "# ROS 2 reference (generated)", "",
        "Generated from `suture_planner/ros/contract.py` by `python -m docs.make_ros_reference`;",
        "do not edit by hand. How to use them: [ros2.md](ros2.md).", "",
        "## Names", "", f"Arms: {', '.join(contract.ARMS)} (`{'<arm>'}` below).", "",
        *_names(),
        "## Frames", "",
        f"`{contract.ROBOT_FRAME}` (the robot base), the arm bases {frames} (fixed in it) and "
        f"the wound frame `{contract.WOUND_FRAME}` of a plan.", "",
        "## Parameters", "",
        "SI units. `ros2 param describe` shows each description and range; an integer is taken",
        "for a double (`ros2 param set /planner_node trajectory.handoff_dwell 3`).", "",
    ]
    for node, parameters in contract.NODE_PARAMETERS.items():
        lines += _parameters(node, parameters, f"`config/{contract.PARAMETER_FILES[node]}`")
    lines += _parameters("suture_recorder", contract.RECORDER_PARAMETERS,
                         "set by its `--discovery-period` and `--flush-interval` flags")
    lines += ["## Launch arguments (`launch/suture.launch.py`)", "",
              "| argument | default | what |", "|---|---|---|"]
    lines += [f"| `{name}` | `{_value(default)}` | {what} |"
              for name, (default, what) in contract.LAUNCH_ARGUMENTS.items()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    OUTPUT.write_text(render())
    print(f"wrote {OUTPUT}")
