"""The streamed-command rules of the mock driver, without ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from raven_bridge.robot import joints
from raven_bridge.robot.servo_safety import (
    DEFAULT_STEP_LIMIT,
    FUTURE_TOLERANCE,
    ServoCommand,
    ServoLimits,
    ServoRejectedError,
    check_servo_command,
)
from raven_bridge.robot.trajectory_checks import JointLimits

NAMES = joints.joint_names("left")
LIMITS = JointLimits(NAMES, joints.LOWER, joints.UPPER, joints.VELOCITY_LIMIT)
SERVO = ServoLimits(np.array(DEFAULT_STEP_LIMIT), timeout=0.1)
HOME = np.array(joints.HOME)
NOW = 1000.0


def command(positions, names=NAMES, velocities=(), efforts=(), stamp=NOW):
    return ServoCommand(list(names), list(positions), list(velocities), list(efforts), stamp)


def check(cmd, not_before=0.0):
    return check_servo_command(cmd, LIMITS, SERVO, HOME, NOW, not_before)


def rule_of(cmd, not_before=0.0) -> tuple[str, str]:
    with pytest.raises(ServoRejectedError) as error:
        check(cmd, not_before)
    return error.value.rule, str(error.value)


def test_a_small_step_in_any_name_order_is_the_target_in_arm_order() -> None:
    target = HOME + np.array([0.04, -0.04, 0.004, 0.04, 0.0, 0.01, -0.01])
    order = [3, 0, 6, 1, 5, 2, 4]
    result = check(command(target[order], names=[NAMES[i] for i in order]))
    np.testing.assert_array_equal(result, target)
    np.testing.assert_array_equal(check(command(target, names=())), target)


@given(st.integers(0, 6), st.floats(1.0001, 100.0))
def test_any_step_over_the_limit_is_refused_naming_the_joint(joint: int, factor: float) -> None:
    target = HOME.copy()
    target[joint] += factor * DEFAULT_STEP_LIMIT[joint] * (1 if HOME[joint] < 0.3 else -1)
    target = np.clip(target, joints.LOWER, joints.UPPER)
    if abs(target[joint] - HOME[joint]) <= DEFAULT_STEP_LIMIT[joint]:
        return  # clipped back inside the step by a joint limit
    rule, reason = rule_of(command(target))
    assert rule == "step" and NAMES[joint] in reason


def test_sloppy_commands_are_refused_with_the_field() -> None:
    assert rule_of(command(HOME, names=NAMES[:6]))[0] == "field_count"
    assert rule_of(command([*HOME, 0.0], names=()))[0] == "field_count"
    assert rule_of(command(HOME, velocities=[0.0] * 3))[0] == "field_count"
    rule, reason = rule_of(command(HOME, velocities=[0, 0, 0, math.nan, 0, 0, 0]))
    assert rule == "not_finite" and "left_roll velocity" in reason
    assert rule_of(command(HOME, efforts=[math.inf] * 7))[0] == "not_finite"
    assert rule_of(command([math.nan] * 7))[0] == "not_finite"
    assert rule_of(command(HOME, names=[n.replace("left", "right") for n in NAMES]))[0] == \
        "joint_names"
    outside = HOME.copy()
    outside[2] = joints.UPPER[2] + 1e-4
    assert rule_of(command(outside))[0] == "joint_limits"


def test_stale_future_and_pre_estop_stamps_are_refused() -> None:
    assert rule_of(command(HOME, stamp=NOW - 0.1 - 1e-6))[0] == "stale"
    assert rule_of(command(HOME, stamp=0.0))[0] == "stale"
    assert rule_of(command(HOME, stamp=NOW + FUTURE_TOLERANCE + 1e-4))[0] == "future"
    assert rule_of(command(HOME, stamp=NOW - 0.01), not_before=NOW - 0.005)[0] == "before_estop"
    check(command(HOME, stamp=NOW - 0.099))
    check(command(HOME, stamp=NOW - 0.004), not_before=NOW - 0.005)


@pytest.mark.parametrize("step, timeout", [([0.05] * 6 + [0.0], 0.1), ([0.05] * 7, 0.0),
                                           ([0.05] * 7, -1.0), ([math.nan] * 7, 0.1)])
def test_limits_must_be_positive(step, timeout) -> None:
    with pytest.raises(ValueError):
        ServoLimits(np.array(step), timeout)
