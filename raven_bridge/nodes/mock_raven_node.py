"""Mock Raven II driver: a simulated robot behind the driver's ROS interface.

This module is the thin ROS interface; the pieces behind it are the simulation
(:mod:`raven_bridge.robot.simulation`), the safety rules of streamed commands
(:mod:`raven_bridge.robot.servo_safety`) and of goals
(:mod:`raven_bridge.robot.trajectory_checks`), the 1 kHz loop
(:mod:`raven_bridge.nodes.driver_loop`), goal preparation (:mod:`raven_bridge.nodes.driver_goals`)
and the published state (:mod:`raven_bridge.nodes.driver_status`).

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

import os
import signal
import sys
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from suture_msgs.msg import OperatingState

from raven_bridge.nodes.driver_actions import GoalSettings, TrajectoryActions
from raven_bridge.nodes.driver_goals import release_memory
from raven_bridge.nodes.driver_loop import LATE_FACTOR, ControlLoop, DriverArm, joint_state
from raven_bridge.nodes.driver_status import DriverStatus
from raven_bridge.robot.joints import ARMS
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.servo_safety import (
    ServoCommand,
    ServoLimits,
    ServoRejectedError,
    check_servo_command,
)
from raven_bridge.robot.simulation import ArmSimulation, SimConfig
from raven_bridge.robot.trajectory_checks import JointLimits
from suture_planner.ros import contract
from suture_planner.ros.ros_env import (
    argument_parser,
    declare_validated_parameters,
    ensure_localhost_discovery,
    parse_node_arguments,
)

JOINT_TOPICS = dict(zip(contract.ARM_STATE_TOPICS, (JointState, JointState, PoseStamped),
                        strict=True))
"""Per-arm state topics: ``/<arm>/<topic>``."""
SERVO_TOPIC = contract.SERVO_TOPIC
ESTOP_SERVICE, ESTOP_RESET_SERVICE = contract.ESTOP_SERVICE, contract.ESTOP_RESET_SERVICE
JOINT_STATES_TOPIC = contract.JOINT_STATES_TOPIC
STATE_QOS_DEPTH = contract.STATE_QOS_DEPTH
STATUS_RATE = 10.0
"""How often (Hz) the operating state is compared with the last one published."""
RELEASE_DELAY_TICKS = 5
"""Status ticks (0.5 s) from a big goal's arrival to releasing the memory its message used."""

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
    return values


def _sim_config(p: dict, offset: list[float]) -> SimConfig:
    return SimConfig(
        dt=1.0 / p["sim_rate"], dynamics=p["dynamics"], time_constant=p["time_constant"],
        bandwidth=p["bandwidth"], damping_ratio=p["damping_ratio"], latency=p["latency"],
        noise_std=tuple(p["noise_std"]), joint_offset=tuple(offset),
        path_tolerance=tuple(p["path_tolerance"]), goal_tolerance=tuple(p["goal_tolerance"]),
        goal_time_tolerance=p["goal_time_tolerance"], servo_timeout=p["servo_timeout"],
    )


class MockRavenNode(Node):
    """The driver's ROS interface around :class:`ControlLoop` and one simulation per arm."""

    def __init__(self) -> None:
        super().__init__("mock_raven_node")
        p = declare_validated_parameters(self, PARAMETERS, _validated, self._apply)
        self._lock = threading.Lock()
        self._group = ReentrantCallbackGroup()
        self.settings = GoalSettings(p["start_tolerance"], p["max_goal_points"])
        """Live settings; ``estopped_at`` also bounds the stamps of servo_jp commands."""
        self._estopped = False
        self._fault_reported = False
        self.arms = {name: self._make_arm(name, p) for name in p["arms"]}
        self.status = DriverStatus(self, list(self.arms))
        self.loop = ControlLoop(
            self.arms, self._lock, p["sim_rate"],
            max(round(p["sim_rate"] / p["publish_rate"]), 1),
            max(round(p["sim_rate"] / p["state_rate"]), 1),
            self.create_publisher(JointState, JOINT_STATES_TOPIC, STATE_QOS_DEPTH),
        )
        self.actions = TrajectoryActions(self, self.loop, self._lock, self.status, self.settings,
                                         1.0 / p["feedback_rate"], RELEASE_DELAY_TICKS)
        for arm in self.arms.values():
            self.actions.serve(arm, self._group)
        self.create_service(Trigger, ESTOP_SERVICE, self._on_estop)
        self.create_service(Trigger, ESTOP_RESET_SERVICE, self._on_estop_reset)
        self.create_timer(1.0 / STATUS_RATE, self._update_status)
        self._update_status()
        self.get_logger().info(
            f"mock Raven II: arms {list(self.arms)}, sim {p['sim_rate']:.0f} Hz, "
            f"{p['dynamics']}, seed {p['seed']}, servo step limit {p['servo_step_limit']}, "
            f"servo_timeout {p['servo_timeout']} s, max_goal_points {p['max_goal_points']}"
        )

    # ------------------------------------------------------------------ parameters
    def _apply(self, values: dict) -> None:
        """Apply the live parameters of a checked configuration to every arm."""
        limits = ServoLimits(np.asarray(values["servo_step_limit"]), values["servo_timeout"])
        with self._lock:
            self.settings.start_tolerance = values["start_tolerance"]
            self.settings.max_goal_points = values["max_goal_points"]
            for arm in self.arms.values():
                arm.servo_limits = limits
                arm.sim.set_servo_timeout(limits.timeout)

    # ------------------------------------------------------------------ setup
    def _make_arm(self, name: str, p: dict) -> DriverArm:
        kinematics = RavenArm(name)
        limits = JointLimits(kinematics.joint_names, kinematics.lower, kinematics.upper,
                             kinematics.velocity_limit)
        rng = np.random.default_rng([p["seed"], ARMS.index(name)])
        names = list(kinematics.joint_names)
        arm = DriverArm(
            name=name, kinematics=kinematics, limits=limits,
            sim=ArmSimulation(limits, kinematics.home,
                              _sim_config(p, p[f"{name}.joint_offset"]), rng),
            servo_limits=ServoLimits(np.asarray(p["servo_step_limit"]), p["servo_timeout"]),
            measured=joint_state(names), setpoint=joint_state(names),
        )
        arm.pose.header.frame_id = f"{name}_base"
        arm.publishers = {topic: self.create_publisher(kind, f"{name}/{topic}", STATE_QOS_DEPTH)
                          for topic, kind in JOINT_TOPICS.items()}
        self.create_subscription(JointState, f"{name}/{SERVO_TOPIC}",
                                 lambda msg, a=arm: self._on_servo(a, msg), 100)
        return arm

    def start(self) -> None:
        self.loop.start()

    def stop(self) -> None:
        self.loop.stop()

    # ------------------------------------------------------------------ state
    def _arm_state(self, arm: DriverArm) -> str:
        if self.loop.failure:
            return OperatingState.FAULT
        return OperatingState.DISABLED if arm.sim.estopped else OperatingState.ENABLED

    def _update_status(self) -> None:
        """Publish changed operating states; report watchdog halts and a loop failure."""
        with self._lock:
            states = {name: (self._arm_state(arm), arm.sim.busy)
                      for name, arm in self.arms.items()}
            estopped = self._estopped
        for name, (state, busy) in states.items():
            self.status.update_arm(name, state, True, busy)
        self.status.update_estop(estopped)
        while self.loop.watchdog_trips:
            name = self.loop.watchdog_trips.popleft()
            reason = (f"no servo_jp for {self.arms[name].servo_limits.timeout:g} s, holding "
                      "position")
            self.get_logger().warning(f"{name}/{SERVO_TOPIC}: {reason}")
            self.status.report(name, SERVO_TOPIC, "watchdog", reason)
        if self.settings.release_memory_in:
            self.settings.release_memory_in -= 1
            if not self.settings.release_memory_in:
                release_memory()
        if self.loop.failure and not self._fault_reported:
            self._fault_reported = True
            self.get_logger().error(f"control loop failed, arms held:\n{self.loop.failure}")
            for name in self.arms:
                self.status.report(name, "control_loop", "fault", self.loop.failure,
                                   DiagnosticStatus.ERROR)

    # ------------------------------------------------------------------ servo, e-stop
    def _on_servo(self, arm: DriverArm, msg: JointState) -> None:
        command = ServoCommand(list(msg.name), msg.position, msg.velocity, msg.effort,
                               msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        try:
            with self._lock:
                if self.loop.failure:
                    raise ServoRejectedError("fault", "driver fault: the control loop stopped")
                if arm.sim.estopped or arm.sim.busy:
                    raise ServoRejectedError(
                        "estop" if arm.sim.estopped else "busy",
                        "arm is e-stopped" if arm.sim.estopped else "arm executes a trajectory")
                target = check_servo_command(command, arm.limits, arm.servo_limits,
                                             arm.sim.setpoint, time.time(),
                                             self.settings.estopped_at)
                arm.sim.servo(target)
        except ServoRejectedError as error:
            self.status.refuse(arm.name, SERVO_TOPIC, error.rule, str(error))

    def _on_estop(self, _request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            self._estopped, self.settings.estopped_at = True, time.time()
            for arm in self.arms.values():
                arm.sim.estop()
        self._update_status()
        self.get_logger().error("E-STOP: all arms halted; call estop_reset to move again")
        response.success = True
        response.message = f"e-stop engaged, halted {', '.join(self.arms)}"
        return response

    def _on_estop_reset(self, _request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            self._estopped, self.settings.estopped_at = False, time.time()
            for arm in self.arms.values():
                arm.sim.reset_estop()
        self._update_status()
        self.get_logger().info("e-stop reset: arms hold until a new command within one step")
        response.success = True
        response.message = "e-stop reset; arms hold until a new command within one step"
        return response

def _spin(node: MockRavenNode, executor: MultiThreadedExecutor) -> None:
    """Spin in short turns until Ctrl-C or SIGTERM; then the loop stops before the context."""
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    try:
        while rclpy.ok() and not stopping.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def _use_c_allocator() -> None:
    """Run this process with Python's C-allocator mode (``PYTHONMALLOC=malloc``).

    rclpy turns a goal into one small Python object per point; with the default small-object
    allocator the pages of a 100,000-point goal (~60 MB) stay with the process after the goal
    is gone, whereas with malloc they go back to the system (:func:`release_memory`). The mode
    can only be chosen at start-up, so the process re-executes itself once, with the same
    arguments, unless PYTHONMALLOC is already set (set it to ``pymalloc`` to opt out).
    """
    if os.environ.get("PYTHONMALLOC") or not sys.argv or not os.path.isfile(sys.argv[0]):
        return
    os.environ["PYTHONMALLOC"] = "malloc"
    os.execv(sys.executable, [sys.executable, *sys.argv])  # the same command line


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mock_raven_node``: exit 0 on SIGINT / SIGTERM, 2 on a bad parameter."""
    if argv is None:
        _use_c_allocator()
    parser = argument_parser(
        "mock_raven_node",
        "Mock Raven II driver: simulated arms at 1 kHz behind ExecuteTrajectory actions, "
        "CRTK-style topics (measured_js, setpoint_js, measured_cp, servo_jp, operating_state), "
        "e-stop services, rejections on /diagnostics. "
        "Parameters: config/mock_raven.yaml (pass with --ros-args --params-file).",
    )
    parse_node_arguments(parser, argv)
    ensure_localhost_discovery()
    # Let the simulation thread take the GIL back quickly after its sleep (default 5 ms).
    sys.setswitchinterval(2e-4)
    # No rclpy signal handler: on SIGINT the simulation thread stops before the context goes.
    rclpy.init(args=sys.argv if argv is None else argv,
               signal_handler_options=SignalHandlerOptions.NO)
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        node = MockRavenNode()
    except ValueError as error:
        print(f"mock_raven_node: invalid parameter {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor.add_node(node)
    node.start()
    try:
        _spin(node, executor)
    finally:
        node.stop()
        node.get_logger().info(
            f"loop: {node.loop.iterations} iterations, {node.loop.late_iterations} late "
            f"(> {LATE_FACTOR} periods)")
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
