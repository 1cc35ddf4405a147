"""Trajectory goal checks of the mock Raven II driver: every rejection names its cause."""

from __future__ import annotations

import numpy as np
import pytest

from raven_bridge.robot import joints
from raven_bridge.robot.trajectory_checks import (
    ErrorCode,
    JointLimits,
    TrajectoryRejectedError,
    check_trajectory,
)

NAMES = joints.joint_names("left")
LIMITS = JointLimits(NAMES, joints.LOWER, joints.UPPER, joints.VELOCITY_LIMIT)
HOME = np.array(joints.HOME)
STEP = np.array([0.1, 0.1, 0.005, 0.1, 0.1, 0.1, 0.1])


def _check(names=NAMES, times=(1.0,), positions=None, velocities=(), start=HOME):
    positions = [list(HOME + STEP)] if positions is None else positions
    return check_trajectory(list(names), list(times), positions, list(velocities), LIMITS, start)


def _rejected(code: ErrorCode, *words: str, **kwargs) -> None:
    with pytest.raises(TrajectoryRejectedError) as caught:
        _check(**kwargs)
    assert caught.value.code is code
    for word in words:
        assert word in str(caught.value)


def test_error_codes_match_the_action_constants() -> None:
    from suture_msgs.action import ExecuteTrajectory

    for code in ErrorCode:  # the constants are declared in the goal part of the action
        assert getattr(ExecuteTrajectory.Goal, code.name) == code.value


def test_a_valid_goal_is_reordered_and_starts_at_the_setpoint() -> None:
    order = [6, 0, 5, 1, 4, 2, 3]
    target = HOME + STEP
    checked = _check(names=[NAMES[i] for i in order], positions=[list(target[order])])
    np.testing.assert_allclose(checked.times, [0.0, 1.0])
    np.testing.assert_allclose(checked.positions, [HOME, target])
    assert checked.velocities is None
    assert checked.duration == 1.0


def test_a_first_point_at_time_zero_replaces_the_start() -> None:
    checked = _check(times=(0.0, 1.0), positions=[list(HOME + 1e-4), list(HOME + STEP)])
    np.testing.assert_allclose(checked.positions[0], HOME)
    assert len(checked.times) == 2


def test_velocities_give_a_start_point_at_rest() -> None:
    checked = _check(velocities=[[0.0] * 7])
    np.testing.assert_allclose(checked.velocities, np.zeros((2, 7)))


@pytest.mark.parametrize(
    ("names", "words"),
    [
        ((), ["no joint_names"]),
        (NAMES[:6], ["missing", "left_jaw2"]),
        ((*NAMES[:6], "right_jaw2"), ["unknown", "right_jaw2"]),
        ((*NAMES[:6], "left_jaw1"), ["duplicate", "left_jaw1"]),
    ],
)
def test_wrong_or_missing_joint_names(names, words) -> None:
    _rejected(ErrorCode.INVALID_JOINTS, *words, names=names)


def test_a_position_outside_the_limits_names_joint_and_point() -> None:
    bad = HOME.copy()
    bad[1] = joints.UPPER[1] + 0.01
    _rejected(
        ErrorCode.INVALID_GOAL, "point 1", "left_elbow", "outside the limits",
        times=(1.0, 2.0), positions=[list(HOME + STEP), list(bad)],
    )


def test_a_given_velocity_over_the_limit() -> None:
    velocity = [0.0] * 7
    velocity[2] = 0.2
    _rejected(
        ErrorCode.INVALID_GOAL, "point 0", "left_ins", "velocity",
        velocities=[velocity],
    )


def test_a_move_too_fast_for_the_limit_names_the_segment() -> None:
    _rejected(
        ErrorCode.INVALID_GOAL, "left_shoulder", "2 rad/s", "between the start and point 0",
        times=(0.05,),
    )
    _rejected(
        ErrorCode.INVALID_GOAL, "between point 0 and point 1",
        times=(1.0, 1.01), positions=[list(HOME + STEP), list(HOME)],
    )


def test_a_cubic_segment_peaking_over_the_limit() -> None:
    # Average speed 0.8 rad/s, at rest at both ends: the cubic peaks at 1.2 rad/s.
    target = HOME.copy()
    target[0] += 0.08
    _rejected(
        ErrorCode.INVALID_GOAL, "left_shoulder", "1.2",
        times=(0.1,), positions=[list(target)], velocities=[[0.0] * 7],
    )
    _check(times=(0.1,), positions=[list(target)])  # linear: 0.8 rad/s is fine


@pytest.mark.parametrize(
    ("times", "words"),
    [((1.0, 1.0), ["point 1", "not after point 0"]), ((1.0, 0.5), ["point 1", "increase"])],
)
def test_non_increasing_times(times, words) -> None:
    _rejected(
        ErrorCode.INVALID_GOAL, *words, times=times, positions=[list(HOME + STEP)] * 2
    )


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"times": ()  , "positions": []}, ["no points"]),
        ({"times": (-1.0,)}, ["point 0", "time_from_start"]),
        ({"positions": [list(HOME)[:6]]}, ["point 0 has 6 positions"]),
        ({"positions": [[*list(HOME)[:6], float("nan")]]}, ["left_jaw2", "not finite"]),
        (
            {"times": (1.0, 2.0), "positions": [list(HOME + STEP)] * 2,
             "velocities": [[0.0] * 7, []]},
            ["point 1 has 0 velocities", "for none"],
        ),
        ({"times": (0.0,), "positions": [list(HOME + STEP)]}, ["point 0", "setpoint"]),
    ],
)
def test_malformed_goals(kwargs, words) -> None:
    _rejected(ErrorCode.INVALID_GOAL, *words, **kwargs)
