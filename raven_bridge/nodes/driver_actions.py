"""The mock driver's ExecuteTrajectory action servers, one per arm (in the parent process).

A goal is checked and converted in the goal callback (:func:`~raven_bridge.nodes.driver_goals.
prepare_goal`), in this process, which does not run the 1 kHz loop, and rejected there, with
the reason on ``/diagnostics`` and in the log, when it fails or the arm is busy, e-stopped or
faulted. An accepted goal's path goes to the real-time process as numpy arrays in shared memory
(:func:`~raven_bridge.nodes.driver_ipc.share_path`); that process starts it as a pointer swap
under its lock, unless an e-stop came after the check (ESTOPPED: a goal sent before an e-stop
never runs) or the arm moved since. Feedback, read from the shared state, follows at
``feedback_rate`` until the real-time process reports the outcome.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from suture_msgs.action import ExecuteTrajectory

from raven_bridge.nodes.driver_goals import BIG_GOAL_POINTS, PreparedGoal, prepare_goal
from raven_bridge.nodes.driver_ipc import share_path
from raven_bridge.nodes.driver_loop import stamp
from raven_bridge.nodes.driver_process import RealtimeProcess, RealtimeProcessError
from raven_bridge.nodes.driver_status import Diagnostics
from raven_bridge.robot.trajectory_checks import ErrorCode, JointLimits, TrajectoryRejectedError

ACTION = "execute_trajectory"
"""Per arm, relative: ``<arm>/execute_trajectory``."""


@dataclass
class GoalSettings:
    """Live settings of goal handling; the node updates them on a parameter change."""

    start_tolerance: float
    max_goal_points: int
    release_memory_in: int = 0
    """Status ticks until the memory of a big goal's message is released (0 = nothing due)."""


class TrajectoryActions:
    """ExecuteTrajectory for every arm of the driver."""

    def __init__(self, node, realtime: RealtimeProcess, status: Diagnostics,
                 settings: GoalSettings, feedback_period: float, release_ticks: int) -> None:
        self._node, self._realtime, self._status = node, realtime, status
        self.settings = settings
        self._feedback_period = feedback_period
        self._release_ticks = release_ticks
        self._prepared: dict[int, PreparedGoal] = {}
        self._reserving = threading.Lock()
        self._reserved: set[str] = set()
        """Arms with a goal from its acceptance until its execution ends (one goal per arm)."""

    def serve(self, arm: str, limits: JointLimits, callback_group) -> ActionServer:
        return ActionServer(
            self._node, ExecuteTrajectory, f"{arm}/{ACTION}",
            execute_callback=lambda goal: self._execute(arm, limits, goal),
            goal_callback=lambda request: self._on_goal(arm, limits, request),
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=callback_group,
        )

    def _on_goal(self, arm: str, limits: JointLimits, request) -> GoalResponse:
        """Check and convert a goal here, away from the loop; reject it with its reason."""
        big = len(request.trajectory.points) >= BIG_GOAL_POINTS
        try:
            self._check_arm_free(arm)
            setpoint = self._realtime.states.read(arm).setpoint
            prepared = prepare_goal(request.trajectory, limits, setpoint,
                                    self.settings.start_tolerance, self.settings.max_goal_points)
            with self._reserving:  # two goals for one arm may be checked at once
                self._check_arm_free(arm)
                self._reserved.add(arm)
        except TrajectoryRejectedError as error:
            self._status.refuse(arm, ACTION, error.code.name, str(error))
            return GoalResponse.REJECT
        except Exception as error:  # a malformed goal must not kill the driver
            self._status.refuse(arm, ACTION, "INVALID_GOAL", f"malformed goal: {error}")
            return GoalResponse.REJECT
        finally:
            if big:  # its message's objects go when this returns (or, accepted, just below)
                self._release_memory_soon()
        # rclpy keeps the request with the goal handle long after the goal ends: keep only
        # the checked arrays.
        request.trajectory.points = []
        self._prepared[id(request)] = prepared
        return GoalResponse.ACCEPT

    def _release_memory_soon(self) -> None:
        """Have the node hand freed memory back to the system in a moment (see
        :func:`~raven_bridge.nodes.driver_goals.release_memory`)."""
        self.settings.release_memory_in = self._release_ticks

    def _check_arm_free(self, arm: str) -> None:
        """Raise unless the arm may take a goal now."""
        if not self._realtime.ready():
            raise TrajectoryRejectedError(ErrorCode.INVALID_GOAL,
                                          "the driver's control loop is not running")
        states = self._realtime.states
        if states.flag("fault"):
            raise TrajectoryRejectedError(ErrorCode.INVALID_GOAL,
                                          "driver fault: the control loop stopped")
        if states.flag("estopped"):
            raise TrajectoryRejectedError(ErrorCode.ESTOPPED,
                                          "e-stop is active; call estop_reset first")
        if arm in self._reserved:
            raise TrajectoryRejectedError(ErrorCode.INVALID_GOAL,
                                          f"arm {arm} is already executing a goal")

    def _execute(self, arm: str, limits: JointLimits,
                 goal: ServerGoalHandle) -> ExecuteTrajectory.Result:
        """Run one accepted goal; every failure ends it with a reason."""
        prepared = self._prepared.pop(id(goal.request))
        big = len(prepared.trajectory.times) >= BIG_GOAL_POINTS
        try:
            code, message, token = self._start(arm, prepared)
            del prepared  # the real-time process has the path now: free the arrays here
            if code is ErrorCode.SUCCESSFUL:
                code, message = self._follow(arm, limits, goal, token)
        except RealtimeProcessError as error:
            code, message = ErrorCode.ESTOPPED, f"driver fault: {error}"
        finally:
            self._reserved.discard(arm)
            if big:
                self._release_memory_soon()
        if code is ErrorCode.SUCCESSFUL:
            goal.succeed()
        elif code is ErrorCode.CANCELED:
            goal.canceled()
        else:
            goal.abort()
            self._status.refuse(arm, ACTION, code.name, f"goal aborted: {message}")
        return ExecuteTrajectory.Result(error_code=int(code), error_string=message)

    def _start(self, arm: str, prepared: PreparedGoal) -> tuple[ErrorCode, str, int]:
        """Hand the path to the real-time process; (SUCCESSFUL, "", token) once it runs."""
        shared, memory = share_path(prepared.path)
        try:
            token = self._realtime.send(
                "start", arm, shared, prepared.start_time, prepared.accepted_at,
                prepared.start_setpoint.tolist(), self.settings.start_tolerance)
            answer = self._realtime.answer(token, None, ("started", "ended"))
        finally:
            memory.unlink()  # the child maps it now (or refused it): freed when it lets go
        if answer[0] == "ended":
            return ErrorCode(answer[1]), answer[2], token
        return ErrorCode.SUCCESSFUL, "", token
    def _follow(self, arm: str, limits: JointLimits, goal: ServerGoalHandle,
                token: int) -> tuple[ErrorCode, str]:
        """Publish feedback until the goal ends; turn a cancel request into a hold."""
        feedback = ExecuteTrajectory.Feedback(joint_names=list(limits.names))
        cancel_sent = False
        while True:
            answer = self._realtime.answer(token, self._feedback_period, ("ended",))
            if answer is not None:
                return ErrorCode(answer[1]), answer[2]
            if goal.is_cancel_requested and not cancel_sent:
                cancel_sent = True
                self._realtime.request("stop", arm, token, int(ErrorCode.CANCELED),
                                       "canceled by the client; holding position")
            self._publish_feedback(goal, feedback, arm)

    def _publish_feedback(self, goal: ServerGoalHandle, feedback, arm: str) -> None:
        state = self._realtime.states.read(arm)
        stamp(feedback.header.stamp, time.time_ns())
        sec, nanosec = divmod(round(max(state.trajectory_time, 0.0) * 1e9), 1_000_000_000)
        for point, positions, velocities in (
            (feedback.desired, state.setpoint, state.setpoint_velocity),
            (feedback.actual, state.measured, state.measured_velocity),
            (feedback.error, state.setpoint - state.measured,
             state.setpoint_velocity - state.measured_velocity),
        ):
            point.positions, point.velocities = positions.tolist(), velocities.tolist()
            point.time_from_start.sec, point.time_from_start.nanosec = sec, nanosec
        goal.publish_feedback(feedback)
