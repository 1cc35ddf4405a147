"""The mock driver's real-time part: one thread stepping every arm at ``sim_rate`` (1 kHz).

It runs in the driver's real-time process (:mod:`raven_bridge.nodes.driver_realtime`), apart
from goal handling.

The loop sleeps to absolute deadlines and catches up (several steps in one wake-up, at most
:data:`MAX_CATCH_UP`) after a late wake-up, so that simulated time keeps pace with the wall
clock under load. Under the lock it only steps the simulations and copies their state into
preallocated messages; publishing happens after the lock is released, and nothing else
(logging, goal checks, parameter changes) runs in this thread. Should a step raise, the loop
halts every arm, records the failure (:attr:`ControlLoop.failure`) and ends: the driver then
reports FAULT and refuses motion.
"""

from __future__ import annotations

import array
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from raven_bridge.robot.joints import JOINTS, grasp_opening
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.quaternion import quaternion_xyzw
from raven_bridge.robot.servo_safety import ServoLimits
from raven_bridge.robot.simulation import ArmSimulation
from raven_bridge.robot.trajectory_checks import ErrorCode, JointLimits

LATE_FACTOR = 1.5
"""A loop iteration starting this many periods after the previous one counts as late."""
MAX_CATCH_UP = 100
"""Most simulation steps run in one loop iteration to catch up after a late wake-up."""
JAW1, JAW2 = JOINTS.index("jaw1"), JOINTS.index("jaw2")


def stamp(msg_stamp, ns: int) -> None:
    """Write ``ns`` (system time, ns) into a builtin_interfaces/Time."""
    msg_stamp.sec, msg_stamp.nanosec = divmod(ns, 1_000_000_000)


def joint_state(names: list[str]) -> tuple[JointState, np.ndarray, np.ndarray]:
    """A JointState with preallocated position/velocity arrays and numpy views onto them."""
    msg = JointState(name=names)
    msg.position = array.array("d", [0.0] * len(names))
    msg.velocity = array.array("d", [0.0] * len(names))
    return msg, np.frombuffer(msg.position), np.frombuffer(msg.velocity)


@dataclass
class DriverArm:
    """One arm: its simulation, kinematics, safety settings and message buffers."""

    name: str
    kinematics: RavenArm
    limits: JointLimits
    sim: ArmSimulation
    servo_limits: ServoLimits
    measured: tuple[JointState, np.ndarray, np.ndarray]
    setpoint: tuple[JointState, np.ndarray, np.ndarray]
    pose: PoseStamped = field(default_factory=PoseStamped)
    """measured_cp's message."""
    setpoint_pose: PoseStamped = field(default_factory=PoseStamped)
    """setpoint_cp's message."""
    grasp: dict = field(default_factory=dict)
    """The grasp device's measured_js and setpoint_js (joint_state of its one joint)."""
    publishers: dict = field(default_factory=dict)


class ControlLoop:
    """Steps the arms on absolute deadlines in a thread of its own and publishes their state."""

    def __init__(self, arms: dict[str, DriverArm], lock: threading.Lock, sim_rate: float,
                 publish_every: int, state_every: int, joint_states_publisher,
                 after_step: Callable[[], None] = lambda: None) -> None:
        self.arms = arms
        self._after_step = after_step
        """Called under the lock after every iteration's steps (shares the new state)."""
        self._lock = lock
        self._period = round(1e9 / sim_rate)
        self._publish_every = publish_every
        self._state_every = state_every
        self._joint_states_publisher = joint_states_publisher
        names = [n for arm in arms.values() for n in arm.kinematics.joint_names]
        self._joint_states = joint_state(names)
        self._running = threading.Event()
        self._thread = threading.Thread(target=self._run, name="raven_sim", daemon=True)
        self.iterations = 0
        self.late_iterations = 0
        self.failure = ""
        """The traceback that ended the loop ("" while it runs)."""
        self.watchdog_trips: deque[str] = deque(maxlen=100)
        """Arms whose servo watchdog halted them, for the executor side to report."""

    def start(self) -> None:
        self._running.set()
        self._thread.start()

    def stop(self) -> None:
        self._running.clear()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        try:
            self._loop()
        except Exception:  # the arms must hold and the failure be seen, never a silent end
            self.failure = traceback.format_exc()
            with self._lock:
                for arm in self.arms.values():
                    arm.sim.stop(ErrorCode.ESTOPPED, "driver fault: the control loop stopped")

    def _wait(self, deadline: int) -> int:
        """Sleep until ``deadline`` (perf_counter ns); the number of periods due now."""
        wait = deadline - time.perf_counter_ns()
        if wait > 0:
            time.sleep(wait * 1e-9)
        late = time.perf_counter_ns() - deadline
        if late > (LATE_FACTOR - 1.0) * self._period:
            self.late_iterations += 1
        self.iterations += 1
        return 1 + late // self._period if late > 0 else 1

    def _loop(self) -> None:
        deadline = time.perf_counter_ns() + self._period
        tick = 0
        while self._running.is_set():
            steps = self._wait(deadline)
            if steps > MAX_CATCH_UP:  # stalled (e.g. suspended): resume from now, time slips
                steps, deadline = 1, time.perf_counter_ns()
            with self._lock:
                publish, state = self._step(tick, steps)
            tick += steps
            deadline += steps * self._period
            now = time.time_ns()
            if publish:
                for arm in self.arms.values():
                    stamp(arm.measured[0].header.stamp, now)
                    arm.publishers["measured_js"].publish(arm.measured[0])
            if state:
                self._publish_state(now)

    def _step(self, tick: int, steps: int) -> tuple[bool, bool]:
        """Advance every arm ``steps`` periods (under the lock); which topics are due."""
        publish = state = False
        for k in range(1, steps + 1):
            for arm in self.arms.values():
                arm.sim.step()
            publish = publish or (tick + k) % self._publish_every == 0
            state = state or (tick + k) % self._state_every == 0
        for arm in self.arms.values():
            if publish or state:
                arm.measured[1][:] = arm.sim.measured
                arm.measured[2][:] = arm.sim.measured_velocity
                arm.setpoint[1][:] = arm.sim.setpoint
                arm.setpoint[2][:] = arm.sim.setpoint_velocity
            if arm.sim.watchdog_tripped:
                arm.sim.watchdog_tripped = False
                self.watchdog_trips.append(arm.name)
        self._after_step()
        return publish, state

    def _publish_state(self, now: int) -> None:
        """setpoint_js, measured_cp (FK of the measured joints just published), setpoint_cp
        (FK of the setpoint), /joint_states."""
        offset = 0
        msg, position, velocity = self._joint_states
        for arm in self.arms.values():
            stamp(arm.setpoint[0].header.stamp, now)
            arm.publishers["setpoint_js"].publish(arm.setpoint[0])
            measured = arm.measured[1]
            for topic, pose, joints in (("measured_cp", arm.pose, measured),
                                        ("setpoint_cp", arm.setpoint_pose, arm.setpoint[1])):
                _set_pose(pose, arm.kinematics.fk(joints), now)
                arm.publishers[topic].publish(pose)
            for topic, (_, joints, speeds) in (("measured_js", arm.measured),
                                               ("setpoint_js", arm.setpoint)):
                grasp, opening, opening_speed = arm.grasp[topic]
                opening[0] = grasp_opening(joints[JAW1], joints[JAW2])
                opening_speed[0] = grasp_opening(speeds[JAW1], speeds[JAW2])
                stamp(grasp.header.stamp, now)
                arm.publishers[f"grasp/{topic}"].publish(grasp)
            n = len(measured)
            position[offset:offset + n] = measured
            velocity[offset:offset + n] = arm.measured[2]
            offset += n
        stamp(msg.header.stamp, now)
        self._joint_states_publisher.publish(msg)


def _set_pose(msg: PoseStamped, tool: np.ndarray, now: int) -> None:
    """Write the 4x4 ``tool`` pose and the stamp ``now`` (ns) into ``msg``."""
    pose = msg.pose
    pose.position.x, pose.position.y, pose.position.z = tool[:3, 3].tolist()
    o = pose.orientation
    o.x, o.y, o.z, o.w = quaternion_xyzw(tool)
    stamp(msg.header.stamp, now)
