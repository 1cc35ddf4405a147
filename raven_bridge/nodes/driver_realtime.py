"""The mock driver's real-time process: the 1 kHz loop and everything that must never wait.

``mock_raven_node`` starts this as a child process (:mod:`raven_bridge.nodes.driver_process`)
with a node of its own, ``<driver>_loop``, in a context of its own. It holds the simulations
and the :class:`~raven_bridge.nodes.driver_loop.ControlLoop`, publishes the state topics
(measured_js, setpoint_js, measured_cp, /joint_states, operating_state, /estop_engaged), takes
``servo_jp`` and serves ``estop`` / ``estop_reset``; the refusals of streamed commands go to
``/diagnostics`` under the driver's name. Goal handling stays in the parent: rclpy's conversion
of a big goal holds the parent's GIL for seconds, and none of that reaches this process.

The parent sends commands through a pipe (start a shared path, stop a goal, new servo limits,
shut down); a thread of this process applies them under the loop's lock and answers. The loop
writes the arms' state into shared memory every period (:class:`~raven_bridge.nodes.driver_ipc.
SharedArmStates`) and reports a goal's outcome as soon as the simulation sets it. The process
ends with its parent (parent-death signal), on SIGTERM, and when the pipe closes; it ignores
SIGINT, which the parent handles for both.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from raven_bridge.nodes.driver_commands import CrtkCommands, crtk_namespaces, grasp_namespace
from raven_bridge.nodes.driver_goals import moved_since_check
from raven_bridge.nodes.driver_ipc import SharedArmStates, SharedPath, map_segment, open_path
from raven_bridge.nodes.driver_loop import LATE_FACTOR, ControlLoop, DriverArm, joint_state
from raven_bridge.nodes.driver_status import DriverStatus
from raven_bridge.robot.crtk_state import ArmState
from raven_bridge.robot.joints import ARMS, grasp_joint_name
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.servo_safety import (
    ServoCommand,
    ServoLimits,
    ServoRejectedError,
    check_servo_command,
)
from raven_bridge.robot.simulation import ArmSimulation, SimConfig
from raven_bridge.robot.trajectory_checks import ErrorCode, JointLimits
from suture_planner.ros import contract
from suture_planner.ros.parent_death import parent_death_request

JOINT_TOPICS = dict(zip(contract.ARM_STATE_TOPICS, (JointState, JointState, PoseStamped),
                        strict=True))
"""Per-arm state topics: ``/<arm>/<topic>``."""
SERVO_TOPIC = contract.SERVO_TOPIC
GRASP_STATE_TOPICS = ("measured_js", "setpoint_js")
"""The grasp device's state topics: ``/<arm>/<grasp_namespace>/<topic>``."""
STATUS_RATE = 20.0
"""How often (Hz) the operating state is compared with the last one published (a move's end
is seen within this period; state commands publish at once)."""
STEADY_STATE_PERIOD = 1.0
"""Each arm's operating state is published again at least this often (s), changed or not."""
NICENESS = -10
"""The loop process's scheduling niceness when permitted (a real driver's loop runs at a
real-time priority): on a loaded host it then wakes on time instead of sharing the CPU evenly
with every busy process. A nice process only yields CPU time, it cannot take it all."""


@dataclass(frozen=True)
class RealtimeConfig:
    """What the child needs from the parent (picklable)."""

    parameters: dict
    """The driver's checked parameter values."""
    node_name: str
    namespace: str
    ros_args: list[str]
    """The parent's command line: global remaps and the log level apply here too."""
    state_segment: str
    """Name of the shared-memory segment of :class:`SharedArmStates`."""
    parent_only_environment: tuple[str, ...] = ()
    """Variables set for the parent's goal handling that this process must not inherit (the
    DDS profile for big goals): removed before rclpy starts."""


def _sim_config(p: dict, offset: list[float]) -> SimConfig:
    return SimConfig(
        dt=1.0 / p["sim_rate"], dynamics=p["dynamics"], time_constant=p["time_constant"],
        bandwidth=p["bandwidth"], damping_ratio=p["damping_ratio"], latency=p["latency"],
        noise_std=tuple(p["noise_std"]), joint_offset=tuple(offset),
        path_tolerance=tuple(p["path_tolerance"]), goal_tolerance=tuple(p["goal_tolerance"]),
        goal_time_tolerance=p["goal_time_tolerance"], servo_timeout=p["servo_timeout"],
    )


class RealtimeNode(Node):
    """The simulated arms, their 1 kHz loop, servo_jp and the e-stop, driven by the parent."""

    def __init__(self, config: RealtimeConfig, connection, stopping: threading.Event) -> None:
        super().__init__(f"{config.node_name}_loop", start_parameter_services=False,
                         cli_args=["--ros-args", "-r", f"__node:={config.node_name}_loop",
                                   "-r", f"__ns:={config.namespace}"])
        p = config.parameters
        self._lock = threading.Lock()
        self._connection, self._send_lock, self.stopping = connection, threading.Lock(), stopping
        self.states = SharedArmStates(map_segment(config.state_segment))
        self._estopped_at = 0.0
        self._goals: dict[str, int] = {}
        """Arm -> token of the parent's goal it executes."""
        self._fault_reported = False
        self._status_lock = threading.Lock()
        """Held while an operating state is computed and published: never an older state
        after a newer one."""
        self._status_ticks = 0
        self.namespaces = crtk_namespaces(p)
        """Arm -> the namespace of its CRTK topics."""
        self.grasp_namespace = grasp_namespace(p)
        """Each arm's grasp device's namespace, under the arm's."""
        self.arms = {name: self._make_arm(name, p) for name in p["arms"]}
        self.crtk = {name: ArmState(p["start_ready"]) for name in self.arms}
        self.status = DriverStatus(self, self.namespaces, config.node_name)
        self.commands = CrtkCommands(self)
        self.loop = ControlLoop(
            self.arms, self._lock, p["sim_rate"],
            max(round(p["sim_rate"] / p["publish_rate"]), 1),
            max(round(p["sim_rate"] / p["state_rate"]), 1),
            self.create_publisher(JointState, contract.JOINT_STATES_TOPIC,
                                  contract.STATE_QOS_DEPTH),
            after_step=self._after_step,
        )
        self.create_service(Trigger, contract.ESTOP_SERVICE, self._on_estop)
        self.create_service(Trigger, contract.ESTOP_RESET_SERVICE, self._on_estop_reset)
        self.create_timer(1.0 / STATUS_RATE, self._update_status)
        self._receiver = threading.Thread(target=self._receive, name="raven_commands",
                                          daemon=True)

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
        arm.pose.header.frame_id = arm.setpoint_pose.header.frame_id = f"{name}_base"
        namespace = self.namespaces[name]
        arm.publishers = {topic: self.create_publisher(kind, f"{namespace}/{topic}",
                                                       contract.STATE_QOS_DEPTH)
                          for topic, kind in JOINT_TOPICS.items()}
        arm.publishers["setpoint_cp"] = self.create_publisher(
            PoseStamped, f"{namespace}/{contract.SETPOINT_CP_TOPIC}", contract.STATE_QOS_DEPTH)
        arm.grasp = {topic: joint_state([grasp_joint_name(name)])
                     for topic in GRASP_STATE_TOPICS}
        for topic in GRASP_STATE_TOPICS:
            arm.publishers[f"grasp/{topic}"] = self.create_publisher(
                JointState, f"{namespace}/{self.grasp_namespace}/{topic}",
                contract.STATE_QOS_DEPTH)
        return arm

    def start(self) -> None:
        with self._lock:
            self._after_step()
            self.states.set_flag("ready", 1.0)
        self.loop.start()
        self._receiver.start()

    def stop(self) -> None:
        self.loop.stop()

    # ------------------------------------------------------------------ shared with the parent
    def _after_step(self) -> None:
        """Share every arm's state and report ended goals and moves (under the lock, in the
        loop)."""
        for name, arm in self.arms.items():
            self.states.write(name, arm.sim)
        self._report_outcomes()
        self.commands.end_moves()

    def _report_outcomes(self) -> None:
        for name in [name for name in self._goals if self.arms[name].sim.outcome is not None]:
            outcome = self.arms[name].sim.outcome
            self._reply("ended", self._goals.pop(name), int(outcome.code), outcome.message)

    def _reply(self, *message) -> None:
        with self._send_lock:
            self._connection.send(message)

    def _receive(self) -> None:
        """Apply the parent's commands until it says shut down or the pipe closes."""
        handlers = {"start": self._start_goal, "stop": self._stop_goal,
                    "limits": self._set_limits}
        try:
            while True:
                kind, token, *arguments = self._connection.recv()
                if kind == "shutdown":
                    break
                try:
                    handlers[kind](token, *arguments)
                except Exception as error:  # a bad command must not end the driver
                    self.get_logger().error(f"command {kind} failed: {error!r}")
                    self._reply("failed", token, repr(error))
        except (EOFError, OSError):
            pass
        self.stopping.set()

    def _start_goal(self, token: int, arm_name: str, shared: SharedPath, start_time: float,
                    accepted_at: float, start_setpoint: list[float], tolerance: float) -> None:
        """Start a checked goal unless an e-stop or a move came after its check."""
        path = open_path(shared)  # a mapping, no copy: quick, and outside the lock
        arm = self.arms[arm_name]
        with self._lock:
            if arm.sim.estopped or accepted_at < self._estopped_at:
                refusal = ErrorCode.ESTOPPED, "an e-stop came after the goal was accepted"
            elif arm.sim.busy or arm_name in self._goals:
                refusal = ErrorCode.INVALID_GOAL, f"arm {arm_name} is already executing a goal"
            elif self.crtk[arm_name].motion_refusal():
                refusal = (ErrorCode.INVALID_GOAL,
                           f"arm {arm_name}: {self.crtk[arm_name].motion_refusal()}")
            else:
                moved = moved_since_check(np.asarray(start_setpoint), arm.sim.setpoint,
                                          tolerance)
                refusal = (ErrorCode.INVALID_GOAL, moved) if moved else None
            if refusal is None:
                delay = max(start_time - time.time(), 0.0) if start_time else 0.0
                arm.sim.start_path(path, delay)
                self._goals[arm_name] = token
                self.states.write(arm_name, arm.sim)
        if refusal is None:
            self._reply("started", token)
        else:
            self._reply("ended", token, int(refusal[0]), refusal[1])

    def _stop_goal(self, token: int, arm_name: str, goal: int, code: int, message: str) -> None:
        """Hold the arm and end the goal whose token is ``goal`` with ``code``, if it runs."""
        with self._lock:
            if self._goals.get(arm_name) == goal:
                self.arms[arm_name].sim.stop(ErrorCode(code), message)
        self._reply("done", token)

    def _set_limits(self, token: int, step: list[float], timeout: float) -> None:
        limits = ServoLimits(np.asarray(step), timeout)
        with self._lock:
            for arm in self.arms.values():
                arm.servo_limits = limits
                arm.sim.set_servo_timeout(timeout)
        self._reply("done", token)

    # ------------------------------------------------------------------ state
    def _update_status(self) -> None:
        """Publish changed operating states (and each one every STEADY_STATE_PERIOD); report
        watchdog halts and a loop failure."""
        failed = bool(self.loop.failure)
        self._status_ticks += 1
        steady = self._status_ticks % max(round(STEADY_STATE_PERIOD * STATUS_RATE), 1) == 0
        with self._lock:
            if failed:  # the loop no longer runs: end its goals here
                self.states.set_flag("fault", 1.0)
                for state in self.crtk.values():
                    state.fault()
                self._report_outcomes()
        self.publish_states(force=steady)
        self.commands.report_ended()
        self.status.update_estop(bool(self.states.flag("estopped")))
        while self.loop.watchdog_trips:
            name = self.loop.watchdog_trips.popleft()
            reason = (f"no servo_jp for {self.arms[name].servo_limits.timeout:g} s, holding "
                      "position")
            self.get_logger().warning(f"{name}/{SERVO_TOPIC}: {reason}")
            self.status.report(name, SERVO_TOPIC, "watchdog", reason)
        if failed and not self._fault_reported:
            self._fault_reported = True
            self.get_logger().error(f"control loop failed, arms held:\n{self.loop.failure}")
            for name in self.arms:
                self.status.report(name, "control_loop", "fault", self.loop.failure,
                                   DiagnosticStatus.ERROR)

    def publish_states(self, force: bool = False) -> None:
        """Publish every arm's operating state that changed (all with ``force``); a move
        that started since the last one is published busy even if it has already ended."""
        with self._status_lock:
            with self._lock:
                states = {name: (self.crtk[name].state.value, self.crtk[name].homed,
                                 self.commands.take_started(name) or arm.sim.busy)
                          for name, arm in self.arms.items()}
            for name, (state, homed, busy) in states.items():
                self.status.update_arm(name, state, homed, busy, force)

    # ------------------------------------------------------------------ servo, e-stop
    def motion_refusal(self, arm: DriverArm, streamed: bool = True) -> ServoRejectedError | None:
        """Why ``arm`` may not take a motion command now (under the lock), or None."""
        if self.loop.failure:
            return ServoRejectedError("fault", "driver fault: the control loop stopped")
        if arm.sim.estopped:
            return ServoRejectedError("estop", "arm is e-stopped")
        reason = self.crtk[arm.name].motion_refusal()
        if reason:
            return ServoRejectedError("state", reason)
        if arm.sim.busy:
            return ServoRejectedError("busy", "arm executes a trajectory" if streamed else
                                      "arm executes a move or trajectory; wait or send hold")
        return None

    def on_servo(self, arm: DriverArm, msg: JointState, relative: bool = False,
                 source: str = "") -> None:
        """servo_jp (``relative``: servo_jr): a checked target approached at once; ``source``
        names the topic in refusals (default servo_jp or servo_jr)."""
        source = source or ("servo_jr" if relative else SERVO_TOPIC)
        command = ServoCommand(list(msg.name), msg.position, msg.velocity, msg.effort,
                               msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        try:
            with self._lock:
                refusal = self.motion_refusal(arm)
                if refusal is not None:
                    raise refusal
                superseded = self.commands.superseded_at(arm.name)
                if command.stamp < superseded:
                    raise ServoRejectedError(
                        "superseded", f"header.stamp {command.stamp:.6f} s is before the last "
                        f"move, hold or state command was accepted ({superseded:.6f} s); a "
                        "streamed command never undoes a later one")
                target = check_servo_command(command, arm.limits, arm.servo_limits,
                                             arm.sim.setpoint, time.time(), self._estopped_at,
                                             relative)
                arm.sim.servo(target)
        except ServoRejectedError as error:
            self.status.refuse(arm.name, source, error.rule, str(error))

    @property
    def lock(self) -> threading.Lock:
        """The loop's lock: every change to an arm happens under it."""
        return self._lock

    @property
    def estopped_at(self) -> float:
        """System time (s) of the last e-stop or reset."""
        return self._estopped_at

    def _set_estop(self, engaged: bool) -> None:
        with self._lock:
            self._estopped_at = time.time()
            self.states.set_flag("estopped_at", self._estopped_at)
            self.states.set_flag("estopped", 1.0 if engaged else 0.0)
            for name, arm in self.arms.items():
                if engaged:
                    arm.sim.estop()
                    self.crtk[name].estop()
                else:
                    arm.sim.reset_estop()
            if engaged:
                self.commands.cancel_moves()
        self._update_status()

    def _on_estop(self, _request: Trigger.Request, response: Trigger.Response):
        self._set_estop(True)
        self.get_logger().error("E-STOP: all arms halted; call estop_reset to move again")
        response.success = True
        response.message = f"e-stop engaged, halted {', '.join(self.arms)}"
        return response

    def _on_estop_reset(self, _request: Trigger.Request, response: Trigger.Response):
        self._set_estop(False)
        self.get_logger().info("e-stop reset: arms stay DISABLED until enabled, then hold "
                               "until a new command within one step")
        response.success = True
        response.message = ("e-stop reset; arms stay DISABLED until enable, then hold until a "
                            "new command within one step")
        return response


def _raise_priority() -> str:
    """Ask for :data:`NICENESS` (before any thread starts, so that all inherit it); what was
    granted. Without the privilege the process keeps its niceness."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, NICENESS)
    except OSError as error:
        return f"niceness {os.getpriority(os.PRIO_PROCESS, 0)} ({NICENESS} refused: {error})"
    return f"niceness {os.getpriority(os.PRIO_PROCESS, 0)}"


def run(connection, parent_pid: int) -> None:
    """The child's main: take the configuration from the pipe, then spin until the parent
    shuts it down, ends, or SIGTERM comes."""
    parent_death_request(parent_pid)()  # SIGTERM when the node's process ends
    stopping = threading.Event()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    try:
        config = connection.recv()
    except (EOFError, OSError):  # the parent ended before it configured this process
        return
    if not isinstance(config, RealtimeConfig):  # shut down before configured (bad parameter)
        return
    for name in config.parent_only_environment:
        os.environ.pop(name, None)
    priority = _raise_priority()
    # Let the loop thread take the GIL back quickly after its sleep (default 5 ms).
    sys.setswitchinterval(2e-4)
    rclpy.init(args=config.ros_args, signal_handler_options=SignalHandlerOptions.NO)
    node = RealtimeNode(config, connection, stopping)
    node.get_logger().info(f"real-time process {os.getpid()}: {priority}")
    # Everything made so far lives as long as the process: keep it out of the collector's
    # full passes, which would otherwise stop the loop for tens of ms on a loaded host.
    gc.freeze()
    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(node)
    node.start()
    try:
        while rclpy.ok() and not stopping.is_set():
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.stop()
        node.get_logger().info(
            f"loop: {node.loop.iterations} iterations, {node.loop.late_iterations} late "
            f"(> {LATE_FACTOR} periods)")
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
