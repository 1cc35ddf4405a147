"""The package's ROS contract: names of topics, services, actions, frames and arms, the QoS
profiles, and every node's parameters with their defaults, units and ranges.

One place for what other programs rely on. The nodes, the trial runner and analysis, the tests
and the docs import these names; ``test/suture_planner/ros/test_contract.py`` checks
``config/*.yaml`` and the parameters each running node declares against this module.
Parameters are SI (m, rad, s), like every message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from raven_bridge.robot.joint_errors import JOINT_NOISE_STD
from raven_bridge.robot.joints import ARMS
from raven_bridge.robot.servo_safety import DEFAULT_STEP_LIMIT
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.workcell import ROBOT_FRAME
from suture_planner.ros import conversions

__all__ = ["ARMS", "ROBOT_FRAME"]  # re-exported: their science-layer homes define them

# --- frames ------------------------------------------------------------------------------------

#: Each arm's base (its remote centre of motion, DH frame 0) in the URDF, fixed in ROBOT_FRAME.
ARM_BASE_FRAMES: dict[str, str] = {arm: f"{arm}_base" for arm in ARMS}
#: The wound frame of a plan (x across the wound toward the entry side, z out of the tissue).
WOUND_FRAME = "wound"

# --- services and actions ----------------------------------------------------------------------

PLAN_SUTURE_SERVICE = "/plan_suture"                # suture_msgs/srv/PlanSuture
SOLVE_IK_SERVICE = "/solve_trajectory_ik"           # suture_msgs/srv/SolveTrajectoryIK
PLAN_WOUND_SERVICE = "/plan_wound"                  # suture_msgs/srv/PlanWound
ESTOP_SERVICE = "/estop"                            # std_srvs/srv/Trigger: hold both arms
ESTOP_RESET_SERVICE = "/estop_reset"                # std_srvs/srv/Trigger: allow motion again


def execute_trajectory_action(arm: str) -> str:
    """The ExecuteTrajectory action of one arm (suture_msgs/action/ExecuteTrajectory)."""
    return f"/{arm}/execute_trajectory"


# --- topics ------------------------------------------------------------------------------------

TIP_PATH_TOPIC = "/planned_tip_path"                # nav_msgs/Path, latched
PLAN_MARKERS_TOPIC = "/plan_markers"                # visualization_msgs/MarkerArray, latched
JOINT_STATES_TOPIC = "/joint_states"                # sensor_msgs/JointState, both arms
ARM_STATE_TOPICS = ("measured_js", "setpoint_js", "measured_cp")  # CRTK-style, per arm
SERVO_TOPIC = "servo_jp"                            # sensor_msgs/JointState command, per arm
OPERATING_STATE_TOPIC = "operating_state"           # crtk_msgs/OperatingState, per arm, latched
STATE_COMMAND_TOPIC = "state_command"               # crtk_msgs/StringStamped command, per arm
SETPOINT_CP_TOPIC = "setpoint_cp"                   # geometry_msgs/PoseStamped, per arm
#: CRTK joint commands per arm (sensor_msgs/JointState): streamed (servo_*) or interpolated
#: (move_*), absolute (*_jp) or relative to the setpoint (*_jr).
JOINT_COMMAND_TOPICS = ("servo_jp", "servo_jr", "move_jp", "move_jr")
CARTESIAN_COMMAND_TOPICS = ("servo_cp", "move_cp")  # geometry_msgs/PoseStamped, per arm
HOLD_TOPIC, FREE_TOPIC = "hold", "free"             # std_msgs/Empty, per arm
ESTOP_STATE_TOPIC = "/estop_engaged"                # std_msgs/Bool, latched: the e-stop holds
DIAGNOSTICS_TOPIC = "/diagnostics"                  # diagnostic_msgs/DiagnosticArray: refusals


def arm_topic(arm: str, topic: str) -> str:
    """A per-arm topic, e.g. ``/left/measured_js``."""
    return f"/{arm}/{topic}"


MEASURED_JS_TOPICS: dict[str, str] = {arm: arm_topic(arm, "measured_js") for arm in ARMS}
#: What the trial runner records of the live system, and writes itself.
TRIAL_MARKER_TOPIC = "/trial/marker"
TRIAL_PLAN_REQUEST_TOPIC = "/trial/plan_request"
TRIAL_PLAN_RESPONSE_TOPIC = "/trial/plan_response"
TRIAL_IK_TOPIC = "/trial/ik"
TRIAL_WOUND_REQUEST_TOPIC = "/trial/wound_request"    # a wound trial's PlanWound request
TRIAL_WOUND_RESPONSE_TOPIC = "/trial/wound_response"  # ... and its answer
TRIAL_WOUND_REPLAN_TOPIC = "/trial/wound_replan"  # --replan: PlanWound response, reason in message
TRIAL_TRUTH_TOPIC = "/trial/truth"                  # suture_msgs/msg/TrialTruth (--inject-errors)

# --- QoS ---------------------------------------------------------------------------------------

#: The latest plan, kept for late joiners such as RViz (transient local, reliable, depth 1).
LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
#: History of the driver's state publishers: 5 s of measured_js at 1 kHz, so that a reliable
#: subscriber (a bag recorder) that falls behind for a while catches up instead of losing samples.
STATE_QOS_DEPTH = 5000
#: Depth of the CRTK command subscriptions (reliable, volatile, keep last): the CRTK client's
#: keep-last-10. A driver that falls behind a stream then drops the oldest commands instead of
#: queueing them into staleness; a volatile reader matches the client's latched state_command
#: without replaying a command sent to an earlier driver.
COMMAND_QOS_DEPTH = 10

# --- parameters --------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter: its default (which fixes its type), what it means with its unit,
    the closed range a number must lie in (None: no range), and whether it is fixed at start."""

    default: Any
    description: str
    range: tuple[float, float] | None = None
    read_only: bool = False


def _spec(default: Any, description: str, low: float | None = None, high: float | None = None,
          read_only: bool = False) -> ParameterSpec:
    return ParameterSpec(default, description, None if low is None else (low, high), read_only)


_WEIGHT = "weight of the {} term in the cost, when a request sets use_node_defaults [1]"

PLANNER_PARAMETERS: dict[str, ParameterSpec] = {
    "catalog_file": _spec("", "needle catalogue file (CSV, YAML or JSON); '' = the built-in one"),
    "default_frame": _spec(ROBOT_FRAME, "frame of a request whose wound_frame.header.frame_id "
                                        "is empty, and so of its plan"),
    "search.diameter_min": _spec(0.010, "smallest needle diameter d_c of the continuous "
                                        "search [m]", 0.0, 0.2),
    "search.diameter_max": _spec(0.077, "largest needle diameter d_c of the continuous "
                                        "search [m]", 0.0, 0.2),
    **{f"default_weights.{term}": _spec(1.0, _WEIGHT.format(term.replace("_", " ")), 0.0, 1e6)
       for term in ("entry_angle", "entry_error", "depth", "symmetry", "exit_angle",
                    "exit_error")},
    "default_constraints.min_grasp_length": _spec(
        0.010, "shortest graspable needle length outside the tissue at hand-off, l_ins [m]",
        0.0, 0.2),
    "default_constraints.tissue_clearance": _spec(
        0.008, "clearance of the needle above the wound edges at bite and extraction, h_ti [m]",
        0.0, 0.2),
    "trajectory.angle_step": _spec(math.radians(1.0), "largest needle rotation between two "
                                                      "trajectory samples [rad]", 0.0,
                                   math.pi / 4),
    "trajectory.angular_speed": _spec(math.radians(10.0), "nominal needle rotation speed "
                                                          "[rad/s]", 0.0, 10.0),
    "trajectory.approach_distance": _spec(0.010, "approach distance along the tissue normal "
                                                 "before the bite [m]", 0.0, 0.2),
    "trajectory.approach_speed": _spec(0.005, "approach and retreat speed along the tissue "
                                              "normal [m/s]", 0.0, 0.2),
    "trajectory.retreat_distance": _spec(0.010, "retreat distance along the tissue normal after "
                                                "the extraction [m]", 0.0, 0.2),
    "trajectory.handoff_dwell": _spec(2.0, "time both instruments hold the needle at the "
                                           "hand-off [s]", 0.0, 60.0),
    "reach.revolute_margin": _spec(math.radians(5.0), "/plan_wound: margin every IK solution "
                                   "keeps from the revolute joints' limits [rad]", 0.0,
                                   math.radians(19.0)),
    "reach.insertion_margin": _spec(0.005, "/plan_wound: margin every IK solution keeps from "
                                    "the insertion's limits [m]", 0.0, 0.16),
}

_PER_JOINT = " per joint [shoulder, elbow, ins, roll, wrist, jaw1, jaw2] (rad; ins in m)"
_ERROR = "error model of every plan's prediction (docs/uncertainty.md): standard deviation of "
_ERROR_DEFAULTS = conversions.error_model_to_parameters(ErrorModel())
_ERROR_FIELDS = {
    "tissue_angle_std": ("the measured tissue angle [rad]", 0.0, 1.0),
    "entry_exit_distance_std": ("the measured entry-exit distance [m]", 0.0, 0.05),
    "wound_width_std": ("the measured wound width [m]", 0.0, 0.05),
    "wound_position_std": ("the measured wound frame's origin along each suture-plane axis "
                           "[m]", 0.0, 0.05),
    "wound_rotation_std": ("the measured wound frame's turn about the needle axis [rad]",
                           0.0, 1.0),
    "grasp_position_std": ("the needle's grasp position along the needle [m]", 0.0, 0.05),
    "grasp_angle_std": ("the needle's angle in the jaw, in its plane [rad]", 0.0, 1.0),
    "joint_offset_std": ("the constant joint offsets, as the mock driver's trials draw them,"
                         + _PER_JOINT, None, None),
    "joint_noise_std": ("the joint sensor noise, as the mock driver adds it," + _PER_JOINT,
                        None, None),
}
PLANNER_PARAMETERS.update({
    **{f"error_model.{name}": _spec(_ERROR_DEFAULTS[f"error_model.{name}"], _ERROR + meaning,
                                    low, high)
       for name, (meaning, low, high) in _ERROR_FIELDS.items()},
    "error_model.min_success": _spec(0.95, "probability of success a robust request asks for "
                                           "when its min_success is 0, in (0, 1] [1]", 0.0, 1.0),
})

_POSE = "[x, y, z, qx, qy, qz, qw] (m, unit quaternion)"
_PER_JOINT = " per joint [shoulder, elbow, ins, roll, wrist, jaw1, jaw2] (rad; ins in m)"
#: The servo_jp step limit of the driver, and the IK node's default largest solved step.
_STEP_LIMIT = list(DEFAULT_STEP_LIMIT)

IK_PARAMETERS: dict[str, ParameterSpec] = {
    "driver_arm": _spec("right", "arm that drives the needle until the hand-off: left (gold) or "
                                 "right (green); a request may override it"),
    "robot_frame": _spec(ROBOT_FRAME, "frame the joint trajectories are solved in, and that a "
                                      "trajectory with an empty frame_id is taken to be in"),
    **{f"{arm}.base_pose": _spec([0.0], f"pose of the {arm} arm's base in robot_frame as {_POSE}; "
                                        "[0.0] = the URDF's") for arm in ARMS},
    "grasp_offset": _spec([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], "pose of the trajectory's grasp "
                          f"frame in the jaws' needle_grasp frame as {_POSE}"),
    "grasp_opening": _spec(math.radians(10.0), "jaw opening jaw1 + jaw2 while holding the "
                                               "needle [rad]", 0.0, math.radians(120.0)),
    "release_opening": _spec(math.radians(40.0), "jaw opening jaw1 + jaw2 while not holding "
                                                 "the needle [rad]", 0.0, math.radians(120.0)),
    "max_joint_step": _spec(list(_STEP_LIMIT), "largest solved joint step between two samples "
                            "(jaws: the grasp yaw; default the driver's servo_step_limit), each "
                            "> 0," + _PER_JOINT),
}

#: The mock driver's parameters. Only the safety settings (start_tolerance, servo_timeout,
#: servo_step_limit, max_goal_points) apply live; the rest are read-only, so a change is refused.
MOCK_RAVEN_PARAMETERS: dict[str, ParameterSpec] = {
    "arms": _spec(list(ARMS), "arms to simulate, each with its <arm>/ topics and action",
                  read_only=True),
    "crtk_namespaces": _spec([""], "namespace of each arm's CRTK topics, in the order of arms; "
                                   "[''] = the arm names (left, right); the Raven II crtk "
                                   "branch's names: [arm1, arm2]", read_only=True),
    "grasp_namespace": _spec("jaw", "namespace of each arm's grasp device, under the arm's "
                                    "(its measured_js, setpoint_js, servo_jp, move_jp); the "
                                    "dVRK's: jaw, the Raven II crtk branch's: grasp1",
                             read_only=True),
    "start_ready": _spec(False, "true: the arms start ENABLED and homed; false: DISABLED and "
                                "not homed, as a CRTK arm (send enable, then home)",
                         read_only=True),
    "seed": _spec(0, "noise seed: the same seed and commands give the same samples",
                  0, 2**31 - 1, read_only=True),
    "sim_rate": _spec(1000.0, "simulation loop rate [Hz]", 1.0, 10000.0, read_only=True),
    "publish_rate": _spec(1000.0, "<arm>/measured_js rate, a divisor of sim_rate [Hz]",
                          1.0, 10000.0, read_only=True),
    "state_rate": _spec(100.0, "<arm>/setpoint_js, <arm>/measured_cp and /joint_states rate "
                               "[Hz]", 1.0, 10000.0, read_only=True),
    "feedback_rate": _spec(50.0, "ExecuteTrajectory feedback rate [Hz]", 1.0, 1000.0,
                           read_only=True),
    "dynamics": _spec("first_order", "joint tracking model: first_order or second_order",
                      read_only=True),
    "time_constant": _spec(0.01, "first_order: lag time constant, 0 = ideal tracking [s]",
                           0.0, 10.0, read_only=True),
    "bandwidth": _spec(20.0, "second_order: natural frequency [Hz]", 0.01, 1000.0,
                       read_only=True),
    "damping_ratio": _spec(1.0, "second_order: damping ratio [1]", 0.01, 100.0, read_only=True),
    "latency": _spec(0.002, "measurement delay, rounded to whole simulation steps [s]",
                     0.0, 1.0, read_only=True),
    "noise_std": _spec(list(JOINT_NOISE_STD),
                       "standard deviation of the measurement noise" + _PER_JOINT,
                       read_only=True),
    **{f"{arm}.joint_offset": _spec([0.0] * 7, "constant measurement error of the "
                                               f"{arm} arm" + _PER_JOINT, read_only=True)
       for arm in ARMS},
    "path_tolerance": _spec([0.1, 0.1, 0.01, 0.2, 0.2, 0.2, 0.2], "largest |measured - desired| "
                            "while moving, 0 = not checked" + _PER_JOINT, read_only=True),
    "goal_tolerance": _spec([0.01, 0.01, 0.001, 0.02, 0.02, 0.02, 0.02], "largest |measured - "
                            "final| at the end, 0 = not checked" + _PER_JOINT, read_only=True),
    "goal_time_tolerance": _spec(0.5, "time after the end to settle within goal_tolerance [s]",
                                 0.0, 60.0, read_only=True),
    "start_tolerance": _spec(0.01, "largest distance of a point at time_from_start 0 from the "
                                   "setpoint [rad; m for ins]", 1e-9, 1.0),
    "max_goal_points": _spec(20000, "most points in one ExecuteTrajectory goal; a larger goal "
                                    "is rejected in the goal callback", 1, 10_000_000),
    "servo_timeout": _spec(0.1, "servo_jp: a command older than this is refused, and none for "
                                "this long holds the arm [s]", 0.001, 10.0),
    "servo_step_limit": _spec(list(_STEP_LIMIT), "servo_jp: largest step of one command from "
                              "the setpoint, each > 0," + _PER_JOINT),
}

#: suture_recorder's settings (its --discovery-period and --flush-interval flags), shown as
#: read-only parameters with the values in use.
RECORDER_PARAMETERS: dict[str, ParameterSpec] = {
    "discovery_period": _spec(0.5, "how often the recorder looks for new topics and publishers "
                                   "[s]", read_only=True),
    "flush_interval": _spec(1.0, "how often written data is handed to the OS, what a hard kill "
                                 "can lose at most [s]", read_only=True),
}

#: Node name -> its parameters, as config/<file>.yaml holds them.
NODE_PARAMETERS: dict[str, dict[str, ParameterSpec]] = {
    "planner_node": PLANNER_PARAMETERS,
    "raven_ik_node": IK_PARAMETERS,
    "mock_raven_node": MOCK_RAVEN_PARAMETERS,
}
#: Node name -> its parameter file in config/.
PARAMETER_FILES: dict[str, str] = {"planner_node": "planner.yaml", "raven_ik_node": "raven_ik.yaml",
                                   "mock_raven_node": "mock_raven.yaml"}


def defaults(parameters: dict[str, ParameterSpec]) -> dict[str, Any]:
    """The default of each parameter."""
    return {name: spec.default for name, spec in parameters.items()}

# --- launch/suture.launch.py -------------------------------------------------------------------

#: Launch argument -> (default, what it does). File defaults are names in the package's config/.
LAUNCH_ARGUMENTS: dict[str, tuple[str, str]] = {
    "composed": ("false", "true: the three nodes in one process (as suture_bringup); "
                          "false: one process each"),
    "planner_params": (PARAMETER_FILES["planner_node"], "planner_node parameter file "
                                                         "(a name in config/ or a path)"),
    "ik_params": (PARAMETER_FILES["raven_ik_node"], "raven_ik_node parameter file"),
    "driver_params": (PARAMETER_FILES["mock_raven_node"], "mock_raven_node parameter file"),
    "driver_arm": ("", "arm that drives the needle until the hand-off, left or right "
                       "(empty: the ik parameter file's)"),
    "seed": ("", "mock driver: noise seed (empty: the driver file's)"),
    "noise_std": ("", "mock driver: measurement noise per joint, e.g. "
                      "[2.0e-4, 2.0e-4, 2.0e-5, 2.0e-4, 2.0e-4, 2.0e-4, 2.0e-4] (rad; m for ins)"),
    "latency": ("", "mock driver: measurement delay [s]"),
    "left_joint_offset": ("", "mock driver: constant joint error of the left arm, 7 values"),
    "right_joint_offset": ("", "mock driver: constant joint error of the right arm, 7 values"),
    "robot_state_publisher": ("auto", "publish the URDF's tf from /joint_states: auto (when "
                                      "robot_state_publisher is installed), true or false"),
}
#: Launch arguments that set one mock_raven_node parameter each (when not empty).
DRIVER_ERROR_ARGUMENTS: dict[str, str] = {
    "seed": "seed", "noise_std": "noise_std", "latency": "latency",
    "left_joint_offset": "left.joint_offset", "right_joint_offset": "right.joint_offset",
}
