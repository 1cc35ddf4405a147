"""time_parameterize: limits respected (checked by finite differences), known optima."""

from __future__ import annotations

import numpy as np
import pytest

from raven_bridge.robot import joints
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.timing import time_parameterize

V, A = joints.VELOCITY_LIMIT, joints.ACCELERATION_LIMIT


def finite_differences(q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment velocities and three-point accelerations at the interior waypoints."""
    dt = np.diff(t)
    velocity = np.diff(q, axis=0) / dt[:, None]
    acceleration = 2.0 * np.diff(velocity, axis=0) / (dt[1:] + dt[:-1])[:, None]
    return velocity, acceleration


def smooth_paths(count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(17)
    s = np.linspace(0.0, 1.0, 300)[:, None]
    span = joints.UPPER - joints.LOWER
    return [
        joints.HOME
        + 0.15 * span * np.sin(2 * np.pi * rng.uniform(0.3, 2.0, 7) * s + rng.uniform(0, 6, 7))
        for _ in range(count)
    ]


@pytest.mark.parametrize("index", range(6))
def test_smooth_paths_respect_limits(index: int) -> None:
    q = smooth_paths(6)[index]
    t = time_parameterize(q, V, A)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0.0)
    velocity, acceleration = finite_differences(q, t)
    assert np.all(np.abs(velocity) <= V * (1 + 1e-9))
    # the three-point estimate is a different discretisation from the solver's grid: allow 2 %
    assert np.all(np.abs(acceleration) <= A * 1.02)
    # and the limits are used, not just met: some joint is at a velocity or acceleration limit
    assert max((np.abs(velocity) / V).max(), (np.abs(acceleration) / A).max()) > 0.95


def test_sparse_random_waypoints_respect_limits() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(joints.LOWER, joints.UPPER, size=(12, 7))
        t = time_parameterize(q, V, A)
        velocity, acceleration = finite_differences(q, t)
        assert np.all(np.abs(velocity) <= V * (1 + 1e-9))
        assert np.all(np.abs(acceleration) <= A * 1.02)


@pytest.mark.parametrize(("distance", "vmax", "amax"), [(1.0, 0.5, 1.0), (0.2, 0.05, 0.1)])
def test_dense_straight_line_is_trapezoidal_optimum(
    distance: float, vmax: float, amax: float
) -> None:
    """Rest to rest along a line: T = d/v + v/a when the cruise speed is reached."""
    q = np.linspace(0.0, distance, 2001)[:, None]
    t = time_parameterize(q, np.array([vmax]), np.array([amax]))
    assert t[-1] == pytest.approx(distance / vmax + vmax / amax, rel=1e-3)


def test_single_segment_is_bang_bang() -> None:
    t = time_parameterize(
        np.array([[0.0, 0.0], [0.5, 0.1]]), np.array([10.0, 10.0]), np.array([2.0, 2.0])
    )
    assert t[-1] == pytest.approx(2.0 * np.sqrt(0.5 / 2.0))


def test_slowest_joint_sets_the_pace() -> None:
    """Scaling one joint's limits by k² (acc) and k (vel) scales the timing by 1/k."""
    q = smooth_paths(1)[0]
    t = time_parameterize(q, V, A)
    t_fast = time_parameterize(q, 2.0 * V, 4.0 * A)
    np.testing.assert_allclose(t_fast, t / 2.0, rtol=1e-9)


def test_stationary_path_gets_minimal_steps() -> None:
    t = time_parameterize(np.tile(joints.HOME, (4, 1)), V, A, min_segment_time=0.002)
    np.testing.assert_allclose(t, [0.0, 0.002, 0.004, 0.006])


def test_ik_trajectory_to_timed_joint_path() -> None:
    """End to end: poses → ik_trajectory → times within the arm's limits."""
    arm = RavenArm("left")
    s = np.linspace(0.0, 1.0, 200)[:, None]
    path = arm.home + np.array([0.2, -0.2, -0.05, 0.8, 0.3, 0.0, 0.0]) * np.sin(np.pi * s)
    q = arm.ik_trajectory(arm.fk(path), q_seed=path[0]).unwrap()
    t = time_parameterize(q, arm.velocity_limit, arm.acceleration_limit)
    velocity, _ = finite_differences(q, t)
    assert np.all(np.abs(velocity) <= arm.velocity_limit * (1 + 1e-9))


def test_bad_input_raises() -> None:
    with pytest.raises(ValueError):
        time_parameterize(np.zeros((1, 7)), V, A)
    with pytest.raises(ValueError):
        time_parameterize(np.zeros((3, 7)), V[:6], A)
    with pytest.raises(ValueError):
        time_parameterize(np.zeros((3, 7)), -V, A)
