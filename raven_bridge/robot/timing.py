"""Time-optimal time-parameterisation of a joint path under per-joint velocity/acceleration limits.

The path is the polyline through the waypoints, each segment split at its midpoint, with path
parameter s = grid index (ṡ = ds/dt) and s̈ constant on each interval between grid points.
Every interval must satisfy |q'·ṡ| ≤ v_max and |q'·s̈ + q''·ṡ²| ≤ a_max at both of its ends,
with q' its slope and q'' the second difference at that end (the turn at a waypoint), starting
and ending at rest. In x = ṡ² these constraints are linear, so the fastest profile follows from
one backward pass (largest x from which the robot can still stop, in closed form) and one
forward pass (largest acceleration): the collocation discretisation of TOPP-RA (Pham & Pham,
IEEE T-RO 2018), solved without an LP since there is one path variable. Velocities hold exactly
on every segment; dense paths (IK along a suture arc) approach the continuous optimum; a
straight line gets d/v + v/a, a single segment the bang-bang 2·sqrt(d/a) (no cruise, as the
half-segment grid only checks the speed at its midpoint).
"""

from __future__ import annotations

import numpy as np

CONTROL_PERIOD = 0.001
"""Shortest segment duration, s: one Raven control step (S1 defines.h ``STEP_PERIOD`` = 1 ms);
only stationary or extremely short segments reach it."""

_X_CAP = 1e12  # bound on ṡ² where no joint moves, keeps the arithmetic finite


PLANNING_FRACTION = 0.95
"""Plans use this fraction of the joint limits, so that rounding never trips a driver's check."""

def time_parameterize(
    q_path: np.ndarray,
    vel_limits: np.ndarray,
    acc_limits: np.ndarray,
    min_segment_time: float = CONTROL_PERIOD,
) -> np.ndarray:
    """Waypoint times (N,), starting at 0 and increasing, for a joint path (N, n): the fastest
    timing (in the discretised sense above) within ``vel_limits`` and ``acc_limits`` (n,)."""
    q_path = np.asarray(q_path, dtype=float)
    vel_limits = np.asarray(vel_limits, dtype=float)
    acc_limits = np.asarray(acc_limits, dtype=float)
    if q_path.ndim != 2 or len(q_path) < 2:
        raise ValueError(f"q_path must have shape (N >= 2, n), got {q_path.shape}")
    if vel_limits.shape != q_path.shape[1:] or acc_limits.shape != q_path.shape[1:]:
        raise ValueError("vel_limits and acc_limits need one value per joint")
    if np.any(vel_limits <= 0.0) or np.any(acc_limits <= 0.0) or min_segment_time <= 0.0:
        raise ValueError("limits and min_segment_time must be positive")

    slope = np.repeat(0.5 * np.diff(q_path, axis=0), 2, axis=0)  # q' per half-segment
    turn = np.zeros((len(slope) + 1, q_path.shape[1]))  # q'' per grid point
    turn[1:-1] = np.diff(slope, axis=0)
    x, limit, rest_accel = _fastest_profile(slope, turn, vel_limits, acc_limits)
    speed = np.sqrt(x)
    with np.errstate(divide="ignore"):
        steps = 2.0 / (speed[:-1] + speed[1:])
    # between two (near-)stops, e.g. a sharp turn just before the final rest, constant s̈
    # cannot cross the interval: move rest to rest there with the zero-speed bound on s̈
    stopped = np.maximum(x[:-1], x[1:]) < 1e-9 * rest_accel
    peak = np.minimum(np.minimum(limit[:-1], limit[1:]), rest_accel)[stopped]
    steps[stopped] = 1.0 / np.sqrt(peak) + np.sqrt(peak) / rest_accel[stopped]
    steps = np.maximum(steps, 0.5 * min_segment_time)
    return np.append(0.0, np.cumsum(steps))[0::2]


def _fastest_profile(
    slope: np.ndarray, turn: np.ndarray, vel_limits: np.ndarray, acc_limits: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x = ṡ² per grid point (backward pass, then forward pass), the velocity bound on x per
    point and the bound on |s̈| at zero speed per interval.

    Interval i (slope q', control u = s̈) must meet |q'·u + q''_i·x_i| ≤ a at its start and
    |q'·u + q''_i+1·x_i+1| ≤ a at its end, with x_i+1 = x_i + 2u. Each row reads
    −a ≤ c·u + d·x_i ≤ a, i.e. u ∈ [−a/|c| − (d/c)·x_i, a/|c| − (d/c)·x_i]."""
    moving = np.abs(slope) > 1e-15
    with np.errstate(divide="ignore"):
        speed_bound = np.where(moving, (vel_limits / np.abs(slope)) ** 2, np.inf).min(axis=1)
    limit = np.minimum(np.append(speed_bound, np.inf), np.append(np.inf, speed_bound))
    limit = np.minimum(limit, _X_CAP)
    point_limit = limit.copy()
    limit[0] = limit[-1] = 0.0

    c = np.hstack((slope, slope + 2.0 * turn[1:]))  # (M - 1, 2n): start rows, end rows
    d = np.hstack((turn[:-1], turn[1:]))
    a = np.tile(acc_limits, 2)
    active = np.abs(c) > 1e-15
    with np.errstate(divide="ignore", invalid="ignore"):
        static = np.where(~active & (np.abs(d) > 0.0), a / np.abs(d), np.inf).min(axis=1)
        width = np.where(active, a / np.abs(c), np.inf)  # a/|c|
        drift = np.where(active, -d / c, 0.0)  # −d/c
    limit[:-1] = np.minimum(limit[:-1], static)

    for i in range(len(limit) - 2, -1, -1):
        lower_0 = np.append(-width[i], 0.0)  # u ≥ lower_0 + lower_x·x (last: x_i+1 ≥ 0)
        lower_x = np.append(drift[i], -0.5)
        upper_0 = np.append(width[i], 0.5 * limit[i + 1])  # (last: x_i+1 ≤ limit_i+1)
        upper_x = np.append(drift[i], -0.5)
        coefficient = lower_x[:, None] - upper_x[None, :]
        room = upper_0[None, :] - lower_0[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            bounds = np.where(coefficient > 0.0, room / coefficient, np.inf)
        limit[i] = min(limit[i], bounds.min())

    x = np.zeros(len(limit))
    for i in range(len(limit) - 1):
        accel = np.min(width[i] + drift[i] * x[i])
        x[i + 1] = min(limit[i + 1], max(x[i] + 2.0 * accel, 0.0))
    return x, point_limit, np.minimum(width.min(axis=1), _X_CAP)
