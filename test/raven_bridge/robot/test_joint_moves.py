"""Interpolated joint moves: they arrive, and never exceed the speed or acceleration limits."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from raven_bridge.robot import joints
from raven_bridge.robot.joint_moves import MIN_DURATION, joint_move, move_duration

LIMITS = (joints.VELOCITY_LIMIT, joints.ACCELERATION_LIMIT)


def _sampled(path, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    times = np.arange(0.0, path.duration + 2 * dt, dt)
    q, v = np.zeros((len(times), 7)), np.zeros((len(times), 7))
    for k, t in enumerate(times):
        path.sample(t, q[k], v[k])
    return q, v


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=14, max_size=14))
def test_a_move_arrives_within_the_limits(fractions):
    fractions = np.asarray(fractions).reshape(2, 7)
    start, goal = (joints.LOWER + f * (joints.UPPER - joints.LOWER) for f in fractions)
    path = joint_move(start, goal, *LIMITS)
    q, v = _sampled(path)
    np.testing.assert_allclose(q[0], start, atol=1e-12)
    np.testing.assert_allclose(q[-1], goal, atol=1e-12)
    assert np.all(np.abs(v) <= joints.VELOCITY_LIMIT * 1.001)
    acceleration = np.diff(v, axis=0) / 1e-3
    assert np.all(np.abs(acceleration) <= joints.ACCELERATION_LIMIT * 1.05)


def test_the_slowest_joint_sets_the_duration():
    distance = np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 0.0])  # 5 cm of insertion
    # 15/8 * 0.05 / 0.05 = 1.875 s by speed; sqrt(5.77 * 0.05 / 0.1) = 1.70 s by acceleration
    assert move_duration(distance, *LIMITS) == 1.875
    assert move_duration(np.zeros(7), *LIMITS) == MIN_DURATION
