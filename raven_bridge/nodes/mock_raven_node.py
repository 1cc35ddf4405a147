"""Mock Raven II driver: a simulated robot behind the driver's ROS interface.

This module is the thin ROS interface: parameters and the ExecuteTrajectory servers
(:mod:`raven_bridge.nodes.driver_actions`, goal preparation in
:mod:`raven_bridge.nodes.driver_goals`). The 1 kHz loop (:mod:`raven_bridge.nodes.driver_loop`),
the simulation (:mod:`raven_bridge.robot.simulation`), servo_jp with its safety rules
(:mod:`raven_bridge.robot.servo_safety`), the e-stop and the published state
(:mod:`raven_bridge.nodes.driver_status`) run in a child process
(:mod:`raven_bridge.nodes.driver_realtime`), so that rclpy's conversion of a big goal, which
holds this process's GIL for seconds, never stalls the loop (docs/driver.md, Two processes).

Per arm ``<arm>`` ("left", "right"; parameter ``arms``), names relative to the node namespace:

* action ``<arm>/execute_trajectory`` (suture_msgs/action/ExecuteTrajectory): a goal is checked
  in the goal callback and *rejected* there when it is malformed, larger than
  ``max_goal_points``, outside the limits, too fast, badly stamped, or when the arm is busy,
  e-stopped or faulted; the reason goes to the log and to ``/diagnostics``. An accepted goal ends
  aborted with an ``error_code`` and ``error_string`` on an e-stop, a tolerance violation or
  when the arm moved since the check, canceled on a cancel (no preemption). A non-zero
  ``trajectory.header.stamp`` schedules the start (at most 10 s ahead, at most 50 ms old).
  Feedback (desired, actual = measured, error) at ``feedback_rate``.
* ``<arm>/measured_js`` (sensor_msgs/JointState) at ``publish_rate`` (1 kHz);
  ``<arm>/setpoint_js`` and ``<arm>/measured_cp`` (geometry_msgs/PoseStamped, frame
  ``<arm>_base`` = DH frame 0 at the RCM; FK of the measured joints, same stamp as that
  measured_js) at ``state_rate`` (100 Hz);
* ``<arm>/servo_jp`` (sensor_msgs/JointState, subscribed): streamed joint targets, accepted only
  within ``servo_step_limit`` of the setpoint, freshly stamped, complete and finite
  (:mod:`raven_bridge.robot.servo_safety`), approached at the speed limits; the arm holds when
  none arrives for ``servo_timeout``;
* ``<arm>/operating_state`` (suture_msgs/OperatingState, latched), ``/estop_engaged``
  (std_msgs/Bool, latched) and every rejection on ``/diagnostics``;
* ``/joint_states`` (all arms) at ``state_rate`` for robot_state_publisher;
* services ``estop`` and ``estop_reset`` (std_srvs/Trigger): halt and hold both arms, abort
  their goals with ESTOPPED and refuse motion until reset; after the reset the arms hold until a
  command stamped after it arrives within one step of the held position.

Stamps are system time (``time.time_ns``).
"""

from __future__ import annotations

import signal
import sys
import threading

import numpy as np
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from raven_bridge.nodes.driver_actions import GoalSettings, TrajectoryActions
from raven_bridge.nodes.driver_commands import crtk_namespaces, grasp_namespace
from raven_bridge.nodes.driver_goals import release_memory
from raven_bridge.nodes.driver_memory import own_dds_profile
from raven_bridge.nodes.driver_process import RealtimeProcess
from raven_bridge.nodes.driver_status import Diagnostics
from raven_bridge.robot.joints import ARMS
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.servo_safety import ServoLimits
from raven_bridge.robot.trajectory_checks import JointLimits
from suture_planner.ros import contract
from suture_planner.ros.ros_env import (
    argument_parser,
    declare_validated_parameters,
    ensure_localhost_discovery,
    parse_node_arguments,
)

STATUS_RATE = 10.0
"""How often (Hz) the node checks on the real-time process and on memory to release."""
RELEASE_WINDOW_TICKS = 50
"""Status ticks (5 s) after a big goal during which freed memory is handed back, at ..."""
RELEASE_TICKS = (45, 30, 0)
"""... these remaining ticks: 0.5 s, 2 s and 5 s after it, as rclpy lets go of the message's
objects in its own time."""

PARAMETERS = contract.MOCK_RAVEN_PARAMETERS
"""The node's parameters (documented in config/mock_raven.yaml); read-only unless they are
safety settings, which apply live (a change is applied or refused, never ignored)."""
PARAMETER_DEFAULTS: dict[str, object] = contract.defaults(PARAMETERS)
_LIVE = [name for name, spec in PARAMETERS.items() if not spec.read_only]


def _seven(name: str, values: list[float], low: float | None = 0.0,
           strict: bool = False) -> list[float]:
    """Check a per-joint parameter: 7 finite values, each >= ``low`` (> if ``strict``)."""
    values = list(values)
    if len(values) != 7:
        raise ValueError(f"parameter {name} needs 7 values (one per joint), got {len(values)}")
    array = np.asarray(values, dtype=float)
    below = low is not None and np.any(array <= low if strict else array < low)
    if not np.all(np.isfinite(array)) or below:
        bound = "" if low is None else f" and {'>' if strict else '>='} {low:g}"
        raise ValueError(f"parameter {name}: every value must be finite{bound}, got {values}")
    return values


def _validated(values: dict) -> dict:
    """The node's parameter values checked together; ValueError names the bad one."""
    for name in ("noise_std", "path_tolerance", "goal_tolerance"):
        _seven(name, values[name])
    for arm in ARMS:
        _seven(f"{arm}.joint_offset", values[f"{arm}.joint_offset"], low=None)
    _seven("servo_step_limit", values["servo_step_limit"], strict=True)
    unknown = [arm for arm in values["arms"] if arm not in ARMS]
    if unknown or not values["arms"]:
        raise ValueError(f"parameter arms: must be some of {ARMS}, got {values['arms']}")
    ServoLimits(np.asarray(values["servo_step_limit"]), values["servo_timeout"])
    crtk_namespaces(values)
    grasp_namespace(values)
    return values



def _joint_limits(arm: str) -> JointLimits:
    kinematics = RavenArm(arm)
    return JointLimits(kinematics.joint_names, kinematics.lower, kinematics.upper,
                       kinematics.velocity_limit)


class MockRavenNode(Node):
    """The driver's parameters and goal handling, around its real-time process."""

    def __init__(self, ros_args: list[str] | None = None,
                 realtime: RealtimeProcess | None = None) -> None:
        """``realtime``: the real-time process, started before rclpy (else it is spawned
        here); it is shut down if a parameter is bad."""
        super().__init__("mock_raven_node")
        self._realtime: RealtimeProcess | None = None
        try:
            p = declare_validated_parameters(self, PARAMETERS, _validated, self._apply)
        except ValueError:
            if realtime is not None:
                realtime.close()
            raise
        self.settings = GoalSettings(p["start_tolerance"], p["max_goal_points"])
        self._loop_parameters = dict(p)
        self._ros_args = list(sys.argv if ros_args is None else ros_args)
        self.realtime = realtime or RealtimeProcess()
        self.child_failed = threading.Event()
        """Set when the real-time process ended while this node still ran."""
        self.actions = TrajectoryActions(self, self.realtime, Diagnostics(self, self.get_name()),
                                         self.settings, 1.0 / p["feedback_rate"],
                                         RELEASE_WINDOW_TICKS)
        group = ReentrantCallbackGroup()
        for arm in p["arms"]:
            self.actions.serve(arm, _joint_limits(arm), group)
        self.create_timer(1.0 / STATUS_RATE, self._update)
        self.get_logger().info(
            f"mock Raven II: arms {list(p['arms'])}, sim {p['sim_rate']:.0f} Hz in process "
            f"{self.realtime.process.pid}, {p['dynamics']}, seed {p['seed']}, servo step limit "
            f"{p['servo_step_limit']}, servo_timeout {p['servo_timeout']} s, max_goal_points "
            f"{p['max_goal_points']}"
        )

    def _apply(self, values: dict) -> None:
        """Apply the live parameters of a checked configuration (the servo limits in the
        real-time process, which confirms)."""
        if self._realtime is None:
            self._loop_parameters = dict(values)  # the loop starts with them
        else:
            self._realtime.request("limits", list(values["servo_step_limit"]),
                                   values["servo_timeout"])
        self.settings.start_tolerance = values["start_tolerance"]
        self.settings.max_goal_points = values["max_goal_points"]

    def _update(self) -> None:
        """Notice a dead real-time process; release a big goal's memory when due."""
        if not self.realtime.alive() and not self.child_failed.is_set():
            self.get_logger().error(
                f"the real-time process ended (exit {self.realtime.process.exitcode}); "
                "stopping the driver")
            self.child_failed.set()
        if self.settings.release_memory_in:
            self.settings.release_memory_in -= 1
            if self.settings.release_memory_in in RELEASE_TICKS:
                release_memory()

    def start(self) -> None:
        """Have the real-time process build its node and start the loop (goals are refused as
        "not running yet" until it runs)."""
        self.realtime.configure(self._loop_parameters, self.get_name(), self.get_namespace(),
                                self._ros_args, own_dds_profile())
        self._realtime = self.realtime

    def stop(self) -> None:
        """Stop the real-time process (its loop halts and logs) and free the shared state."""
        self.realtime.close()


def _spin(node: MockRavenNode, executor: MultiThreadedExecutor) -> None:
    """Spin in short turns until Ctrl-C or SIGTERM; then the loop stops before the context."""
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    try:
        while rclpy.ok() and not stopping.is_set() and not node.child_failed.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def main(argv: list[str] | None = None) -> int:
    """The driver's life: exit 0 on SIGINT / SIGTERM, 2 on a bad parameter. The installed
    ``mock_raven_node`` enters through :func:`raven_bridge.nodes.driver_memory.start_driver`,
    which chooses the memory settings first."""
    parser = argument_parser(
        "mock_raven_node",
        "Mock Raven II driver: simulated arms at 1 kHz behind ExecuteTrajectory actions, "
        "CRTK-style topics (measured_js, setpoint_js, measured_cp, servo_jp, operating_state), "
        "e-stop services, rejections on /diagnostics. "
        "Parameters: config/mock_raven.yaml (pass with --ros-args --params-file).",
    )
    parse_node_arguments(parser, argv)
    ensure_localhost_discovery()
    # Forked now, while this process has no threads: the loop's process starts at once.
    realtime = RealtimeProcess("fork")
    # No rclpy signal handler: on SIGINT the real-time process stops before the context goes.
    rclpy.init(args=sys.argv if argv is None else argv,
               signal_handler_options=SignalHandlerOptions.NO)
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        node = MockRavenNode(sys.argv if argv is None else argv, realtime)
    except ValueError as error:
        print(f"mock_raven_node: invalid parameter {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor.add_node(node)
    try:
        node.start()
        _spin(node, executor)
    finally:
        node.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 1 if node.child_failed.is_set() else 0


if __name__ == "__main__":
    sys.exit(main())
