"""The Raven nodes' safety parameters apply live, are bounded above zero, and the rest of the
driver's parameters are read-only (config files against the contract: test_contract.py)."""

from __future__ import annotations

from suture_planner.ros import contract

SAFETY = ("servo_timeout", "servo_step_limit", "start_tolerance", "max_goal_points")


def test_every_safety_parameter_is_live_and_bounded_above_zero() -> None:
    specs = contract.MOCK_RAVEN_PARAMETERS
    for name in SAFETY:
        assert not specs[name].read_only, name
    assert specs["servo_timeout"].range[0] > 0 and specs["max_goal_points"].range[0] >= 1
    assert specs["start_tolerance"].range[0] > 0
    assert all(v > 0 for v in specs["servo_step_limit"].default)
    assert not contract.IK_PARAMETERS["max_joint_step"].read_only


def test_the_driver_applies_nothing_else_live() -> None:
    live = {name for name, spec in contract.MOCK_RAVEN_PARAMETERS.items() if not spec.read_only}
    assert live == set(SAFETY)
