"""Interpolated joint moves of a CRTK arm (``move_jp``, ``move_jr``, ``home``; no ROS).

A move goes from the current setpoint to a goal on a minimum-jerk profile shared by all joints,
s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ with τ = t / T, whose peak speed is 15/8 · d / T and peak acceleration
10/√3 · d / T² for a joint moving d. T is the shortest duration that keeps every joint within
its speed and acceleration limits (and at least :data:`MIN_DURATION`, so that even a move of
nothing is seen busy). The profile is sampled every :data:`SAMPLE_PERIOD` with its exact
velocities, so the driver's cubic Hermite interpolation follows it closely.
"""

from __future__ import annotations

import math

import numpy as np

from raven_bridge.robot.simulation import JointPath
from raven_bridge.robot.trajectory_checks import CheckedTrajectory

PEAK_SPEED = 15.0 / 8.0
"""Peak of ds/dτ of the minimum-jerk profile."""
PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
"""Peak of |d²s/dτ²| of the minimum-jerk profile."""
MIN_DURATION = 0.02
"""Shortest move (s)."""
SAMPLE_PERIOD = 0.01
"""Time between the samples of a move (s)."""


def move_duration(distance: np.ndarray, velocity_limit: np.ndarray,
                  acceleration_limit: np.ndarray) -> float:
    """The shortest duration (s) of a minimum-jerk move of |distance| per joint within the
    limits (each > 0)."""
    distance = np.abs(np.asarray(distance, dtype=float))
    by_speed = PEAK_SPEED * distance / np.asarray(velocity_limit, dtype=float)
    by_acceleration = np.sqrt(PEAK_ACCELERATION * distance / np.asarray(acceleration_limit,
                                                                        dtype=float))
    return max(float(np.max(by_speed)), float(np.max(by_acceleration)), MIN_DURATION)


def joint_move(start: np.ndarray, goal: np.ndarray, velocity_limit: np.ndarray,
               acceleration_limit: np.ndarray) -> JointPath:
    """The path of a move from ``start`` to ``goal`` (arm joint order) within the limits."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    distance = goal - start
    duration = move_duration(distance, velocity_limit, acceleration_limit)
    count = max(math.ceil(duration / SAMPLE_PERIOD), 2) + 1
    tau = np.linspace(0.0, 1.0, count)
    s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)
    ds = 30.0 * tau ** 2 * (1.0 - tau) ** 2 / duration
    positions = start + s[:, None] * distance
    positions[-1] = goal
    velocities = ds[:, None] * distance
    return JointPath(CheckedTrajectory(tau * duration, positions, velocities))
