"""ExecuteTrajectory goals of the mock driver, checked and converted before the arm sees them.

:func:`prepare_goal` runs in the action's goal callback (an executor thread, never the 1 kHz
loop, and without the loop's lock): it bounds the goal's size, reads the header stamp, converts
the points into arrays once and checks them (:func:`raven_bridge.robot.trajectory_checks.
check_trajectory`) against a copy of the arm's setpoint. A goal that fails is rejected there,
with a :class:`TrajectoryRejectedError` saying why. What the loop then receives is a ready
:class:`~raven_bridge.robot.simulation.JointPath` (in shared memory, :mod:`raven_bridge.nodes.
driver_ipc`): starting it is a pointer swap under the loop's lock.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import time
from dataclasses import dataclass

import numpy as np
from trajectory_msgs.msg import JointTrajectory

from raven_bridge.robot.simulation import JointPath
from raven_bridge.robot.trajectory_checks import (
    CheckedTrajectory,
    ErrorCode,
    JointLimits,
    TrajectoryRejectedError,
    check_trajectory,
)

OLD_STAMP_TOLERANCE = 0.05
"""A goal whose header stamp is older than this (s) is OLD_HEADER_TIMESTAMP."""
MAX_START_DELAY = 10.0
"""A goal may not be scheduled further ahead than this (s)."""
BIG_GOAL_POINTS = 5000
"""After a goal this big (accepted or not) the driver hands freed memory back to the system."""


@dataclass(frozen=True)
class PreparedGoal:
    """A checked goal, ready for the simulation."""

    path: JointPath
    trajectory: CheckedTrajectory
    start_time: float
    """System time (s) to start at; 0 = as soon as it is executed."""
    accepted_at: float
    """System time (s) of the check; a goal checked before an e-stop never runs."""
    start_setpoint: np.ndarray
    """The setpoint the goal was checked against (its point at t = 0)."""

    def delay(self, now: float) -> float:
        """Seconds from ``now`` until the scheduled start (0 = start now)."""
        return max(self.start_time - now, 0.0) if self.start_time else 0.0


def _seconds(duration) -> float:
    return duration.sec + 1e-9 * duration.nanosec


def _start_time(trajectory: JointTrajectory, now: float) -> float:
    """The scheduled start from header.stamp (0 = none); refuses old or far-ahead stamps."""
    stamp = _seconds(trajectory.header.stamp)
    if not stamp:
        return 0.0
    delay = stamp - now
    if delay < -OLD_STAMP_TOLERANCE:
        raise TrajectoryRejectedError(ErrorCode.OLD_HEADER_TIMESTAMP, (
            f"trajectory header.stamp is {-delay:.3f} s in the past; use a zero stamp to "
            "start on acceptance"))
    if delay > MAX_START_DELAY:
        raise TrajectoryRejectedError(ErrorCode.INVALID_GOAL, (
            f"trajectory header.stamp is {delay:.1f} s ahead (at most {MAX_START_DELAY} s)"))
    return stamp


def prepare_goal(trajectory: JointTrajectory, limits: JointLimits, setpoint: np.ndarray,
                 start_tolerance: float, max_points: int) -> PreparedGoal:
    """Check one goal for an arm at ``setpoint``; TrajectoryRejectedError says why not."""
    now = time.time()
    points = trajectory.points
    if len(points) > max_points:
        raise TrajectoryRejectedError(ErrorCode.INVALID_GOAL, (
            f"trajectory has {len(points)} points, more than max_goal_points = {max_points}"))
    start_time = _start_time(trajectory, now)
    checked = check_trajectory(
        list(trajectory.joint_names),
        [_seconds(p.time_from_start) for p in points],
        [p.positions for p in points],
        [p.velocities for p in points],
        limits,
        setpoint,
        start_tolerance,
    )
    return PreparedGoal(path=JointPath(checked), trajectory=checked, start_time=start_time,
                        accepted_at=now, start_setpoint=np.array(setpoint))


def moved_since_check(start_setpoint: np.ndarray, setpoint: np.ndarray, tolerance: float) -> str:
    """Why a goal checked at ``start_setpoint`` can no longer start from ``setpoint`` ("" when
    it still can)."""
    gap = np.abs(setpoint - start_setpoint)
    if np.all(gap <= tolerance):
        return ""
    return (f"the arm moved {gap.max():.6g} since the goal was checked (start_tolerance "
            f"{tolerance:g}); send it again")


def release_memory() -> None:
    """Hand the memory a big goal's message used back to the system (glibc: malloc_trim).

    rclpy turns a goal into one Python object per point (about 0.6 kB each); once they are
    freed, the C allocator keeps the pages unless asked to return them.
    """
    gc.collect()
    name = ctypes.util.find_library("c")
    if name:
        libc = ctypes.CDLL(name)
        if hasattr(libc, "malloc_trim"):
            libc.malloc_trim(0)

