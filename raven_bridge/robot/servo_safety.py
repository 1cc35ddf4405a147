"""Safety rules of the mock driver's streamed joint commands and e-stop (no ROS).

A streamed command (the contents of a ``sensor_msgs/JointState`` on ``<arm>/servo_jp``) moves
the arm only if :func:`check_servo_command` accepts it:

* names: none (then one position per joint, in arm order) or exactly the arm's joints; as many
  positions as names, and velocity / effort either empty or one per name;
* every number finite, every position within the joint limits;
* the stamp neither older than the servo timeout nor in the future (beyond
  :data:`FUTURE_TOLERANCE`), and not before the last e-stop or e-stop reset: nothing sent before
  or across an e-stop ever moves the arm;
* the step from the current setpoint within the per-joint step limit (default 0.05 rad, 5 mm):
  a far target is refused, never approached. After an e-stop reset the setpoint is the held
  position, so the arm moves again only on a command within one step of where it stopped.

A refusal raises :class:`ServoRejectedError`, whose ``rule`` names the broken rule and whose
message names the joint or field and the values. Because every accepted target lies within one
step of the setpoint, the arm never moves more than one step (in step / speed limit seconds)
after the last accepted command, and the servo watchdog halts it one control period after
``timeout`` without a command.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from raven_bridge.robot.trajectory_checks import JointLimits, TrajectoryRejectedError, joint_order

FUTURE_TOLERANCE = 0.002
"""A command may be stamped up to this far (s) ahead of the driver's clock (clock granularity
and the stamp being taken on another thread); any further ahead is refused."""

DEFAULT_STEP_LIMIT = (0.05, 0.05, 0.005, 0.05, 0.05, 0.05, 0.05)
"""Largest step of one command from the setpoint, arm joint order (rad; insertion m)."""


class ServoRejectedError(ValueError):
    """A streamed command that must not move the arm; ``rule`` names the broken rule."""

    def __init__(self, rule: str, reason: str) -> None:
        super().__init__(reason)
        self.rule = rule


@dataclass(frozen=True)
class ServoLimits:
    """The streaming safety settings of one arm."""

    step: np.ndarray
    """(J,) largest |command − setpoint| per command, rad (insertion m); each > 0."""
    timeout: float
    """Seconds: an older command is refused, and none for this long halts the arm; > 0."""

    def __post_init__(self) -> None:
        step = np.asarray(self.step, dtype=float)
        if step.ndim != 1 or not np.all(np.isfinite(step)) or np.any(step <= 0.0):
            raise ValueError(f"servo step limits must be finite and > 0, got {step.tolist()}")
        if not np.isfinite(self.timeout) or self.timeout <= 0.0:
            raise ValueError(f"servo timeout must be > 0 s, got {self.timeout}")
        object.__setattr__(self, "step", step)


@dataclass(frozen=True)
class ServoCommand:
    """The plain contents of one streamed ``sensor_msgs/JointState``."""

    names: Sequence[str]
    positions: Sequence[float]
    velocities: Sequence[float]
    efforts: Sequence[float]
    stamp: float
    """header.stamp, seconds since the epoch (system time)."""


def _order(command: ServoCommand, joints: JointLimits) -> np.ndarray:
    """Arm-order index into the command's arrays; checks the names and the array lengths."""
    n_joints = len(joints.names)
    count = len(command.names) if command.names else n_joints
    if len(command.positions) != count:
        given = f"{len(command.names)} names" if command.names else "no names"
        raise ServoRejectedError(
            "field_count", f"{given} but {len(command.positions)} positions (need {count})"
        )
    for field, values in (("velocity", command.velocities), ("effort", command.efforts)):
        if len(values) not in (0, count):
            raise ServoRejectedError(
                "field_count", f"{len(values)} {field} values for {count} joints (give none or "
                f"one per joint)"
            )
    if not command.names:
        return np.arange(n_joints)
    try:
        return joint_order(list(command.names), joints)
    except TrajectoryRejectedError as error:
        raise ServoRejectedError("joint_names", str(error)) from error


def _check_finite(command: ServoCommand, order: np.ndarray, joints: JointLimits) -> np.ndarray:
    """The target in arm order; refuses NaN or infinity in any field."""
    for field, values in (("position", command.positions), ("velocity", command.velocities),
                          ("effort", command.efforts)):
        array = np.asarray(values, dtype=float)
        if array.size and not np.all(np.isfinite(array)):
            index = int(np.argmax(~np.isfinite(array)))
            name = command.names[index] if command.names else joints.names[index]
            raise ServoRejectedError("not_finite", f"{name} {field} is {array[index]}")
    return np.asarray(command.positions, dtype=float)[order]


def _check_stamp(stamp: float, now: float, not_before: float, timeout: float) -> None:
    if stamp < not_before:
        raise ServoRejectedError(
            "before_estop", f"header.stamp {stamp:.6f} s is before the last e-stop or reset "
            f"({not_before:.6f} s); nothing sent before or across an e-stop moves the arm"
        )
    age = now - stamp
    if age > timeout:
        raise ServoRejectedError(
            "stale", f"header.stamp is {age:.3f} s old (servo_timeout {timeout:g} s); stamp "
            "each command with the current time"
        )
    if age < -FUTURE_TOLERANCE:
        raise ServoRejectedError("future", f"header.stamp is {-age:.3f} s in the future")


def check_servo_command(
    command: ServoCommand,
    joints: JointLimits,
    limits: ServoLimits,
    setpoint: np.ndarray,
    now: float,
    not_before: float = 0.0,
    relative: bool = False,
) -> np.ndarray:
    """The command's target in arm joint order, or ServoRejectedError; see the module doc.

    ``now`` is the driver's clock and ``not_before`` the time of the last e-stop or reset (s).
    ``relative`` (servo_jr): the positions are steps from the setpoint.
    """
    target = _target(command, joints, setpoint if relative else None)
    _check_stamp(command.stamp, now, not_before, limits.timeout)
    step = np.abs(target - setpoint)
    over = step > limits.step
    if np.any(over):
        j = int(np.argmax(np.where(over, step / limits.step, 0.0)))
        raise ServoRejectedError(
            "step", f"{joints.names[j]} would step {step[j]:.6g} {joints.unit(j)} from the "
            f"setpoint {setpoint[j]:.6g} (step limit {limits.step[j]:g}); stream small steps"
        )
    return target


MOVE_TIMEOUT = 1.0
"""A move command (move_jp, move_jr) stamped longer ago than this (s) is refused as stale."""


def check_move_command(
    command: ServoCommand,
    joints: JointLimits,
    setpoint: np.ndarray,
    now: float,
    not_before: float = 0.0,
    relative: bool = False,
) -> np.ndarray:
    """The goal of a move command in arm joint order, or ServoRejectedError: the rules of
    :func:`check_servo_command` but the step limit (the driver interpolates to the goal) and
    with :data:`MOVE_TIMEOUT` for the stamp. ``relative`` (move_jr): steps from the setpoint."""
    target = _target(command, joints, setpoint if relative else None)
    _check_stamp(command.stamp, now, not_before, MOVE_TIMEOUT)
    return target


def check_joint_target(target: np.ndarray, joints: JointLimits) -> np.ndarray:
    """``target`` (arm joint order) if finite and within the limits, else ServoRejectedError."""
    target = np.asarray(target, dtype=float)
    if not np.all(np.isfinite(target)):
        j = int(np.argmax(~np.isfinite(target)))
        raise ServoRejectedError("not_finite", f"{joints.names[j]} position is {target[j]}")
    outside = (target < joints.lower) | (target > joints.upper)
    if np.any(outside):
        j = int(np.argmax(outside))
        raise ServoRejectedError(
            "joint_limits", f"{joints.names[j]} = {target[j]:.6g} {joints.unit(j)} is outside "
            f"the limits [{joints.lower[j]:.6g}, {joints.upper[j]:.6g}]"
        )
    return target


def _target(command: ServoCommand, joints: JointLimits,
            relative_to: np.ndarray | None) -> np.ndarray:
    """The command's checked target in arm order (names, counts, finite, limits)."""
    order = _order(command, joints)
    target = _check_finite(command, order, joints)
    if relative_to is not None:
        target = relative_to + target
    return check_joint_target(target, joints)
