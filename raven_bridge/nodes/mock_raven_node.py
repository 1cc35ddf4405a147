"""Mock Raven II driver: a simulated robot behind the driver's ROS interface.

Per arm ``<arm>`` ("left", "right"; parameter ``arms``), names relative to the node namespace:

* action ``<arm>/execute_trajectory`` (suture_msgs/action/ExecuteTrajectory): every goal is
  accepted, then checked (:mod:`raven_bridge.robot.trajectory_checks`); a bad goal, a second goal
  on a busy arm (no preemption), a cancel, an e-stop or a tolerance violation aborts it with an
  ``error_code`` and an ``error_string`` naming the joint and point. A non-zero
  ``trajectory.header.stamp`` schedules the start; a stamp more than 50 ms old is
  OLD_HEADER_TIMESTAMP. Feedback (desired, actual = measured, error) at ``feedback_rate``.
* ``<arm>/measured_js`` (sensor_msgs/JointState) at ``publish_rate`` (1 kHz);
  ``<arm>/setpoint_js`` (sensor_msgs/JointState) and ``<arm>/measured_cp``
  (geometry_msgs/PoseStamped, frame ``<arm>_base`` = DH frame 0 at the RCM, *not* the rotated
  CRTK frame of sheet §9; FK of the tool frame at the measured joints, with the same stamp as
  the measured_js it was computed from) at ``state_rate`` (100 Hz: every extra 1 kHz topic
  costs the Python loop ~20 µs per publish);
* ``<arm>/servo_jp`` (sensor_msgs/JointState, subscribed): streamed joint targets, approached at
  the velocity limits; held when none arrives for ``servo_timeout`` (a warning is logged);
* ``/joint_states`` (all arms) at ``state_rate`` for robot_state_publisher;
* services ``estop`` and ``estop_reset`` (std_srvs/Trigger): halt and hold both arms, abort
  their goals with ESTOPPED and refuse motion until reset.

The simulation (:mod:`raven_bridge.robot.simulation`) runs in a thread of its own with absolute
deadlines at ``sim_rate`` (1 kHz) and publishes from there; the executor threads only serve the
actions, services and subscriptions. Stamps are system time (``time.time_ns``).
"""

from __future__ import annotations

import array
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from suture_msgs.action import ExecuteTrajectory

from raven_bridge.robot.joint_errors import JOINT_NOISE_STD
from raven_bridge.robot.joints import ARMS
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.simulation import ArmSimulation, SimConfig
from raven_bridge.robot.trajectory_checks import (
    ErrorCode,
    JointLimits,
    TrajectoryRejectedError,
    check_trajectory,
    joint_order,
)
from suture_planner.ros.ros_env import (
    argument_parser,
    ensure_localhost_discovery,
    interrupt_on_sigterm,
    parse_node_arguments,
)

OLD_STAMP_TOLERANCE = 0.05
"""A goal whose header stamp is older than this (s) is OLD_HEADER_TIMESTAMP."""
MAX_START_DELAY = 10.0
"""A goal may not be scheduled further ahead than this (s)."""
LATE_FACTOR = 1.5
"""A loop iteration starting this many periods after the previous one counts as late."""
MAX_CATCH_UP = 100
"""Most simulation steps run in one loop iteration to catch up after a late wake-up."""


def _stamp(msg_stamp, ns: int) -> None:
    msg_stamp.sec, msg_stamp.nanosec = divmod(ns, 1_000_000_000)


def _joint_state(names: list[str]) -> tuple[JointState, np.ndarray, np.ndarray]:
    """A JointState with preallocated position/velocity arrays and numpy views onto them."""
    msg = JointState(name=names)
    msg.position = array.array("d", [0.0] * len(names))
    msg.velocity = array.array("d", [0.0] * len(names))
    return msg, np.frombuffer(msg.position), np.frombuffer(msg.velocity)


STATE_QOS_DEPTH = 5000
"""History of the state publishers: 5 s of measured_js, so that a reliable subscriber (a bag
recorder) that falls behind for a while catches up instead of losing samples."""

PARAMETER_DEFAULTS: dict[str, object] = {
    "arms": list(ARMS),
    "seed": 0,
    "sim_rate": 1000.0,
    "publish_rate": 1000.0,
    "state_rate": 100.0,
    "feedback_rate": 50.0,
    "dynamics": "first_order",
    "time_constant": 0.01,
    "bandwidth": 20.0,
    "damping_ratio": 1.0,
    "latency": 0.002,
    "noise_std": list(JOINT_NOISE_STD),
    "path_tolerance": [0.1, 0.1, 0.01, 0.2, 0.2, 0.2, 0.2],
    "goal_tolerance": [0.01, 0.01, 0.001, 0.02, 0.02, 0.02, 0.02],
    "goal_time_tolerance": 0.5,
    "servo_timeout": 0.1,
    "start_tolerance": 0.01,
}
"""The node's parameters and defaults (documented in config/mock_raven.yaml); per-arm
``<arm>.joint_offset`` parameters come on top."""


@dataclass
class _Arm:
    """One arm's simulation, kinematics and ROS endpoints."""

    name: str
    kinematics: RavenArm
    limits: JointLimits
    sim: ArmSimulation
    measured: tuple[JointState, np.ndarray, np.ndarray]
    setpoint: tuple[JointState, np.ndarray, np.ndarray]
    pose: PoseStamped = field(default_factory=PoseStamped)
    goal_active: bool = False
    publishers: dict = field(default_factory=dict)


class MockRavenNode(Node):
    """Thin ROS adapter around :class:`ArmSimulation`, one per arm."""

    def __init__(self) -> None:
        super().__init__("mock_raven_node")
        p = self._declare_parameters()
        self._lock = threading.Lock()
        self._running = threading.Event()
        self._sim_period_ns = round(1e9 / p["sim_rate"])
        self._publish_every = max(round(p["sim_rate"] / p["publish_rate"]), 1)
        self._state_every = max(round(p["sim_rate"] / p["state_rate"]), 1)
        self._feedback_period = 1.0 / p["feedback_rate"]
        self._start_tolerance = p["start_tolerance"]
        self.late_iterations = 0
        self.iterations = 0

        group = ReentrantCallbackGroup()
        self.arms: dict[str, _Arm] = {}
        for name in p["arms"]:
            if name not in ARMS:
                raise ValueError(f"parameter arms: unknown arm {name!r} (use {ARMS})")
            self.arms[name] = self._make_arm(name, p, group)
        all_names = [n for arm in self.arms.values() for n in arm.kinematics.joint_names]
        self._joint_states = _joint_state(all_names)
        self._joint_states_pub = self.create_publisher(JointState, "/joint_states",
                                                       STATE_QOS_DEPTH)
        self.create_service(Trigger, "estop", self._on_estop)
        self.create_service(Trigger, "estop_reset", self._on_estop_reset)
        self._thread = threading.Thread(target=self._loop, name="raven_sim", daemon=True)
        self.get_logger().info(
            f"mock Raven II: arms {list(self.arms)}, sim {p['sim_rate']:.0f} Hz, measured_js "
            f"{p['sim_rate'] / self._publish_every:.0f} Hz, {p['dynamics']}, seed {p['seed']}"
        )

    # ------------------------------------------------------------------ setup
    def _declare_parameters(self) -> dict:
        values = {
            name: self.declare_parameter(name, default).value
            for name, default in PARAMETER_DEFAULTS.items()
        }
        for arm in values["arms"]:
            values[f"{arm}.joint_offset"] = self.declare_parameter(
                f"{arm}.joint_offset", [0.0] * 7
            ).value
        for name in ("sim_rate", "publish_rate", "state_rate", "feedback_rate"):
            if values[name] <= 0.0:
                raise ValueError(f"parameter {name} must be > 0")
        for name in ("noise_std", "path_tolerance", "goal_tolerance"):
            if len(values[name]) != 7:
                raise ValueError(f"parameter {name} needs 7 values (one per joint)")
        return values

    def _make_arm(self, name: str, p: dict, group: ReentrantCallbackGroup) -> _Arm:
        kinematics = RavenArm(name)
        offset = p[f"{name}.joint_offset"]
        if len(offset) != 7:
            raise ValueError(f"parameter {name}.joint_offset needs 7 values (one per joint)")
        config = SimConfig(
            dt=1.0 / p["sim_rate"],
            dynamics=p["dynamics"],
            time_constant=p["time_constant"],
            bandwidth=p["bandwidth"],
            damping_ratio=p["damping_ratio"],
            latency=p["latency"],
            noise_std=tuple(p["noise_std"]),
            joint_offset=tuple(offset),
            path_tolerance=tuple(p["path_tolerance"]),
            goal_tolerance=tuple(p["goal_tolerance"]),
            goal_time_tolerance=p["goal_time_tolerance"],
            servo_timeout=p["servo_timeout"],
        )
        limits = JointLimits(
            kinematics.joint_names,
            kinematics.lower,
            kinematics.upper,
            kinematics.velocity_limit,
        )
        rng = np.random.default_rng([p["seed"], ARMS.index(name)])
        names = list(kinematics.joint_names)
        arm = _Arm(
            name=name,
            kinematics=kinematics,
            limits=limits,
            sim=ArmSimulation(limits, kinematics.home, config, rng),
            measured=_joint_state(names),
            setpoint=_joint_state(names),
        )
        arm.pose.header.frame_id = f"{name}_base"
        arm.publishers = {
            topic: self.create_publisher(kind, f"{name}/{topic}", STATE_QOS_DEPTH)
            for topic, kind in (
                ("measured_js", JointState),
                ("setpoint_js", JointState),
                ("measured_cp", PoseStamped),
            )
        }
        self.create_subscription(
            JointState, f"{name}/servo_jp", lambda msg, a=arm: self._on_servo(a, msg), 10
        )
        ActionServer(
            self,
            ExecuteTrajectory,
            f"{name}/execute_trajectory",
            execute_callback=lambda goal, a=arm: self._execute(a, goal),
            goal_callback=lambda _request: GoalResponse.ACCEPT,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=group,
        )
        return arm

    # ------------------------------------------------------------------ 1 kHz loop
    def start(self) -> None:
        self._running.set()
        self._thread.start()

    def stop(self) -> None:
        self._running.clear()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _loop(self) -> None:
        """Step the arms on absolute deadlines, catching up (not bursting) after a late wake."""
        period = self._sim_period_ns
        deadline = time.perf_counter_ns() + period
        tick = 0
        while self._running.is_set():
            wait = deadline - time.perf_counter_ns()
            if wait > 0:
                time.sleep(wait * 1e-9)
            late = time.perf_counter_ns() - deadline
            steps = 1 + late // period if late > 0 else 1
            if steps > MAX_CATCH_UP:  # stalled (e.g. suspended): resume from now, time slips
                steps, deadline = 1, time.perf_counter_ns()
            if late > (LATE_FACTOR - 1.0) * period:
                self.late_iterations += 1
            self.iterations += 1
            publish = state = False
            with self._lock:
                for _ in range(steps):
                    tick += 1
                    for arm in self.arms.values():
                        arm.sim.step()
                    publish = publish or tick % self._publish_every == 0
                    state = state or tick % self._state_every == 0
                if publish or state:
                    for arm in self.arms.values():
                        arm.measured[1][:] = arm.sim.measured
                        arm.measured[2][:] = arm.sim.measured_velocity
                        arm.setpoint[1][:] = arm.sim.setpoint
                        arm.setpoint[2][:] = arm.sim.setpoint_velocity
                tripped = [a for a in self.arms.values() if a.sim.watchdog_tripped]
                for arm in tripped:
                    arm.sim.watchdog_tripped = False
            deadline += steps * period
            now = time.time_ns()
            if publish:
                for arm in self.arms.values():
                    _stamp(arm.measured[0].header.stamp, now)
                    arm.publishers["measured_js"].publish(arm.measured[0])
            if state:
                self._publish_state(now)
            for arm in tripped:
                self.get_logger().warning(
                    f"{arm.name}/servo_jp: no command for {arm.sim.config.servo_timeout} s, "
                    "holding position"
                )

    def _publish_state(self, now: int) -> None:
        """setpoint_js, measured_cp (FK of the measured joints just published), /joint_states."""
        offset = 0
        msg, position, velocity = self._joint_states
        for arm in self.arms.values():
            _stamp(arm.setpoint[0].header.stamp, now)
            arm.publishers["setpoint_js"].publish(arm.setpoint[0])
            measured = arm.measured[1]
            tool = arm.kinematics.fk(measured)
            pose = arm.pose.pose
            pose.position.x, pose.position.y, pose.position.z = tool[:3, 3].tolist()
            q = pin.Quaternion(tool[:3, :3])
            pose.orientation.x, pose.orientation.y = q.x, q.y
            pose.orientation.z, pose.orientation.w = q.z, q.w
            _stamp(arm.pose.header.stamp, now)
            arm.publishers["measured_cp"].publish(arm.pose)
            n = len(measured)
            position[offset:offset + n] = measured
            velocity[offset:offset + n] = arm.measured[2]
            offset += n
        _stamp(msg.header.stamp, now)
        self._joint_states_pub.publish(msg)

    # ------------------------------------------------------------------ callbacks
    def _on_servo(self, arm: _Arm, msg: JointState) -> None:
        try:
            if msg.name:
                order = joint_order(list(msg.name), arm.limits)
            elif len(msg.position) == len(arm.limits.names):
                order = np.arange(len(arm.limits.names))
            else:
                raise TrajectoryRejectedError(
                    ErrorCode.INVALID_JOINTS, "no names and not one position per joint"
                )
            target = np.asarray(msg.position, dtype=float)[order]
            outside = (target < arm.limits.lower) | (target > arm.limits.upper)
            if not np.all(np.isfinite(target)) or np.any(outside):
                joint = int(np.argmax(outside | ~np.isfinite(target)))
                raise TrajectoryRejectedError(
                    ErrorCode.INVALID_GOAL,
                    f"{arm.limits.names[joint]} = {target[joint]:.6g} is outside the limits",
                )
        except (TrajectoryRejectedError, IndexError) as error:
            self.get_logger().warning(
                f"{arm.name}/servo_jp ignored: {error}", throttle_duration_sec=1.0
            )
            return
        with self._lock:
            accepted = arm.sim.servo(target)
        if not accepted:
            self.get_logger().warning(
                f"{arm.name}/servo_jp ignored: arm is e-stopped or executing a trajectory",
                throttle_duration_sec=1.0,
            )

    def _on_estop(self, _request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            for arm in self.arms.values():
                arm.sim.estop()
        self.get_logger().error("E-STOP: all arms halted; call estop_reset to move again")
        response.success = True
        response.message = f"e-stop engaged, halted {', '.join(self.arms)}"
        return response

    def _on_estop_reset(self, _request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            for arm in self.arms.values():
                arm.sim.reset_estop()
        self.get_logger().info("e-stop reset")
        response.success = True
        response.message = "e-stop reset"
        return response

    def _execute(self, arm: _Arm, goal: ServerGoalHandle) -> ExecuteTrajectory.Result:
        """Check and run one goal; every failure ends as an aborted goal with a reason."""
        try:
            code, message = self._start_goal(arm, goal.request.trajectory)
        except Exception as error:  # a bad request must not kill the driver
            code, message = ErrorCode.INVALID_GOAL, f"malformed goal: {error}"
        if code is ErrorCode.SUCCESSFUL:
            try:
                code, message = self._follow(arm, goal)
            finally:
                with self._lock:
                    arm.goal_active = False
        result = ExecuteTrajectory.Result(error_code=int(code), error_string=message)
        if code is ErrorCode.SUCCESSFUL:
            goal.succeed()
        elif code is ErrorCode.CANCELED:
            goal.canceled()
        else:
            goal.abort()
            self.get_logger().warning(f"{arm.name}: goal aborted ({code.name}): {message}")
        return result

    def _start_goal(self, arm: _Arm, trajectory) -> tuple[ErrorCode, str]:
        """Check the goal against the arm's state and start it: (SUCCESSFUL, "") when started."""
        stamp = trajectory.header.stamp.sec + 1e-9 * trajectory.header.stamp.nanosec
        delay = stamp - time.time() if stamp else 0.0
        if delay < -OLD_STAMP_TOLERANCE:
            return ErrorCode.OLD_HEADER_TIMESTAMP, (
                f"trajectory header.stamp is {-delay:.3f} s in the past; use a zero stamp to "
                "start on acceptance"
            )
        if delay > MAX_START_DELAY:
            return ErrorCode.INVALID_GOAL, (
                f"trajectory header.stamp is {delay:.1f} s ahead (at most {MAX_START_DELAY} s)"
            )
        points = trajectory.points
        with self._lock:
            if arm.sim.estopped:
                return ErrorCode.ESTOPPED, "e-stop is active; call estop_reset first"
            if arm.goal_active:
                return ErrorCode.INVALID_GOAL, f"arm {arm.name} is already executing a goal"
            try:
                checked = check_trajectory(
                    list(trajectory.joint_names),
                    [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in points],
                    [list(p.positions) for p in points],
                    [list(p.velocities) for p in points],
                    arm.limits,
                    arm.sim.setpoint,
                    self._start_tolerance,
                )
            except TrajectoryRejectedError as rejection:
                return rejection.code, rejection.args[0]
            arm.sim.start_trajectory(checked, max(delay, 0.0))
            arm.goal_active = True
        return ErrorCode.SUCCESSFUL, ""

    def _follow(self, arm: _Arm, goal: ServerGoalHandle) -> tuple[ErrorCode, str]:
        """Publish feedback until the trajectory ends; turn a cancel request into a hold."""
        feedback = ExecuteTrajectory.Feedback(joint_names=list(arm.limits.names))
        while True:
            time.sleep(self._feedback_period)
            with self._lock:
                sim = arm.sim
                if sim.outcome is None and goal.is_cancel_requested:
                    sim.stop(ErrorCode.CANCELED, "canceled by the client; holding position")
                if sim.outcome is not None:
                    return sim.outcome.code, sim.outcome.message
                desired, desired_velocity = sim.setpoint.tolist(), sim.setpoint_velocity.tolist()
                actual, actual_velocity = sim.measured.tolist(), sim.measured_velocity.tolist()
                elapsed = max(sim.trajectory_time, 0.0)
            _stamp(feedback.header.stamp, time.time_ns())
            sec, nanosec = divmod(round(elapsed * 1e9), 1_000_000_000)
            for point, positions, velocities in (
                (feedback.desired, desired, desired_velocity),
                (feedback.actual, actual, actual_velocity),
                (
                    feedback.error,
                    [d - a for d, a in zip(desired, actual, strict=True)],
                    [d - a for d, a in zip(desired_velocity, actual_velocity, strict=True)],
                ),
            ):
                point.positions, point.velocities = positions, velocities
                point.time_from_start.sec, point.time_from_start.nanosec = sec, nanosec
            goal.publish_feedback(feedback)


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``mock_raven_node``."""
    parser = argument_parser(
        "mock_raven_node",
        "Mock Raven II driver: simulated arms at 1 kHz behind ExecuteTrajectory actions, "
        "CRTK-style topics (measured_js, setpoint_js, measured_cp, servo_jp), e-stop services. "
        "Parameters: config/mock_raven.yaml (pass with --ros-args --params-file).",
    )
    parse_node_arguments(parser, argv)
    ensure_localhost_discovery()
    # Let the simulation thread take the GIL back quickly after its sleep (default 5 ms).
    sys.setswitchinterval(2e-4)
    # No rclpy signal handler: on SIGINT the simulation thread stops before the context goes.
    rclpy.init(
        args=sys.argv if argv is None else argv,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    interrupt_on_sigterm()  # SIGTERM (ros2 launch's second try) ends it like SIGINT
    node = None
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        node = MockRavenNode()
        executor.add_node(node)
        node.start()
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.stop()
            if node.iterations:
                node.get_logger().info(
                    f"loop: {node.iterations} iterations, {node.late_iterations} late "
                    f"(> {LATE_FACTOR} periods)"
                )
            executor.shutdown()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()

if __name__ == "__main__":
    main()
