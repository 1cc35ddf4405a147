"""The mock driver's ExecuteTrajectory action servers, one per arm.

A goal is checked and converted in the goal callback (:func:`~raven_bridge.nodes.driver_goals.
prepare_goal`, outside the 1 kHz loop and its lock) and rejected there, with the reason on
``/diagnostics`` and in the log, when it fails or the arm is busy, e-stopped or faulted. An
accepted goal starts as a pointer swap under the lock, unless an e-stop came after its check
(ESTOPPED: a goal sent before an e-stop never runs) or the arm moved since; then feedback
follows at ``feedback_rate`` until the simulation reports the outcome.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from suture_msgs.action import ExecuteTrajectory

from raven_bridge.nodes.driver_goals import (
    BIG_GOAL_POINTS,
    PreparedGoal,
    moved_since_check,
    prepare_goal,
)
from raven_bridge.nodes.driver_loop import ControlLoop, DriverArm, stamp
from raven_bridge.nodes.driver_status import DriverStatus
from raven_bridge.robot.trajectory_checks import ErrorCode, TrajectoryRejectedError

ACTION = "execute_trajectory"
"""Per arm, relative: ``<arm>/execute_trajectory``."""


@dataclass
class GoalSettings:
    """What goal handling reads under the driver's lock; the node updates it live."""

    start_tolerance: float
    max_goal_points: int
    estopped_at: float = 0.0
    """System time (s) of the last e-stop or reset: goals checked before it never start."""
    release_memory_in: int = 0
    """Status ticks until the memory of a big goal's message is released (0 = nothing due)."""


class TrajectoryActions:
    """ExecuteTrajectory for every arm of the driver."""

    def __init__(self, node, loop: ControlLoop, lock: threading.Lock, status: DriverStatus,
                 settings: GoalSettings, feedback_period: float, release_ticks: int) -> None:
        self._node, self._loop, self._lock, self._status = node, loop, lock, status
        self.settings = settings
        self._feedback_period = feedback_period
        self._release_ticks = release_ticks
        self._prepared: dict[int, tuple[object, PreparedGoal]] = {}

    def serve(self, arm: DriverArm, callback_group) -> ActionServer:
        return ActionServer(
            self._node, ExecuteTrajectory, f"{arm.name}/{ACTION}",
            execute_callback=lambda goal: self._execute(arm, goal),
            goal_callback=lambda request: self._on_goal(arm, request),
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=callback_group,
        )

    def _on_goal(self, arm: DriverArm, request) -> GoalResponse:
        """Check and convert a goal here, outside the loop; reject it with its reason."""
        if len(request.trajectory.points) >= BIG_GOAL_POINTS:
            self.settings.release_memory_in = self._release_ticks
        try:
            with self._lock:
                self._check_arm_free(arm)
                setpoint = arm.sim.setpoint.copy()
                tolerance = self.settings.start_tolerance
                max_points = self.settings.max_goal_points
            prepared = prepare_goal(request.trajectory, arm.limits, setpoint, tolerance,
                                    max_points)
            with self._lock:
                self._check_arm_free(arm)
                arm.goal_reserved = True
        except TrajectoryRejectedError as error:
            self._status.refuse(arm.name, ACTION, error.code.name, str(error))
            return GoalResponse.REJECT
        except Exception as error:  # a malformed goal must not kill the driver
            self._status.refuse(arm.name, ACTION, "INVALID_GOAL", f"malformed goal: {error}")
            return GoalResponse.REJECT
        # rclpy keeps the request with the goal handle long after the goal ends: keep only
        # the checked arrays.
        request.trajectory.points = []
        self._prepared[id(request)] = (request, prepared)
        return GoalResponse.ACCEPT

    def _check_arm_free(self, arm: DriverArm) -> None:
        """Raise unless the arm may take a goal now (call under the lock)."""
        if self._loop.failure:
            raise TrajectoryRejectedError(ErrorCode.INVALID_GOAL,
                                          "driver fault: the control loop stopped")
        if arm.sim.estopped:
            raise TrajectoryRejectedError(ErrorCode.ESTOPPED,
                                          "e-stop is active; call estop_reset first")
        if arm.goal_reserved:
            raise TrajectoryRejectedError(ErrorCode.INVALID_GOAL,
                                          f"arm {arm.name} is already executing a goal")

    def _execute(self, arm: DriverArm, goal: ServerGoalHandle) -> ExecuteTrajectory.Result:
        """Run one accepted goal; every failure ends it with a reason."""
        _, prepared = self._prepared.pop(id(goal.request))
        try:
            code, message = self._start(arm, prepared)
            if code is ErrorCode.SUCCESSFUL:
                code, message = self._follow(arm, goal)
        finally:
            with self._lock:
                arm.goal_reserved = False
        if code is ErrorCode.SUCCESSFUL:
            goal.succeed()
        elif code is ErrorCode.CANCELED:
            goal.canceled()
        else:
            goal.abort()
            self._status.refuse(arm.name, ACTION, code.name, f"goal aborted: {message}")
        return ExecuteTrajectory.Result(error_code=int(code), error_string=message)

    def _start(self, arm: DriverArm, prepared: PreparedGoal) -> tuple[ErrorCode, str]:
        """Hand the prepared path to the simulation, unless an e-stop or a move came between."""
        with self._lock:
            if arm.sim.estopped or prepared.accepted_at < self.settings.estopped_at:
                return ErrorCode.ESTOPPED, "an e-stop came after the goal was accepted"
            moved = moved_since_check(prepared, arm.sim.setpoint, self.settings.start_tolerance)
            if moved:
                return ErrorCode.INVALID_GOAL, moved
            arm.sim.start_path(prepared.path, prepared.delay(time.time()))
        return ErrorCode.SUCCESSFUL, ""

    def _follow(self, arm: DriverArm, goal: ServerGoalHandle) -> tuple[ErrorCode, str]:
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
                desired, desired_velocity = sim.setpoint.copy(), sim.setpoint_velocity.copy()
                actual, actual_velocity = sim.measured.copy(), sim.measured_velocity.copy()
                elapsed = max(sim.trajectory_time, 0.0)
            stamp(feedback.header.stamp, time.time_ns())
            sec, nanosec = divmod(round(elapsed * 1e9), 1_000_000_000)
            for point, positions, velocities in (
                (feedback.desired, desired, desired_velocity),
                (feedback.actual, actual, actual_velocity),
                (feedback.error, desired - actual, desired_velocity - actual_velocity),
            ):
                point.positions, point.velocities = positions.tolist(), velocities.tolist()
                point.time_from_start.sec, point.time_from_start.nanosec = sec, nanosec
            goal.publish_feedback(feedback)
