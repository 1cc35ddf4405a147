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
* ``<arm>/operating_state`` (suture_msgs/OperatingState, latched), ``estop_engaged``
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
from rcl_interfaces.msg import SetParametersResult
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
from raven_bridge.nodes.parameters import ParameterSpec, declare_parameters
from raven_bridge.robot.joints import ARMS
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.servo_safety import (
    DEFAULT_STEP_LIMIT,
    ServoCommand,
    ServoLimits,
    ServoRejectedError,
    check_servo_command,
)
from raven_bridge.robot.simulation import ArmSimulation, SimConfig
from raven_bridge.robot.trajectory_checks import JointLimits
from suture_planner.ros.ros_env import (
    argument_parser,
    ensure_localhost_discovery,
    parse_node_arguments,
)

JOINT_TOPICS = {"measured_js": JointState, "setpoint_js": JointState, "measured_cp": PoseStamped}
"""Per-arm state topics, relative: ``<arm>/<topic>``."""
SERVO_TOPIC = "servo_jp"
ESTOP_SERVICE, ESTOP_RESET_SERVICE = "estop", "estop_reset"
JOINT_STATES_TOPIC = "/joint_states"
STATUS_RATE = 50.0
"""How often (Hz) the operating state is compared with the last one published."""
RELEASE_DELAY_TICKS = 25
"""Status ticks (0.5 s) from a big goal's arrival to releasing the memory its message used."""

STATE_QOS_DEPTH = 5000
"""History of the state publishers: 5 s of measured_js, so that a reliable subscriber (a bag
recorder) that falls behind for a while catches up instead of losing samples."""

_PER_JOINT = "per joint in arm order [shoulder, elbow, ins, roll, wrist, jaw1, jaw2]"

PARAMETERS: dict[str, ParameterSpec] = {
    "arms": ParameterSpec(list(ARMS), "arms to simulate, each with its <arm>/... endpoints"),
    "seed": ParameterSpec(0, "noise seed; same seed and commands give the same samples",
                          0, 2**31 - 1),
    "sim_rate": ParameterSpec(1000.0, "simulation loop rate, Hz", 1.0, 10000.0),
    "publish_rate": ParameterSpec(1000.0, "<arm>/measured_js rate, Hz (a divisor of sim_rate)",
                                  1.0, 10000.0),
    "state_rate": ParameterSpec(100.0, "setpoint_js, measured_cp, /joint_states rate, Hz",
                                1.0, 10000.0),
    "feedback_rate": ParameterSpec(50.0, "ExecuteTrajectory feedback rate, Hz", 1.0, 1000.0),
    "dynamics": ParameterSpec("first_order", "tracking model: first_order or second_order"),
    "time_constant": ParameterSpec(0.01, "first_order lag time constant, s (0 = ideal)",
                                   0.0, 10.0),
    "bandwidth": ParameterSpec(20.0, "second_order natural frequency, Hz", 0.01, 1000.0),
    "damping_ratio": ParameterSpec(1.0, "second_order damping ratio, no unit", 0.01, 100.0),
    "latency": ParameterSpec(0.002, "measurement delay, s (whole simulation steps)", 0.0, 1.0),
    "noise_std": ParameterSpec([2e-4, 2e-4, 2e-5, 2e-4, 2e-4, 2e-4, 2e-4],
                               f"measurement noise standard deviation, rad (ins m), {_PER_JOINT}"),
    "path_tolerance": ParameterSpec(
        [0.1, 0.1, 0.01, 0.2, 0.2, 0.2, 0.2],
        f"largest |measured - desired| while moving, rad (ins m), 0 = unchecked, {_PER_JOINT}"),
    "goal_tolerance": ParameterSpec(
        [0.01, 0.01, 0.001, 0.02, 0.02, 0.02, 0.02],
        f"largest |measured - final| to succeed, rad (ins m), 0 = unchecked, {_PER_JOINT}"),
    "goal_time_tolerance": ParameterSpec(0.5, "time after the end to settle, s", 0.0, 60.0),
    "start_tolerance": ParameterSpec(
        0.01, "a goal point at time 0 must be this close to the setpoint, rad (ins m)",
        1e-9, 1.0, read_only=False),
    "servo_timeout": ParameterSpec(
        0.1, "servo_jp: older commands are refused, none for this long holds the arm, s",
        0.001, 10.0, read_only=False),
    "servo_step_limit": ParameterSpec(
        list(DEFAULT_STEP_LIMIT),
        f"servo_jp: largest step of one command from the setpoint, rad (ins m), > 0, "
        f"{_PER_JOINT}", read_only=False),
    "max_goal_points": ParameterSpec(
        20000, "ExecuteTrajectory: most points in one goal, larger goals are rejected",
        1, 10_000_000, read_only=False),
}
"""The node's parameters (documented in config/mock_raven.yaml), with ``<arm>.joint_offset``
for every arm. Read-only unless ``read_only=False``: a live change is applied or refused."""

PARAMETERS.update({
    f"{arm}.joint_offset": ParameterSpec([0.0] * 7, f"constant joint error of the {arm} arm "
                                                    f"(cables), rad (ins m), {_PER_JOINT}")
    for arm in ARMS
})

PARAMETER_DEFAULTS: dict[str, object] = {name: spec.default for name, spec in PARAMETERS.items()}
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
        p = self._declare()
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
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(1.0 / STATUS_RATE, self._update_status)
        self._update_status()
        self.get_logger().info(
            f"mock Raven II: arms {list(self.arms)}, sim {p['sim_rate']:.0f} Hz, "
            f"{p['dynamics']}, seed {p['seed']}, servo step limit {p['servo_step_limit']}, "
            f"servo_timeout {p['servo_timeout']} s, max_goal_points {p['max_goal_points']}"
        )

    # ------------------------------------------------------------------ parameters
    def _declare(self) -> dict:
        return _validated(declare_parameters(self, PARAMETERS))

    def _check_parameters(self, changes) -> SetParametersResult:
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        values.update({c.name: c.value for c in changes if c.name in values})
        try:
            _validated(values)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, changes) -> None:
        """Apply the live parameters (already checked) to every arm."""
        values = {name: self.get_parameter(name).value for name in _LIVE}
        limits = ServoLimits(np.asarray(values["servo_step_limit"]), values["servo_timeout"])
        with self._lock:
            self.settings.start_tolerance = values["start_tolerance"]
            self.settings.max_goal_points = values["max_goal_points"]
            for arm in self.arms.values():
                arm.servo_limits = limits
                arm.sim.set_servo_timeout(limits.timeout)
        self.get_logger().info(f"parameters applied: {', '.join(c.name for c in changes)}")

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
