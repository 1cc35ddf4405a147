"""Safety checks of a joint trajectory goal before a Raven II arm moves (no ROS).

:func:`check_trajectory` takes the plain contents of a ``trajectory_msgs/JointTrajectory``
(joint names, per-point positions / velocities / times) and either returns a
:class:`CheckedTrajectory` in the arm's joint order, starting with the arm's current setpoint at
t = 0, or raises :class:`TrajectoryRejectedError` with an :class:`ErrorCode` and a reason naming the
joint and point. Rules (FollowJointTrajectory semantics):

* joint names: exactly the arm's 7 joints, in any order, no duplicates (INVALID_JOINTS);
* points: at least one; every point has one finite position per joint, velocities for all
  points or for none; times strictly increasing and >= 0 (INVALID_GOAL);
* a point at t = 0 must match the current setpoint (within ``start_tolerance``);
* positions within [lower, upper]; given velocities, and the interpolated velocity (linear, or
  cubic Hermite when velocities are given) on every segment, within the velocity limit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class ErrorCode(IntEnum):
    """Result codes; the same values as suture_msgs/action/ExecuteTrajectory."""

    SUCCESSFUL = 0
    INVALID_GOAL = -1
    INVALID_JOINTS = -2
    OLD_HEADER_TIMESTAMP = -3
    PATH_TOLERANCE_VIOLATED = -4
    GOAL_TOLERANCE_VIOLATED = -5
    ESTOPPED = -6
    CANCELED = -7


class TrajectoryRejectedError(ValueError):
    """A goal that must not run; ``code`` says which rule it broke, the message says where."""

    def __init__(self, code: ErrorCode, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


@dataclass(frozen=True)
class CheckedTrajectory:
    """A validated trajectory in arm joint order; point 0 is the start setpoint at t = 0."""

    times: np.ndarray
    """(N,) seconds from the start, strictly increasing, times[0] == 0."""
    positions: np.ndarray
    """(N, J) joint positions."""
    velocities: np.ndarray | None
    """(N, J) joint velocities (cubic Hermite interpolation), or None (linear)."""

    @property
    def duration(self) -> float:
        return float(self.times[-1])


@dataclass(frozen=True)
class JointLimits:
    """One arm's joints: names (arm order), position box and speed limit (rad, m, s)."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray

    def unit(self, joint: int) -> str:
        """Position unit of a joint: "m" for insertion, else "rad"."""
        return "m" if self.names[joint].endswith("_ins") else "rad"


def joint_order(joint_names: Sequence[str], limits: JointLimits) -> np.ndarray:
    """Index in ``joint_names`` of each arm joint; raises INVALID_JOINTS unless the names are
    exactly the arm's joints (any order)."""
    expected = ", ".join(limits.names)
    if not joint_names:
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_JOINTS, f"trajectory has no joint_names; expected {expected}"
        )
    seen: set[str] = set()
    for name in joint_names:
        if name in seen:
            raise TrajectoryRejectedError(
                ErrorCode.INVALID_JOINTS, f"duplicate joint name {name!r}"
            )
        seen.add(name)
    unknown = [n for n in joint_names if n not in limits.names]
    if unknown:
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_JOINTS,
            f"unknown joint(s) {', '.join(map(repr, unknown))}; expected {expected}",
        )
    missing = [n for n in limits.names if n not in seen]
    if missing:
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_JOINTS, f"missing joint(s) {', '.join(missing)}"
        )
    index = {name: i for i, name in enumerate(joint_names)}
    return np.array([index[name] for name in limits.names])


def _matrix(
    rows: Sequence[Sequence[float]], what: str, n_joints: int, optional: bool
) -> np.ndarray | None:
    """Stack per-point values into (N, J); None when ``optional`` and no point has any."""
    lengths = {len(row) for row in rows}
    if optional and lengths <= {0}:
        return None
    for i, row in enumerate(rows):
        if len(row) != n_joints:
            hint = " (give velocities for every point or for none)" if optional else ""
            raise TrajectoryRejectedError(
                ErrorCode.INVALID_GOAL,
                f"point {i} has {len(row)} {what} for {n_joints} joints{hint}",
            )
    return np.array(rows, dtype=float).reshape(len(rows), n_joints)


def _check_finite(values: np.ndarray, what: str, names: Sequence[str]) -> None:
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        point, joint = bad[0]
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_GOAL, f"point {point}: {names[joint]} {what} is not finite"
        )


def _peak_speed(
    times: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None
) -> np.ndarray:
    """(N-1, J) largest |velocity| on each segment of the interpolation."""
    dt = np.diff(times)[:, None]
    average = np.diff(positions, axis=0) / dt
    if velocities is None:
        return np.abs(average)
    # Hermite velocity on a segment, s in [0, 1]: v(s) = v0 + b s + c s² (a quadratic).
    v0, v1 = velocities[:-1], velocities[1:]
    b = 6.0 * average - 4.0 * v0 - 2.0 * v1
    c = 3.0 * (v0 + v1) - 6.0 * average
    peak = np.maximum(np.abs(v0), np.abs(v1))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(c != 0.0, -b / (2.0 * c), -1.0)
    inside = (s > 0.0) & (s < 1.0)
    vertex = np.abs(v0 + b * s + c * s * s)
    return np.where(inside, np.maximum(peak, vertex), peak)


def _read_points(
    joint_names: Sequence[str],
    times: Sequence[float],
    positions: Sequence[Sequence[float]],
    velocities: Sequence[Sequence[float]],
    limits: JointLimits,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Times (N,), positions and velocities (N, J) in arm joint order; checks names, counts,
    times (finite, >= 0, increasing) and finite values."""
    order = joint_order(joint_names, limits)
    n_joints = len(limits.names)
    if not len(times):
        raise TrajectoryRejectedError(ErrorCode.INVALID_GOAL, "trajectory has no points")
    if len(positions) != len(times) or len(velocities) not in (0, len(times)):
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_GOAL, "positions, velocities and times disagree on the point count"
        )
    t = np.asarray(times, dtype=float)
    q = _matrix(positions, "positions", n_joints, optional=False)[:, order]
    v = _matrix(velocities, "velocities", n_joints, optional=True)
    if v is not None:
        v = v[:, order]
    if not np.all(np.isfinite(t)) or np.any(t < 0.0):
        point = int(np.argmax(~np.isfinite(t) | (t < 0.0)))
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_GOAL, f"point {point}: time_from_start {t[point]} s is invalid"
        )
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        point = int(np.argmax(steps <= 0.0)) + 1
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_GOAL,
            f"point {point}: time_from_start {t[point]:.6g} s is not after point {point - 1} "
            f"({t[point - 1]:.6g} s); times must increase",
        )
    _check_finite(q, "position", limits.names)
    if v is not None:
        _check_finite(v, "velocity", limits.names)
    return t, q, v


def _check_limits(q: np.ndarray, v: np.ndarray | None, limits: JointLimits) -> None:
    """Positions within [lower, upper] and given velocities within the speed limit."""
    names = limits.names
    outside = (q < limits.lower) | (q > limits.upper)
    if np.any(outside):
        point, joint = np.argwhere(outside)[0]
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_GOAL,
            f"point {point}: {names[joint]} = {q[point, joint]:.6g} {limits.unit(joint)} is "
            f"outside the limits [{limits.lower[joint]:.6g}, {limits.upper[joint]:.6g}]",
        )
    if v is not None and np.any(np.abs(v) > limits.velocity):
        point, joint = np.argwhere(np.abs(v) > limits.velocity)[0]
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_GOAL,
            f"point {point}: {names[joint]} velocity {v[point, joint]:.6g} "
            f"{limits.unit(joint)}/s exceeds the limit {limits.velocity[joint]:.6g}",
        )


def _from_start(t: np.ndarray, q: np.ndarray, v: np.ndarray | None, limits: JointLimits,
                start: np.ndarray, start_tolerance: float):
    """The trajectory beginning at ``start`` at t = 0: its point 0 is the start, or it is
    prepended."""
    start = np.asarray(start, dtype=float)
    if t[0] == 0.0:
        gap = np.abs(q[0] - start)
        if np.any(gap > start_tolerance):
            joint = int(np.argmax(gap))
            raise TrajectoryRejectedError(
                ErrorCode.INVALID_GOAL,
                f"point 0 at time_from_start 0 is {gap[joint]:.6g} {limits.unit(joint)} away "
                f"from the current {limits.names[joint]} setpoint; give it a time > 0 to move "
                "there",
            )
        q[0] = start
        return t, q, v
    t = np.concatenate(([0.0], t))
    q = np.vstack((start, q))
    if v is not None:
        v = np.vstack((np.zeros(len(limits.names)), v))
    return t, q, v


def check_trajectory(
    joint_names: Sequence[str],
    times: Sequence[float],
    positions: Sequence[Sequence[float]],
    velocities: Sequence[Sequence[float]],
    limits: JointLimits,
    start: np.ndarray,
    start_tolerance: float = 1e-3,
) -> CheckedTrajectory:
    """Validate a trajectory for one arm starting from setpoint ``start``; see the module doc."""
    t, q, v = _read_points(joint_names, times, positions, velocities, limits)
    _check_limits(q, v, limits)
    t, q, v = _from_start(t, q, v, limits, start, start_tolerance)
    speed = _peak_speed(t, q, v)
    over = speed > limits.velocity * (1.0 + 1e-9)
    if np.any(over):
        segment, joint = np.argwhere(over)[0]
        # Report points in the goal's numbering (the prepended start point is "start").
        first = segment - (len(t) - len(times))
        origin = "the start" if first < 0 else f"point {first}"
        raise TrajectoryRejectedError(
            ErrorCode.INVALID_GOAL,
            f"{limits.names[joint]} would move at {speed[segment, joint]:.6g} "
            f"{limits.unit(joint)}/s between {origin} and point {first + 1}, over the limit "
            f"{limits.velocity[joint]:.6g}",
        )
    return CheckedTrajectory(times=t, positions=q, velocities=v)
